"""Saved runs: `Replay` / `replay` on a MeshCat server, the self-contained HTML export
(`static_html`, `export_html`, with a legend), and PNG rendering in headless Chromium
(`headless_browser`, `screenshot_png`)."""

from __future__ import annotations

import base64
import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import ArrayLike

from ...exceptions import ViewerError
from ...results import atomic_write_bytes, atomic_write_text
from ...scenarios.library import scenario_of
from .drawing import COLORS, _ghost_flags, _SceneView
from .geometry import _embed, _path_points
from .server import MeshcatServer
from .transport import _import_meshcat, _Raw, _RecordingWindow, _ZmqWindow

if TYPE_CHECKING:
    from playwright.sync_api import Page

    from ... import Run, Scenario

#: Debian's Chromium, driven by Playwright (never ``playwright install``).
CHROMIUM = "/usr/bin/chromium"


# ===== replay and export =========================================================================


def _run_view(
    run, vis, scenario=None, ellipsoid_scale=None, camera=None, show_collision=False
) -> _SceneView:
    sc = scenario_of(run) if scenario is None else scenario
    controller = run.settings.get("controller")
    q_tilde_any = bool(np.any(np.all(np.isfinite(run.q_tilde), axis=-1)))
    q_pred_ok = _ghost_flags(controller)[1] and bool(np.all(np.isfinite(run.q_pred)))
    path_points = _embed(sc.robot, run.r_d)
    return _SceneView(
        vis,
        sc.robot,
        sc.scene,
        run.q[0],
        path_points,
        run.q_tilde.shape[1],
        show_imaginary=q_tilde_any,
        show_predicted=q_pred_ok,
        ellipsoid_scale=ellipsoid_scale,
        camera=camera,
        show_collision=show_collision,
    )


class Replay:
    """A saved run shown as a MeshCat animation on a server (play / pause / scrub)."""

    def __init__(
        self,
        run: Run,
        server: MeshcatServer | None = None,
        *,
        scenario: Scenario | None = None,
        ellipsoid_scale: float | None = None,
        camera: tuple[ArrayLike, ArrayLike] | None = None,
        show_collision: bool = False,
    ) -> None:
        meshcat = _import_meshcat()
        self._own_server = server is None
        self.server = MeshcatServer() if server is None else server
        try:
            self._window = _ZmqWindow(self.server.zmq_url, self.server.web_url, timeout_s=60.0)
            self.viewer = meshcat.Visualizer(window=self._window)
            self.viewer.delete()
            view = _run_view(run, self.viewer, scenario, ellipsoid_scale, camera, show_collision)
            self._window.send(_Raw(view.animation(run)))
        except BaseException:
            self.close()
            raise
        self.url = self.server.web_url

    def set_visible(self, name: str, visible: bool) -> None:
        self.viewer[name].set_property("visible", bool(visible))

    def close(self) -> None:
        win = getattr(self, "_window", None)
        if win is not None:
            win.close()
        if self._own_server:
            self.server.close()

    def __enter__(self) -> Replay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def replay(run: Run, server: MeshcatServer | None = None, **kw: Any) -> Replay:
    """Replay a `Run` as a MeshCat animation; returns a `Replay` (``.url``, ``.close()``).

    Keyword arguments: scenario (default ``ap.sim.scenario_of(run)``), ellipsoid_scale, camera,
    show_collision (draw the collision geometry, node ``collision``; ``.set_visible`` toggles
    it). The closest pair of the whole body and the scene is drawn and animated (``closest``).
    """
    return Replay(run, server, **kw)


_LEGEND = [
    ("robot", 0xBFBFBF, "robot q(t)"),
    ("target_object", COLORS["target_object"][0], "target object"),
    ("obstacle", COLORS["obstacle"][0], "obstacle"),
    ("path", COLORS["path"][0], "desired path r_d(t)"),
    ("hand_trace", COLORS["hand_trace"][0], "hand trace r(t)"),
    ("ellipsoid", COLORS["ellipsoid"][0], "avoidance manipulability ellipsoids"),
    ("imaginary", COLORS["imaginary"][0], "imaginary arms q\u0303_d(t_i*)"),
    ("predicted", COLORS["predicted"][0], "predicted q\u0302(t_i*)"),
    ("collision", COLORS["collision"][0], "collision geometry"),
    ("closest", COLORS["closest"][0], "closest pair (whole body - scene)"),
]


def _legend_html(keys) -> str:
    rows = "".join(
        f'<div><span style="display:inline-block;width:12px;height:12px;margin-right:6px;'
        f'background:#{c:06x};vertical-align:middle"></span>{label}</div>'
        for k, c, label in _LEGEND
        if k in keys
    )
    return (
        '<div id="amsip-legend" style="position:absolute;left:8px;bottom:8px;'
        "background:rgba(255,255,255,0.85);padding:6px 8px;font:12px sans-serif;"
        f'border-radius:4px;pointer-events:none">{rows}</div>'
    )


def _html_document(commands: list[bytes], title: str, legend_keys=()) -> str:
    meshcat = _import_meshcat()
    # the viewer script, read from the package (importing meshcat.servers.zmqserver here would
    # pull in tornado's deprecated zmq ioloop)
    js = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(
        encoding="utf-8"
    )
    js = js.replace("</script", "<\\/script")
    cmds = json.dumps([base64.b64encode(c).decode("ascii") for c in commands])
    legend = _legend_html(legend_keys) if legend_keys else ""
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{margin: 0;}} #meshcat-pane {{width: 100vw; height: 100vh; overflow: hidden;}}
</style></head>
<body>
<div id="meshcat-pane"></div>
{legend}
<script>{js}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  var cmds = {cmds};
  for (var i = 0; i < cmds.length; i++) {{
    var s = atob(cmds[i]), b = new Uint8Array(s.length);
    for (var j = 0; j < s.length; j++) b[j] = s.charCodeAt(j);
    viewer.handle_command_bytearray(b);
  }}
  window.amsipReady = true;
}})();
</script>
</body>
</html>
"""


def _legend_keys(view: _SceneView, scene) -> list[str]:
    keys = ["robot", "path", "hand_trace", "ellipsoid"]
    if scene is not None and scene.primitives:
        keys.append("target_object")
        if len(scene.primitives) > 1:
            keys.append("obstacle")
    keys += [k for k in ("imaginary", "predicted") if view.ghosts[k]]
    if view.collision_arm is not None:
        keys.append("collision")
    if view.has_closest:
        keys.append("closest")
    return keys


def static_html(
    source: Run | Scenario,
    *,
    animate: bool = True,
    t_s: float | None = None,
    scenario: Scenario | None = None,
    ellipsoid_scale: float | None = None,
    camera: tuple[ArrayLike, ArrayLike] | None = None,
    legend: bool = True,
    show_collision: bool = False,
) -> str:
    """The self-contained HTML of a run's animation (or of a scenario at q0).

    Args:
        source: A `Run` or a `Scenario`.
        animate: For a run: include the animation (else the pose at `t_s` only).
        t_s: For a static run view: the time shown [s] (default the end).
        scenario: For a run: its scenario (default ``ap.sim.scenario_of(run)``).
        show_collision: Also draw the robot's collision geometry (node ``collision``).
    """
    meshcat = _import_meshcat()
    window = _RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    if hasattr(source, "q_tilde"):  # a Run
        source = cast("Run", source)
        sc = scenario_of(source) if scenario is None else scenario
        view = _run_view(source, vis, sc, ellipsoid_scale, camera, show_collision)
        anim = view.animation(source)
        if animate:
            window.send(_Raw(anim))
        else:
            k = len(source.t) - 1 if t_s is None else int(np.argmin(np.abs(source.t - t_s)))
            r_d = source.r_d[k]
            if source.R_d is not None:  # the target's rotation too (`_embed` reads the rows)
                r_d = np.concatenate([r_d, source.R_d[k].ravel()])
            view.show_pose(source.q[k], source.q_tilde[k], source.q_pred[k], r_d)
            for c, t_end in enumerate(view.trace_end_times):
                vis["hand_trace"][f"c{c:05d}"].set_property(
                    "visible", bool(t_end <= source.t[k] + 1e-9)
                )
        scene = sc.scene
        title = f"amsip_pin replay: {source.settings.get('scenario', 'run')}"
    else:
        sc = scenario or source
        view = _SceneView(
            vis,
            sc.robot,
            sc.scene,
            sc.q0,
            _path_points(sc, sc.duration_s),
            n_preview=0,
            ellipsoid_scale=ellipsoid_scale,
            camera=camera,
            show_collision=show_collision,
        )
        scene = sc.scene
        title = f"amsip_pin scene: {getattr(sc, 'name', '')}"
    return _html_document(window.commands(), title, _legend_keys(view, scene) if legend else ())


def export_html(run: Run | Scenario, path: str | os.PathLike[str], **kw: Any) -> Path:
    """Write the self-contained static HTML of a run's animation (atomic); returns the path.

    The file embeds meshcat's viewer script and every command: it renders with no network and
    no server. Keyword arguments as `static_html`.
    """
    return atomic_write_text(path, static_html(run, **kw))


# ===== browser ===================================================================================


@contextlib.contextmanager
def headless_browser(
    width: int = 1280, height: int = 800, block_network: bool = True
) -> Iterator[Page]:
    """A Playwright page in headless Debian Chromium (software WebGL), closed on exit.

    Chromium's config and cache go to a temporary folder (nothing written to home). With
    `block_network`, every request that is not ``file:`` or ``data:`` is aborted.
    """
    if not Path(CHROMIUM).exists():
        raise ViewerError(f"{CHROMIUM} not found (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory(prefix="amsip-chromium-") as tmp:
        env: dict[str, str | float | bool] = dict(
            os.environ, XDG_CONFIG_HOME=f"{tmp}/config", XDG_CACHE_HOME=f"{tmp}/cache", HOME=tmp
        )
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, env=env)
            try:
                page = browser.new_page(viewport={"width": width, "height": height})
                if block_network:
                    page.route(
                        "**/*",
                        lambda route: (
                            route.continue_()
                            if route.request.url.startswith(("file:", "data:"))
                            else route.abort()
                        ),
                    )
                yield page
            finally:
                browser.close()


def screenshot_png(
    source: Run | Scenario,
    path: str | os.PathLike[str],
    *,
    t_s: float | None = None,
    width: int = 1280,
    height: int = 800,
    scenario: Scenario | None = None,
    camera: tuple[ArrayLike, ArrayLike] | None = None,
    legend: bool = True,
    timeout_s: float = 30.0,
    show_collision: bool = False,
) -> Path:
    """Render a MeshCat view of a `Scenario` (at q0) or a `Run` (at time `t_s`, default the
    end) in headless Chromium and write it as PNG (atomic); returns the path.

    No server is involved: the static HTML of `static_html` is rendered from a temporary file.
    """
    html = static_html(
        source,
        animate=False,
        t_s=t_s,
        scenario=scenario,
        camera=camera,
        legend=legend,
        show_collision=show_collision,
    )
    import asyncio

    try:
        asyncio.get_running_loop()
    except RuntimeError:
        png = _render_png(html, width, height, timeout_s)
    else:  # an event loop runs here (Jupyter, a Playwright session): render in a thread
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(1) as pool:
            png = pool.submit(_render_png, html, width, height, timeout_s).result()
    return atomic_write_bytes(path, png)


def _render_png(html: str, width: int, height: int, timeout_s: float) -> bytes:
    with tempfile.TemporaryDirectory(prefix="amsip-shot-") as tmp:
        page_path = Path(tmp) / "view.html"
        page_path.write_text(html, encoding="utf-8")
        with headless_browser(width, height) as page:
            page.goto(page_path.as_uri())
            page.wait_for_function("window.amsipReady === true", timeout=timeout_s * 1000)
            page.evaluate(
                "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"
            )
            return page.screenshot(type="png")
