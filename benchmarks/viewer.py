"""Benchmarks of the viewer: the slowdown of a live view, the capture time-out without a
browser, the HTML export, and headless Chromium's first frame."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from .registry import benchmark


@benchmark("live_view")
def bench_live_view(quick: bool) -> dict:
    """How much a MeshCat live view (its own server on 127.0.0.1, no browser) slows a
    simulation: predictive control on `straight`, without and with `LiveView.on_step` as the
    callback, best of 2 (quick) or 3 each, in the same process."""
    import amsip_pin as ap
    from amsip_pin.apps import viz

    sc = ap.scenario("straight")
    kw: dict[str, Any] = dict(controller="predictive", duration_s=3.0)
    ap.simulate(sc, controller="predictive", duration_s=0.3)  # compile and warm up
    repeats = 2 if quick else 3

    def timed(callback=None) -> float:
        t0 = time.perf_counter()
        ap.simulate(sc, callback=callback, **kw)
        return time.perf_counter() - t0

    base = min(timed() for _ in range(repeats))
    with viz.LiveView(sc) as lv:
        viewed = min(timed(lv.on_step) for _ in range(repeats))
        pushed = lv.frames_pushed
    ratio = viewed / base
    return {
        "plain_s": base,
        "live_view_s": viewed,
        "slowdown": ratio,
        "frames_pushed": pushed,
        "target_slowdown": 2.0,
        "meets_target": ratio < 2.0,
    }


@benchmark("viewer_capture_timeout")
def bench_viewer_capture_timeout(quick: bool) -> dict:
    """How long `LiveView.get_image(timeout_s=1.0)` takes to raise `ViewerError` when no
    browser is connected (server capture time-out 1.5 s), and how long the server then takes
    to answer the next command: both bound how long a headless caller is kept waiting."""
    import amsip_pin as ap
    from amsip_pin.apps import viz

    sc = ap.scenario("straight")
    raise_s, recover_s = [], []
    with viz.MeshcatServer(capture_timeout_s=1.5) as server, viz.LiveView(sc, server=server) as lv:
        for _ in range(1 if quick else 3):
            t0 = time.perf_counter()
            try:
                lv.get_image(timeout_s=1.0)
                raise RuntimeError("get_image answered without a browser")
            except ap.ViewerError:
                raise_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            lv.set_visible("robot", False)
            lv.n_browsers()
            recover_s.append(time.perf_counter() - t0)
    worst = max(raise_s)
    return {
        "timeout_s": 1.0,
        "server_capture_timeout_s": 1.5,
        "raise_s": raise_s,
        "recover_s": recover_s,
        "target_raise_s": 3.0,
        "meets_target": worst < 3.0,
    }


@benchmark("export_html")
def bench_export_html(quick: bool) -> dict:
    """`viz.export_html` of a 10-s predictive run on `straight` (h = 0.03 s, 334 frames,
    imaginary and predicted ghosts): wall time and file size."""
    import amsip_pin as ap
    from amsip_pin.apps import viz

    sc = ap.scenario("straight")
    run = ap.simulate(sc, controller="predictive", duration_s=10.0, h_s=0.03)
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(1 if quick else 3):
            t0 = time.perf_counter()
            path = viz.export_html(run, Path(tmp) / "replay.html", scenario=sc)
            times.append(time.perf_counter() - t0)
        size_mb = path.stat().st_size / 1e6
    best = min(times)
    return {
        "frames": len(run.t),
        "best_s": best,
        "size_MB": size_mb,
        "target_s": 5.0,
        "target_MB": 25.0,
        "meets_target": best <= 5.0 and size_mb <= 25.0,
    }


_CHROMIUM = Path("/usr/bin/chromium")
_NODES_JS = """(wanted) => {
    if (typeof viewer === 'undefined') return false;
    const names = new Set();
    viewer.scene.traverse(o => names.add(o.name));
    return wanted.every(n => names.has(n));
}"""
_TWO_FRAMES_JS = "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"


@benchmark("browser_first_frame")
def bench_browser_first_frame(quick: bool) -> dict:
    """Time from opening a live view's URL in headless Chromium (Debian's /usr/bin/chromium
    driven by Playwright, software WebGL) until the scene's nodes exist and two animation
    frames are drawn. Reports "not installed" without Chromium or Playwright."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return {"first_frame_s": "not installed (playwright)"}
    if not _CHROMIUM.exists():
        return {"first_frame_s": f"not installed ({_CHROMIUM})"}
    import amsip_pin as ap
    from amsip_pin.apps import viz

    sc = ap.scenario("straight")
    wanted = ["robot", "target_object", "path", "ellipsoids", "imaginary", "predicted"]
    firsts = []
    with tempfile.TemporaryDirectory() as home, sync_playwright() as p:
        env = {"XDG_CONFIG_HOME": f"{home}/config", "XDG_CACHE_HOME": f"{home}/cache"}
        browser = p.chromium.launch(
            executable_path=str(_CHROMIUM), headless=True, env={**env, "HOME": home}
        )
        try:
            for _ in range(1 if quick else 3):
                with viz.LiveView(sc) as lv:
                    ctx = browser.new_context(viewport={"width": 800, "height": 600})
                    page = ctx.new_page()
                    t0 = time.perf_counter()
                    page.goto(lv.url)
                    page.wait_for_function(_NODES_JS, arg=wanted, timeout=60_000)
                    page.evaluate(_TWO_FRAMES_JS)
                    firsts.append(time.perf_counter() - t0)
                    ctx.close()
        finally:
            browser.close()
    return {
        "first_frame_s": min(firsts),
        "all_s": firsts,
        "target_s": 3.0,
        "meets_target": min(firsts) <= 3.0,
    }
