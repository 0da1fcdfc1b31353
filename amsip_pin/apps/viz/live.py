"""Live streaming of a running simulation to MeshCat (`LiveView`), and `wait` for the
command line."""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ...exceptions import SettingError, ViewerError
from .drawing import _ghost_flags, _SceneView
from .geometry import _embed, _path_points
from .server import MeshcatServer
from .transport import _import_meshcat, _ZmqWindow

if TYPE_CHECKING:
    from PIL.Image import Image

    from ... import Scenario, StepFrame


class LiveView:
    """Stream a simulation to MeshCat as it runs (a context manager).

    Use ``simulate(sc, ..., callback=lv.on_step)``. Frames are pushed by a background thread at
    most `fps` times per wall-clock second (the latest frame wins, so the simulation never waits
    for the viewer); the hand trace records every step. With `realtime`, `on_step` sleeps so that
    simulated time follows wall-clock time.

    Args:
        scenario: The `Scenario` (robot, scene, q0, path, duration_s).
        fps: Frame-rate cap [1/s] (> 0).
        realtime: Pace the simulation to wall-clock time.
        server: A running `MeshcatServer` to draw into; None starts (and later ends) one.
        n_preview: Number of preview ghosts of each kind.
        controller: The control law's name; the imaginary ghosts are drawn for a law that
            uses the GA's plan, the predicted ones for a law that uses the prediction (the
            flags ``uses_plan`` / ``uses_prediction`` of `amsip_pin.control.law_class`);
            None: both drawn. An unknown name raises `SettingError`.
        duration_s: Length of the desired path drawn [s] (default the scenario's).
        ellipsoid_scale: Drawn length [m] per unit semi-axis [m/rad] (default: one scale per
            robot, so that a large ellipsoid is drawn ELLIPSOID_SIZE_M; see
            `_auto_ellipsoid_scale`).
        camera: (target, eye) world points [m], or None for a view fitted to the path.
        show_collision: Also draw the robot's collision geometry (node ``collision``;
            ``set_visible("collision", ...)`` toggles it).
    """

    def __init__(
        self,
        scenario: Scenario,
        fps: float = 30.0,
        realtime: bool = False,
        server: MeshcatServer | None = None,
        *,
        n_preview: int = 3,
        controller: str | None = None,
        duration_s: float | None = None,
        ellipsoid_scale: float | None = None,
        camera: tuple[ArrayLike, ArrayLike] | None = None,
        show_collision: bool = False,
    ) -> None:
        meshcat = _import_meshcat()
        if not (np.isfinite(fps) and fps > 0):
            raise SettingError("fps", fps, "> 0 [frames/s]")
        show_imaginary, show_predicted = _ghost_flags(controller)
        self.fps, self.realtime = float(fps), bool(realtime)
        self._own_server = server is None
        self.server = MeshcatServer() if server is None else server
        try:
            self._window = _ZmqWindow(self.server.zmq_url, self.server.web_url)
            self.viewer = meshcat.Visualizer(window=self._window)
            self.viewer.delete()
            self.scenario = scenario
            duration = scenario.duration_s if duration_s is None else float(duration_s)
            self.view = _SceneView(
                self.viewer,
                scenario.robot,
                scenario.scene,
                scenario.q0,
                _path_points(scenario, duration),
                n_preview,
                show_imaginary=show_imaginary,
                show_predicted=show_predicted,
                ellipsoid_scale=ellipsoid_scale,
                camera=camera,
                show_collision=show_collision,
            )
        except BaseException:
            if self._own_server:
                self.server.close()
            raise
        self.url = self.server.web_url
        self._trace: list[np.ndarray] = [
            _embed(scenario.robot, scenario.robot.hand_position(scenario.q0))
        ]
        self._trace_pushed = 0
        self._chunk = 0
        self._latest: StepFrame | None = None
        self._latest_k = -1
        self._pushed_k = -1
        self.frames_pushed = 0
        self.push_time_s = 0.0
        self._cv = threading.Condition()
        self._stop = False
        self._error: BaseException | None = None
        self._wall0: float | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._pusher, name="amsip-liveview", daemon=True)
        self._thread.start()

    # ----- the simulation side ---------------------------------------------------------------
    def on_step(self, frame: StepFrame) -> None:
        """Record a `StepFrame` (cheap); the pusher thread draws the latest one."""
        if self._error is not None:
            raise ViewerError(f"the live view failed: {self._error}") from self._error
        self._trace.append(_embed(self.scenario.robot, frame.r))
        if self.realtime:
            now = time.monotonic()
            if self._wall0 is None:
                self._wall0 = now - float(frame.t)
            delay = self._wall0 + float(frame.t) - now
            if delay > 0:
                time.sleep(delay)
        with self._cv:
            self._latest = frame
            self._latest_k = int(frame.k)
            self._cv.notify()

    __call__ = on_step

    # ----- the pusher thread -----------------------------------------------------------------
    def _pusher(self) -> None:
        period = 1.0 / self.fps
        last = -np.inf
        while True:
            with self._cv:
                while not self._stop and (self._latest is None or self._latest_k == self._pushed_k):
                    self._cv.wait()
                if self._stop:
                    return
            wait_s = last + period - time.monotonic()
            if wait_s > 0:
                time.sleep(wait_s)
            with self._cv:
                frame, n_trace = self._latest, len(self._trace)
            last = time.monotonic()
            try:
                assert frame is not None  # the wait above ends with a frame (or returns)
                self._push(frame, n_trace)
            except BaseException as exc:  # reported to the simulation thread by on_step
                self._error = exc
                return
            with self._cv:
                self._pushed_k = int(frame.k)
                self._cv.notify_all()

    def _push(self, frame, n_trace: int) -> None:
        t0 = time.perf_counter()
        with self._window.batch():
            self.view.show_pose(frame.q, frame.q_tilde, frame.q_pred, frame.r_d)
            if n_trace - self._trace_pushed >= 2:
                pts = np.array(self._trace[max(self._trace_pushed - 1, 0) : n_trace])
                self.view.add_trace(self._chunk, pts)
                self._chunk += 1
                self._trace_pushed = n_trace
        self.frames_pushed += 1
        self.push_time_s += time.perf_counter() - t0

    def flush(self, timeout_s: float = 10.0) -> None:
        """Block until the latest recorded frame is drawn."""
        deadline = time.monotonic() + timeout_s
        with self._cv:
            while self._latest_k != self._pushed_k and self._error is None:
                left = deadline - time.monotonic()
                if left <= 0 or not self._thread.is_alive():
                    break
                self._cv.wait(left)
        if self._error is not None:
            raise ViewerError(f"the live view failed: {self._error}") from self._error

    # ----- interaction -------------------------------------------------------------------------
    def set_visible(self, name: str, visible: bool) -> None:
        """Show or hide a node by name ("robot", "ellipsoids", "imaginary", "path", ...)."""
        with self._window.lock:
            self.viewer[name].set_property("visible", bool(visible))

    def n_browsers(self) -> int:
        return self._window.n_browsers()

    def get_image(self, timeout_s: float = 10.0) -> Image:
        """The connected browser's rendering (PIL image); `ViewerError` after `timeout_s`
        (e.g. when no browser is connected)."""
        return self._window.get_image(timeout_s)

    def close(self) -> None:
        """Draw the last frame, stop the pusher and (if it owns it) the server."""
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(ViewerError):
            if self.server.alive:
                self.flush(timeout_s=5.0)
        with self._cv:
            self._stop = True
            self._cv.notify_all()
        self._thread.join(timeout=5.0)
        self._window.close()
        if self._own_server:
            self.server.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ===== waiting ===================================================================================


class WaitResult(NamedTuple):
    reason: str  # "timeout" | "interrupt" | "sigterm"
    waited_s: float


def wait(seconds: float | None = None) -> WaitResult:
    """Block until Ctrl-C, SIGTERM or `seconds` [s] have passed (None: no limit).

    Returns how it ended instead of raising, so the caller can close its viewers.
    """
    if seconds is not None and not seconds >= 0:
        raise SettingError("seconds", seconds, ">= 0 [s] or None")
    stop = threading.Event()
    reason = ["timeout"]
    old = None
    main = threading.current_thread() is threading.main_thread()
    if main:

        def on_term(signum, frame):
            reason[0] = "sigterm"
            stop.set()

        old = signal.signal(signal.SIGTERM, on_term)
    t0 = time.monotonic()
    try:
        while not stop.is_set():
            left = None if seconds is None else seconds - (time.monotonic() - t0)
            if left is not None and left <= 0:
                break
            stop.wait(0.2 if left is None else min(0.2, left))
    except KeyboardInterrupt:
        reason[0] = "interrupt"
    finally:
        if main and old is not None:
            signal.signal(signal.SIGTERM, old)
    return WaitResult(reason[0], time.monotonic() - t0)
