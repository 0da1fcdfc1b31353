"""The MeshCat views in a real headless browser: Debian's Chromium driven by Playwright.

Playwright launches /usr/bin/chromium (never `playwright install`); its default flags give
software WebGL (SwiftShader). Chromium's config and cache go to a temporary folder.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from test_viz import frames_of, listening_addresses, process_gone, synthetic_run

from amsip_pin.apps import viz

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        not CHROMIUM.exists(),
        reason="/usr/bin/chromium is absent (CI installs the Debian package chromium; see .ci/run)",
    ),
]

NODES_JS = """(wanted) => {
    if (typeof viewer === 'undefined') return false;
    const names = new Set();
    viewer.scene.traverse(o => names.add(o.name));
    return wanted.every(n => names.has(n));
}"""
TWO_FRAMES_JS = "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    from playwright.sync_api import sync_playwright

    home = tmp_path_factory.mktemp("chromium-home")
    env = {
        "XDG_CONFIG_HOME": str(home / "config"),
        "XDG_CACHE_HOME": str(home / "cache"),
        "HOME": str(home),
        "PATH": "/usr/bin:/bin",
    }
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, env=env)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    ctx = browser.new_context(viewport={"width": 800, "height": 600})
    pg = ctx.new_page()
    pg.errors = []
    pg.on("pageerror", lambda e: pg.errors.append(str(e)))
    yield pg
    ctx.close()


def pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def assert_not_blank(img: np.ndarray) -> None:
    colours = np.unique(img.reshape(-1, 3) // 8, axis=0)
    assert img.std() > 10 and len(colours) > 50, (img.std(), len(colours))


def changed_fraction(a: np.ndarray, b: np.ndarray, tol: int = 24) -> float:
    return float(np.mean(np.abs(a - b).max(axis=-1) > tol))


def test_live_view_in_browser(page):
    sc, run = synthetic_run(duration_s=1.0)
    srv = viz.MeshcatServer()
    try:
        with viz.LiveView(sc, server=srv) as lv:
            page.goto(lv.url)
            page.wait_for_function(
                NODES_JS,
                arg=["robot", "target_object", "path", "ellipsoids", "imaginary", "predicted"],
                timeout=20_000,
            )
            page.evaluate(TWO_FRAMES_JS)  # the time to here is the benchmark browser_first_frame
            for frame in frames_of(run):
                lv.on_step(frame)
            lv.flush()
            page.wait_for_timeout(300)
            page.evaluate(TWO_FRAMES_JS)
            shown = pixels(page.screenshot())
            assert_not_blank(shown)
            lv.set_visible("robot", False)
            page.wait_for_function(
                "() => { let r; viewer.scene.traverse(o => { if (o.name === 'robot') r = o; });"
                " return r && r.visible === false; }",
                timeout=10_000,
            )
            page.evaluate(TWO_FRAMES_JS)
            hidden = pixels(page.screenshot())
            assert changed_fraction(shown, hidden) > 0.005
            assert lv.n_browsers() == 1
            # the server's ports: 127.0.0.1 only
            addrs = listening_addresses(srv.pid)
            assert addrs and all(ip == "127.0.0.1" for ip, _ in addrs), addrs
        assert page.errors == []
    finally:
        srv.close()
    assert process_gone(srv.pid)


def test_exported_html_renders_offline_and_animates(page, tmp_path):
    sc, run = synthetic_run(duration_s=2.0)
    path = viz.export_html(run, tmp_path / "replay.html", scenario=sc)
    blocked = []

    def route(r):
        if r.request.url.startswith("file:"):
            r.continue_()
        else:
            blocked.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.goto(path.as_uri())
    page.wait_for_function("window.amsipReady === true", timeout=20_000)
    page.wait_for_function(
        NODES_JS, arg=["robot", "target_object", "path", "ellipsoids"], timeout=20_000
    )
    # only the arm moves: hide what else is animated
    page.evaluate("""() => {
        viewer.animator.pause();
        for (const n of ['imaginary', 'predicted', 'ellipsoids', 'hand_trace', 'desired'])
            viewer.set_property(['meshcat', n], 'visible', false);
    }""")

    def frame_at(t):
        page.evaluate(f"() => viewer.animator.seek({t})")
        page.evaluate(TWO_FRAMES_JS)
        return pixels(page.screenshot())

    a, b, a2 = frame_at(0.0), frame_at(1.0), frame_at(0.0)
    assert_not_blank(a)
    assert changed_fraction(a, a2) < 0.001  # seeking is repeatable
    assert changed_fraction(a, b) > 0.005  # the arm moved between the two times
    assert blocked == [] and page.errors == []


def test_screenshot_png(tmp_path):
    sc, run = synthetic_run(duration_s=1.0)
    out = viz.screenshot_png(run, tmp_path / "view.png", scenario=sc, width=640, height=480)
    img = pixels(out.read_bytes())
    assert img.shape == (480, 640, 3)
    assert_not_blank(img)
