"""MeshCat views of a tracking run: live streaming, replay of saved runs, static HTML export.

`server` holds `MeshcatServer` (a meshcat-server subprocess that is local only, drained and
always killed) and the subprocess's entry point, whose bridge (local ports, capture time-out,
batched commands) is in `bridge`; `transport` holds the windows the drawing
commands go to (`_ZmqWindow`: a server, with a time-out on every request; `_RecordingWindow`:
a scene tree for the HTML export); `drawing` holds what is drawn and how (node names in its
docstring, colours in `COLORS`, the robot and its ghosts, ellipsoids, floor, camera, a run's
animation); `live` holds `LiveView` (stream frames while `simulate` runs,
``callback=lv.on_step``, throttled) and `wait` (block until Ctrl-C / SIGTERM, for the command
line); `export` holds `replay` (a saved run as a MeshCat animation: play / pause / scrub in the
browser), `static_html` / `export_html` (the same animation as one self-contained HTML file:
no server, no network) and `screenshot_png` (a PNG of the view rendered in headless Chromium).
Imports go one way: bridge <- server, transport, geometry <- drawing <- live, export.
"""

from __future__ import annotations

from .drawing import COLORS
from .export import (
    CHROMIUM,
    Replay,
    export_html,
    headless_browser,
    replay,
    screenshot_png,
    static_html,
)
from .geometry import ELLIPSOID_FLAT_M, ELLIPSOID_SIZE_M
from .geometry import _ellipsoid_transforms as _ellipsoid_transforms
from .live import LiveView, WaitResult, wait
from .server import MeshcatServer
from .transport import ZMQ_TIMEOUT_S

__all__ = [
    "COLORS",
    "MeshcatServer",
    "LiveView",
    "Replay",
    "replay",
    "export_html",
    "static_html",
    "screenshot_png",
    "wait",
    "headless_browser",
    "CHROMIUM",
    "WaitResult",
    "ZMQ_TIMEOUT_S",
    "ELLIPSOID_SIZE_M",
    "ELLIPSOID_FLAT_M",
]
