"""MeshCat views of a tracking run: live streaming, replay of saved runs, static HTML export.

What is drawn (node names under ``/meshcat``; colours in `COLORS`, legend in the README):

========================  ===================================================================
``robot``                 the manipulator (Pinocchio's MeshcatVisualizer, URDF colours)
``scene/target_object``   the target object (the scene's first primitive), brown
``scene/obstacle_<j>``    the other primitives, translucent red
``path``                  the desired hand path r_d(t), a green tube
``desired``               the current desired hand point r_d(t), a green ball
``hand_trace``            the hand's trace r(t) so far, a black tube (one chunk per frame)
``ellipsoids/<frame>``    the avoidance manipulability ellipsoid {M_i l : |l| <= 1} (eq 6) of
                          every link point, at the point, scaled for visibility; degenerate
                          axes are drawn flat; sky blue
``imaginary/<i>``         translucent blue ghosts of the imaginary manipulators q~_d(t_i*)
``predicted/<i>``         translucent purple ghosts of the predicted shapes q^(t_i*)
                          (predictive controller only)
========================  ===================================================================

Entry points:

- `MeshcatServer` (from `amsip_pin.meshcat_server`): a local, drained, always-killed server.
- `LiveView`: stream frames while `simulate` runs (``callback=lv.on_step``), throttled.
- `replay`: a saved run as a MeshCat animation (play / pause / scrub in the browser).
- `export_html`: the same animation as one self-contained HTML file (no server, no network).
- `screenshot_png`: a PNG of the view rendered in headless Chromium.
- `wait`: block until Ctrl-C / SIGTERM (for the command line).

meshcat 0.3.2 pitfalls handled here: camera settings go through the scene tree
(``/Cameras/default`` and its ``rotated/<object>``), never pinocchio's setCameraPosition /
captureImage (they call methods 0.3.2 does not have); every ZMQ request has a time-out, so
`LiveView.get_image` cannot block forever when no browser is connected.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import signal
import tempfile
import threading
import time
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .exceptions import SettingError, ViewerError
from .meshcat_server import MeshcatServer
from .results import atomic_write_bytes, atomic_write_text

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
]

#: Colours (0xRRGGBB) and opacities of the drawn items (Okabe-Ito-like, colour-blind safe).
COLORS = {
    "target_object": (0x8C6D46, 0.85),
    "obstacle": (0xCC3311, 0.55),
    "path": (0x009E73, 1.0),
    "desired": (0x009E73, 1.0),
    "hand_trace": (0x222222, 1.0),
    "ellipsoid": (0x56B4E9, 0.45),
    "imaginary": (0x0072B2, 0.22),
    "predicted": (0xAA3377, 0.22),
}
#: Debian's Chromium, driven by Playwright (never ``playwright install``).
CHROMIUM = "/usr/bin/chromium"
#: Time-out [s] of one ZMQ request to the MeshCat server.
ZMQ_TIMEOUT_S = 10.0
#: Drawn size [m] of a large ellipsoid semi-axis (see `_auto_ellipsoid_scale`).
ELLIPSOID_SIZE_M = 0.15
#: Semi-axis [m] of a degenerate (zero) ellipsoid axis: drawn flat, not invisible.
ELLIPSOID_FLAT_M = 0.002

_PATH_RADIUS_M = 0.004
_TRACE_RADIUS_M = 0.003


def _import_meshcat():
    """Import meshcat without its DeprecationWarning (its visualizer imports the server module,
    which installs pyzmq's deprecated tornado ioloop)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.geometry  # noqa: F401
    return meshcat


# ===== windows: where the commands go ============================================================


class _ZmqWindow:
    """A meshcat ``ViewerWindow`` look-alike with time-outs on every request (thread-safe).

    meshcat 0.3.2's REQ socket blocks forever when the server does not answer (e.g.
    ``capture_image`` with no browser); here a time-out raises `ViewerError` and the socket is
    rebuilt, so the caller can go on.
    """

    def __init__(self, zmq_url: str, web_url: str, timeout_s: float = ZMQ_TIMEOUT_S):
        import zmq

        self._zmq = zmq
        self.zmq_url, self.web_url, self.timeout_s = zmq_url, web_url, timeout_s
        self.context = zmq.Context.instance()
        self.lock = threading.RLock()
        self.server_proc = None
        self._batch, self._batch_owner = None, None
        self._connect()

    def _connect(self):
        zmq = self._zmq
        self.zmq_socket = self.context.socket(zmq.REQ)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self.zmq_socket.setsockopt(zmq.RCVTIMEO, int(self.timeout_s * 1000))
        self.zmq_socket.setsockopt(zmq.SNDTIMEO, int(self.timeout_s * 1000))
        self.zmq_socket.connect(self.zmq_url)

    def _request(self, frames: list[bytes], timeout_s: float | None = None) -> bytes:
        zmq = self._zmq
        with self.lock:
            try:
                if timeout_s is not None:
                    self.zmq_socket.setsockopt(zmq.RCVTIMEO, int(timeout_s * 1000))
                self.zmq_socket.send_multipart(frames)
                return self.zmq_socket.recv()
            except zmq.Again as exc:
                self.zmq_socket.close(linger=0)
                self._connect()
                raise ViewerError(
                    f"the MeshCat server at {self.zmq_url} did not answer "
                    f"{frames[0].decode()!r} within "
                    f"{timeout_s or self.timeout_s:.1f} s"
                ) from exc
            finally:
                if timeout_s is not None and not self.zmq_socket.closed:
                    self.zmq_socket.setsockopt(zmq.RCVTIMEO, int(self.timeout_s * 1000))

    def send(self, command) -> None:
        import umsgpack

        data = command.lower()
        frames = [data["type"].encode(), data["path"].encode(), umsgpack.packb(data)]
        if self._batch is not None and threading.get_ident() == self._batch_owner:
            self._batch.extend(frames)
        else:
            self._request(frames)

    @contextlib.contextmanager
    def batch(self):
        """Send the commands issued in the block as one request (one ZMQ round trip)."""
        with self.lock:
            if self._batch is not None:  # nested: the outer block sends
                yield
                return
            self._batch, self._batch_owner = [], threading.get_ident()
            try:
                yield
                frames = self._batch
            finally:
                self._batch, self._batch_owner = None, None
            if frames:
                self._request([b"batch", *frames])

    def n_browsers(self) -> int:
        """Number of browsers connected to the server."""
        return int(self._request([b"n_browsers"]))

    def get_image(self, timeout_s: float = 10.0):
        """The browser's current rendering as a PIL image; `ViewerError` after `timeout_s`."""
        import io

        import umsgpack
        from meshcat.commands import CaptureImage
        from PIL import Image

        data = CaptureImage().lower()
        reply = self._request([b"capture_image", b"", umsgpack.packb(data)], timeout_s)
        if reply.startswith(b"error"):
            raise ViewerError(f"cannot capture an image: {reply.decode()}")
        return Image.open(io.BytesIO(reply))

    def close(self):
        with self.lock:
            if not self.zmq_socket.closed:
                self.zmq_socket.close(linger=0)


class _RecordingWindow:
    """Collects the commands a browser would get on connecting (the server's scene tree)."""

    def __init__(self):
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()
        self.web_url = None
        self.lock = threading.RLock()

    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import find_node

        data = command.lower()
        packed = umsgpack.packb(data)
        path = [p for p in data["path"].split("/") if p]
        node = find_node(self.tree, path)
        kind = data["type"]
        if kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        elif kind == "delete":
            raise ViewerError("delete is not supported by the static HTML recorder")

    @contextlib.contextmanager
    def batch(self):
        yield

    def commands(self) -> list[bytes]:
        from meshcat.servers.tree import walk

        out, animations = [], []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                animations.append(node.animation)
        return out + animations  # animations last: their targets must exist

    def close(self):
        pass


class _Raw:
    """A ready-lowered meshcat command."""

    def __init__(self, data: dict):
        self.data = data

    def lower(self) -> dict:
        return self.data


# ===== geometry helpers ==========================================================================


def _embed(robot, r) -> np.ndarray:
    """Task-space points (..., m) -> world points (..., 3) (missing axes are 0)."""
    r = np.asarray(r, float)
    out = np.zeros(r.shape[:-1] + (3,))
    out[..., list(robot.task_axes)] = r
    return out


def _frames_along(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation-minimising normals/binormals along a polyline (N, 3)."""
    N = len(points)
    tang = (
        np.gradient(points, axis=0)
        if N > 2
        else np.repeat((points[-1] - points[0])[None], N, axis=0)
    )
    tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-12)
    ref = np.array([0.0, 0.0, 1.0]) if abs(tang[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    nrm = np.empty_like(points)
    nrm[0] = np.cross(tang[0], ref)
    nrm[0] /= np.linalg.norm(nrm[0])
    for i in range(1, N):  # project the previous normal (parallel transport, good enough here)
        v = nrm[i - 1] - tang[i] * (nrm[i - 1] @ tang[i])
        L = np.linalg.norm(v)
        if L < 1e-9:
            v = np.cross(tang[i], ref)
            L = np.linalg.norm(v) or 1.0
        nrm[i] = v / L
    return nrm, np.cross(tang, nrm)


def _tube(points, radius: float, sides: int = 8):
    """A closed-ended tube mesh along a polyline (meshcat TriangularMeshGeometry)."""
    import meshcat.geometry as mg

    P = np.asarray(points, float)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-9])
    P = P[keep]
    if len(P) < 2:
        P = np.vstack([P[:1], P[:1] + [1e-6, 0, 0]])
    nrm, bin_ = _frames_along(P)
    ang = 2 * np.pi * np.arange(sides) / sides
    ring = (
        np.cos(ang)[None, :, None] * nrm[:, None, :] + np.sin(ang)[None, :, None] * bin_[:, None, :]
    )
    V = (P[:, None, :] + radius * ring).reshape(-1, 3)
    V = np.vstack([V, P[0], P[-1]])
    faces = []
    N = len(P)
    for i in range(N - 1):
        for j in range(sides):
            a, b = i * sides + j, i * sides + (j + 1) % sides
            c, d = a + sides, b + sides
            faces += [(a, b, d), (a, d, c)]
    c0, c1 = len(V) - 2, len(V) - 1
    for j in range(sides):
        faces.append((c0, (j + 1) % sides, j))
        last = (N - 1) * sides
        faces.append((c1, last + j, last + (j + 1) % sides))
    return mg.TriangularMeshGeometry(V.astype(np.float32), np.asarray(faces, np.uint32))


def _material(key: str, **kw):
    import meshcat.geometry as mg

    color, opacity = COLORS[key]
    return mg.MeshPhongMaterial(
        color=color, opacity=opacity, transparent=opacity < 1.0, depthWrite=opacity >= 1.0, **kw
    )


def _se3_matrix(R=None, p=(0.0, 0.0, 0.0), scale=None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if scale is not None:
        T[:3, :3] = T[:3, :3] @ np.diag(scale)
    T[:3, 3] = p
    return T


def _draw_floor(vis, half_m: float = 1.0, step_m: float = 0.1) -> None:
    """A grey grid on the floor z = 0 (world x-y plane), 0.1 m cells."""
    import meshcat.geometry as mg

    ticks = np.arange(-half_m, half_m + 1e-9, step_m)
    segs = []
    for v in ticks:
        segs += [(v, -half_m, 0.0), (v, half_m, 0.0), (-half_m, v, 0.0), (half_m, v, 0.0)]
    pts = np.asarray(segs, np.float32).T
    pts[2] -= 1e-3
    vis.set_object(mg.LineSegments(mg.PointsGeometry(pts), mg.LineBasicMaterial(color=0xB4B4B4)))


def _draw_primitive(vis, prim, key: str) -> None:
    import meshcat.geometry as mg

    from .scene import Box, Capsule, Sphere

    mat = _material(key)
    if isinstance(prim, Box):
        vis.set_object(mg.Box(list(prim.size)), mat)
        vis.set_transform(_se3_matrix(prim.R, prim.center))
    elif isinstance(prim, Sphere):
        vis.set_object(mg.Sphere(prim.radius), mat)
        vis.set_transform(_se3_matrix(p=prim.center))
    elif isinstance(prim, Capsule):
        a, b = np.asarray(prim.a), np.asarray(prim.b)
        vis["body"].set_object(_tube([a, b], prim.radius, sides=24), mat)
        for name, c in (("cap_a", a), ("cap_b", b)):
            vis[name].set_object(mg.Sphere(prim.radius), mat)
            vis[name].set_transform(_se3_matrix(p=c))


def _ellipsoid_transforms(robot, q, scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions (..., k, 3), quaternions xyzw (..., k, 4) and scales (..., k, 3) of the link
    points' ellipsoids (eq 6) at q (n,) or (T, n); radii times `scale` [m], floored flat."""
    from .manipulability import avoidance_ellipsoids

    q = np.atleast_2d(q)
    U, s = avoidance_ellipsoids(robot, q)  # (T, k, m, m), (T, k, m)
    kin = robot.kinematics(q)
    T_, k, m = s.shape
    R = np.zeros((T_, k, 3, 3))
    sc = np.full((T_, k, 3), ELLIPSOID_FLAT_M)
    ax = list(robot.task_axes)
    for j in range(m):
        R[:, :, ax, j] = U[:, :, :, j]
        sc[:, :, j] = np.maximum(scale * s[:, :, j], ELLIPSOID_FLAT_M)
    if m == 2:  # planar: the third axis is the missing world axis
        other = [a for a in range(3) if a not in ax]
        R[:, :, other[0], 2] = 1.0
    elif m < 2:
        raise SettingError("task_axes", robot.task_axes, "2 or 3 task axes for the view")
    det = np.linalg.det(R)
    R[..., :, 2] *= np.where(det < 0, -1.0, 1.0)[..., None]
    quat = np.array([pin.Quaternion(Ri).coeffs() for Ri in R.reshape(-1, 3, 3)])
    return kin.r_links, quat.reshape(T_, k, 4), sc


def _auto_ellipsoid_scale(robot, q0=None) -> float:
    """Drawing scale of the ellipsoids, the same for every view of a robot: the 90th percentile
    of the largest semi-axis over 200 seeded random configurations is drawn ELLIPSOID_SIZE_M."""
    from .manipulability import avoidance_ellipsoids

    q = robot.random_q(np.random.default_rng(5), 200, margin=0.05)
    _, s = avoidance_ellipsoids(robot, q)
    big = float(np.percentile(s.max(axis=(-1, -2)), 90)) if np.size(s) else 0.0
    return ELLIPSOID_SIZE_M / big if big > 1e-9 else 1.0


def _visual_model(robot) -> pin.GeometryModel:
    """The robot's visual geometry: from its URDF, or a stick figure when it has none."""
    if robot.urdf_path is not None:
        try:
            return pin.buildGeomFromUrdf(
                robot.model,
                str(robot.urdf_path),
                pin.GeometryType.VISUAL,
                package_dirs=[str(d) for d in robot.package_dirs],
            )
        except Exception as exc:  # pinocchio raises RuntimeError/ValueError with its own text
            warnings.warn(
                f"visual geometry of {robot.urdf_path} not loaded ({exc}); drawing a stick figure",
                stacklevel=3,
            )
    return _stick_model(robot)


def _stick_model(robot) -> pin.GeometryModel:
    import coal

    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    pin.updateFramePlacements(model, data)
    gm = pin.GeometryModel()
    ends = [(j, data.oMi[j]) for j in range(1, model.njoints)]
    ends.append((model.frames[robot.hand_frame_id].parentJoint, data.oMf[robot.hand_frame_id]))
    for (j0, M0), (_j1, M1) in zip(ends[:-1], ends[1:], strict=True):
        d = M1.translation - M0.translation
        L = float(np.linalg.norm(d))
        if L < 1e-6:
            continue
        R = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), d / L).toRotationMatrix()
        world = pin.SE3(R, 0.5 * (M0.translation + M1.translation))
        parent = data.oMi[j0]
        geom = pin.GeometryObject(
            f"stick_{j0}", j0, parent.inverse() * world, coal.Capsule(0.02, 0.5 * L)
        )
        geom.meshColor = np.array([0.8, 0.8, 0.8, 1.0])
        gm.addGeometryObject(geom)
    return gm


class _Arm:
    """One drawn instance of the robot (the real one or a ghost), via pinocchio's
    MeshcatVisualizer; placements computed with the instance's own `pin.Data`."""

    def __init__(self, robot, visual_model, vis, root: str, color=None):
        from pinocchio.visualize import MeshcatVisualizer

        self.robot, self.root = robot, root
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.pin_vis = MeshcatVisualizer(robot.model, None, visual_model)
            self.pin_vis.initViewer(viewer=vis)
            self.pin_vis.loadViewerModel(rootNodeName=root, visual_color=color)
        self.node_paths = [
            f"/meshcat/{self.pin_vis.getViewerNodeName(g, pin.GeometryType.VISUAL)}"
            for g in visual_model.geometryObjects
        ]
        self.mesh_scales = [np.asarray(g.meshScale, float) for g in visual_model.geometryObjects]
        self.vis = vis[root]
        self.visible = True

    def display(self, q) -> None:
        """Place every visual at q: one ``set_transform`` per visual, the 4x4 matrix packed as
        one float32 array (what pinocchio's ``display`` sends, without its per-float packing)."""
        import umsgpack

        pv = self.pin_vis
        model, data, gm, gd = pv.model, pv.data, pv.visual_model, pv.visual_data
        pin.forwardKinematics(model, data, np.asarray(q, float))
        pin.updateGeometryPlacements(model, data, gm, gd)
        send = self.vis.window.send
        for g, path in enumerate(self.node_paths):
            T = gd.oMg[g].homogeneous
            T[:3, :3] *= self.mesh_scales[g][None, :]
            send(
                _Raw(
                    {
                        "type": "set_transform",
                        "path": path,
                        "matrix": umsgpack.Ext(0x17, T.T.astype("<f4").tobytes()),
                    }
                )
            )

    def set_visible(self, visible: bool) -> None:
        if visible != self.visible:
            self.vis.set_property("visible", bool(visible))
            self.visible = bool(visible)

    def placements(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (T, g, 3) and quaternions xyzw (T, g, 4) of every visual along Q (T, n)."""
        pv = self.pin_vis
        model, data, gm, gd = pv.model, pv.data, pv.visual_model, pv.visual_data
        G = len(gm.geometryObjects)
        pos, quat = np.zeros((len(Q), G, 3)), np.zeros((len(Q), G, 4))
        for t, q in enumerate(Q):
            if not np.all(np.isfinite(q)):
                q = pin.neutral(model)
            pin.forwardKinematics(model, data, q)
            pin.updateGeometryPlacements(model, data, gm, gd)
            for g in range(G):
                M = gd.oMg[g]
                pos[t, g] = M.translation
                quat[t, g] = pin.Quaternion(M.rotation).coeffs()
        return pos, quat


# ===== the scene =================================================================================


class _SceneView:
    """Everything drawn for one scenario into one meshcat Visualizer (live or recording)."""

    def __init__(
        self,
        vis,
        robot,
        scene,
        q0,
        path_points,
        n_preview: int,
        show_imaginary: bool = True,
        show_predicted: bool = True,
        ellipsoid_scale: float | None = None,
        camera=None,
    ):
        import meshcat.geometry as mg

        self.vis, self.robot = vis, robot
        self.visual_model = _visual_model(robot)
        self.ellipsoid_scale = (
            _auto_ellipsoid_scale(robot, q0) if ellipsoid_scale is None else float(ellipsoid_scale)
        )
        _set_camera(vis, robot, scene, q0, path_points, camera)
        _draw_floor(vis["floor"])
        # scene
        for j, prim in enumerate(scene.primitives if scene is not None else ()):
            name = "target_object" if j == 0 else f"obstacle_{j}"
            _draw_primitive(vis["scene"][name], prim, "target_object" if j == 0 else "obstacle")
        # path and desired point
        vis["path"].set_object(_tube(path_points, _PATH_RADIUS_M), _material("path"))
        vis["desired"].set_object(mg.Sphere(0.012), _material("desired"))
        vis["desired"].set_transform(_se3_matrix(p=path_points[0]))
        # arms
        self.arm = _Arm(robot, self.visual_model, vis, "robot")
        self.ghosts: dict[str, list[_Arm]] = {"imaginary": [], "predicted": []}
        for kind, show in (("imaginary", show_imaginary), ("predicted", show_predicted)):
            if not show:
                continue
            c, a = COLORS[kind]
            rgba = [((c >> 16) & 255) / 255, ((c >> 8) & 255) / 255, (c & 255) / 255, a]
            for i in range(1, n_preview + 1):
                self.ghosts[kind].append(
                    _Arm(robot, self.visual_model, vis, f"{kind}/{i}", color=rgba)
                )
        # ellipsoids
        self.ellipsoid_paths = []
        for f in robot.link_frames:
            node = vis["ellipsoids"][f]
            node.set_object(mg.Sphere(1.0), _material("ellipsoid"))
            self.ellipsoid_paths.append(f"/meshcat/ellipsoids/{f}")
        self.show_pose(q0)

    # ----- a single pose (live frames) ---------------------------------------------------------
    def show_pose(self, q, q_tilde=None, q_pred=None, r_d=None) -> None:
        q = np.asarray(q, float)
        self.arm.display(q)
        for kind, Q in (("imaginary", q_tilde), ("predicted", q_pred)):
            for i, ghost in enumerate(self.ghosts[kind]):
                qi = None if Q is None or i >= len(Q) else np.asarray(Q[i], float)
                ok = qi is not None and bool(np.all(np.isfinite(qi)))
                ghost.set_visible(ok)
                if ok:
                    ghost.display(qi)
        pos, quat, scale = _ellipsoid_transforms(self.robot, q, self.ellipsoid_scale)
        for j, f in enumerate(self.robot.link_frames):
            R = pin.Quaternion(*np.roll(quat[0, j], 1)).toRotationMatrix()  # (w, x, y, z)
            self.vis["ellipsoids"][f].set_transform(_se3_matrix(R, pos[0, j], scale[0, j]))
        if r_d is not None:
            self.vis["desired"].set_transform(_se3_matrix(p=_embed(self.robot, r_d)))

    def add_trace(self, chunk_id: int, points: np.ndarray) -> None:
        if len(points) >= 2:
            self.vis["hand_trace"][f"c{chunk_id:05d}"].set_object(
                _tube(points, _TRACE_RADIUS_M, sides=6), _material("hand_trace")
            )

    # ----- a whole run (animation) -------------------------------------------------------------
    def animation(self, run, repetitions: int = 1000) -> dict:
        """The ``set_animation`` command of a run: every moving node keyed at run.t [s]."""
        from meshcat.geometry import pack_numpy_array

        t = np.asarray(run.t, np.float32)

        def arr(x):
            return pack_numpy_array(np.ascontiguousarray(x, np.float32).reshape(-1, 1))["array"]

        def track(name, kind, values, times=t):
            return {"name": "." + name, "type": kind, "times": arr(times), "values": arr(values)}

        anims = []

        def add(path, tracks):
            anims.append({"path": path, "clip": {"fps": 1.0, "name": "default", "tracks": tracks}})

        def add_arm(arm, Q):
            pos, quat = arm.placements(Q)
            for g, path in enumerate(arm.node_paths):
                add(
                    path,
                    [
                        track("position", "vector3", pos[:, g]),
                        track("quaternion", "quaternion", quat[:, g]),
                    ],
                )

        add_arm(self.arm, run.q)
        for kind, Q in (("imaginary", run.q_tilde), ("predicted", run.q_pred)):
            for i, ghost in enumerate(self.ghosts[kind]):
                finite = np.all(np.isfinite(Q[:, i]), axis=-1)
                add_arm(ghost, Q[:, i])
                add(
                    f"/meshcat/{ghost.root}",
                    [
                        {
                            "name": ".visible",
                            "type": "boolean",
                            "times": arr(t),
                            "values": [bool(v) for v in finite],
                            "interpolation": 2300,
                        }
                    ],
                )
        pos, quat, scale = _ellipsoid_transforms(self.robot, run.q, self.ellipsoid_scale)
        for j, path in enumerate(self.ellipsoid_paths):
            add(
                path,
                [
                    track("position", "vector3", pos[:, j]),
                    track("quaternion", "quaternion", quat[:, j]),
                    track("scale", "vector3", scale[:, j]),
                ],
            )
        add("/meshcat/desired", [track("position", "vector3", _embed(self.robot, run.r_d))])
        # hand trace: chunks revealed at their time (discrete visibility tracks)
        r = _embed(self.robot, run.r)
        edges = np.unique(np.linspace(0, len(t) - 1, min(len(t), 61)).round().astype(int))
        self.trace_end_times = []
        for c, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
            self.add_trace(c, r[a : b + 1])
            self.trace_end_times.append(float(t[b]))
            path = f"/meshcat/hand_trace/c{c:05d}"
            times = np.array([0.0, t[b]], np.float32) if t[b] > 0 else np.array([0.0])
            vals = [False, True] if t[b] > 0 else [True]
            add(
                path,
                [
                    {
                        "name": ".visible",
                        "type": "boolean",
                        "times": arr(times),
                        "values": vals,
                        "interpolation": 2300,
                    }
                ],
            )
        return {
            "type": "set_animation",
            "path": "",
            "animations": anims,
            "options": {"play": True, "repetitions": int(repetitions)},
        }


def _scene_points(robot, scene, q0, path_points) -> np.ndarray:
    """Points that the default camera keeps in view: path, scene, robot at q0, base."""
    from .scene import Box, Capsule, Sphere

    pts = [np.asarray(path_points, float).reshape(-1, 3), np.zeros((1, 3))]
    kin = robot.kinematics(q0)
    pts += [kin.seg_a[0], kin.seg_b[0], kin.r_hand]
    for prim in scene.primitives if scene is not None else ():
        if isinstance(prim, Box):
            corners = np.array(np.meshgrid(*[[-0.5, 0.5]] * 3)).reshape(3, -1).T
            pts.append(np.asarray(prim.center) + (corners * prim.size) @ prim.R.T)
        elif isinstance(prim, Sphere):
            pts.append(np.asarray(prim.center) + prim.radius * np.vstack([np.eye(3), -np.eye(3)]))
        elif isinstance(prim, Capsule):
            pts.append(np.array([prim.a, prim.b]))
    return np.vstack(pts)


def _set_camera(vis, robot, scene, q0, path_points, camera=None) -> None:
    """Aim the camera through the scene tree (meshcat 0.3.2 has no camera-target command).

    The viewer's orbit controls always look at the world origin, so the drawn content
    (``/meshcat``) and the ``/Grid`` and ``/Axes`` are shifted by -target; the eye goes to the
    position of ``/Cameras/default/rotated/<object>`` (three.js axes: x, z, -y).
    """
    if camera is None:
        pts = _scene_points(robot, scene, q0, path_points)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        target = 0.5 * (lo + hi)
        size = max(float(np.linalg.norm(hi - lo)), 0.4)
        if robot.m == 2:  # planar: from above, slightly tilted
            target[2] = 0.0
            direction = np.array([0.0, -0.35, 1.0])
        else:
            direction = np.array([0.8, -1.5, 0.75])
        eye_offset = 1.0 * size * direction / np.linalg.norm(direction)
    else:
        target, eye = (np.asarray(v, float) for v in camera)
        eye_offset = eye - target
    shift = _se3_matrix(p=-np.asarray(target, float))
    for node in ("/meshcat", "/Axes"):
        vis[node].set_transform(shift)
    vis["/Grid"].set_property("visible", False)  # replaced by the floor grid of _draw_floor
    x, y, z = eye_offset
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(x), float(z), float(-y)]
    )


def _path_points(sc, duration_s: float, samples: int = 200) -> np.ndarray:
    ts = np.linspace(0.0, duration_s, samples)
    return _embed(sc.robot, np.array([sc.path(t)[0] for t in ts]))


# ===== live view =================================================================================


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
        controller: The controller's name; the predicted ghosts are drawn only for
            "predictive" (None: drawn), the imaginary ones only for GA controllers.
        duration_s: Length of the desired path drawn [s] (default the scenario's).
        ellipsoid_scale: Drawn length [m] per unit semi-axis [m/rad] (default: one scale per
            robot, so that a large ellipsoid is drawn ELLIPSOID_SIZE_M; see
            `_auto_ellipsoid_scale`).
        camera: (target, eye) world points [m], or None for a view fitted to the path.
    """

    def __init__(
        self,
        scenario,
        fps: float = 30.0,
        realtime: bool = False,
        server: MeshcatServer | None = None,
        *,
        n_preview: int = 3,
        controller: str | None = None,
        duration_s: float | None = None,
        ellipsoid_scale: float | None = None,
        camera=None,
    ):
        meshcat = _import_meshcat()
        if not (np.isfinite(fps) and fps > 0):
            raise SettingError("fps", fps, "> 0 [frames/s]")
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
                show_imaginary=controller in (None, "multi-preview", "predictive"),
                show_predicted=controller in (None, "predictive"),
                ellipsoid_scale=ellipsoid_scale,
                camera=camera,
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
        self._latest = None
        self._latest_k = -1
        self._pushed_k = -1
        self.frames_pushed = 0
        self.push_time_s = 0.0
        self._cv = threading.Condition()
        self._stop = False
        self._error: BaseException | None = None
        self._wall0 = None
        self._closed = False
        self._thread = threading.Thread(target=self._pusher, name="amsip-liveview", daemon=True)
        self._thread.start()

    # ----- the simulation side ---------------------------------------------------------------
    def on_step(self, frame) -> None:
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

    def get_image(self, timeout_s: float = 10.0):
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

    def __exit__(self, *exc) -> None:
        self.close()


# ===== replay and export =========================================================================


def _run_view(run, vis, scenario=None, ellipsoid_scale=None, camera=None) -> _SceneView:
    sc = run.make_scenario() if scenario is None else scenario
    controller = run.settings.get("controller")
    q_tilde_any = bool(np.any(np.all(np.isfinite(run.q_tilde), axis=-1)))
    q_pred_ok = controller in (None, "predictive") and bool(np.all(np.isfinite(run.q_pred)))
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
    )


class Replay:
    """A saved run shown as a MeshCat animation on a server (play / pause / scrub)."""

    def __init__(
        self,
        run,
        server: MeshcatServer | None = None,
        *,
        scenario=None,
        ellipsoid_scale=None,
        camera=None,
    ):
        meshcat = _import_meshcat()
        self._own_server = server is None
        self.server = MeshcatServer() if server is None else server
        try:
            self._window = _ZmqWindow(self.server.zmq_url, self.server.web_url, timeout_s=60.0)
            self.viewer = meshcat.Visualizer(window=self._window)
            self.viewer.delete()
            view = _run_view(run, self.viewer, scenario, ellipsoid_scale, camera)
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

    def __exit__(self, *exc) -> None:
        self.close()


def replay(run, server: MeshcatServer | None = None, **kw) -> Replay:
    """Replay a `Run` as a MeshCat animation; returns a `Replay` (``.url``, ``.close()``).

    Keyword arguments: scenario (default ``run.make_scenario()``), ellipsoid_scale, camera.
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
    return keys


def static_html(
    source,
    *,
    animate: bool = True,
    t_s: float | None = None,
    scenario=None,
    ellipsoid_scale=None,
    camera=None,
    legend: bool = True,
) -> str:
    """The self-contained HTML of a run's animation (or of a scenario at q0).

    Args:
        source: A `Run` or a `Scenario`.
        animate: For a run: include the animation (else the pose at `t_s` only).
        t_s: For a static run view: the time shown [s] (default the end).
        scenario: For a run: its scenario (default ``run.make_scenario()``).
    """
    meshcat = _import_meshcat()
    window = _RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    if hasattr(source, "q_tilde"):  # a Run
        sc = source.make_scenario() if scenario is None else scenario
        view = _run_view(source, vis, sc, ellipsoid_scale, camera)
        anim = view.animation(source)
        if animate:
            window.send(_Raw(anim))
        else:
            k = len(source.t) - 1 if t_s is None else int(np.argmin(np.abs(source.t - t_s)))
            view.show_pose(source.q[k], source.q_tilde[k], source.q_pred[k], source.r_d[k])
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
        )
        scene = sc.scene
        title = f"amsip_pin scene: {getattr(sc, 'name', '')}"
    return _html_document(window.commands(), title, _legend_keys(view, scene) if legend else ())


def export_html(run, path, **kw) -> Path:
    """Write the self-contained static HTML of a run's animation (atomic); returns the path.

    The file embeds meshcat's viewer script and every command: it renders with no network and
    no server. Keyword arguments as `static_html`.
    """
    return atomic_write_text(path, static_html(run, **kw))


# ===== browser ===================================================================================


@contextlib.contextmanager
def headless_browser(width: int = 1280, height: int = 800, block_network: bool = True):
    """A Playwright page in headless Debian Chromium (software WebGL), closed on exit.

    Chromium's config and cache go to a temporary folder (nothing written to home). With
    `block_network`, every request that is not ``file:`` or ``data:`` is aborted.
    """
    if not Path(CHROMIUM).exists():
        raise ViewerError(f"{CHROMIUM} not found (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory(prefix="amsip-chromium-") as tmp:
        env = dict(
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
    source,
    path,
    *,
    t_s: float | None = None,
    width: int = 1280,
    height: int = 800,
    scenario=None,
    camera=None,
    legend: bool = True,
    timeout_s: float = 30.0,
) -> Path:
    """Render a MeshCat view of a `Scenario` (at q0) or a `Run` (at time `t_s`, default the
    end) in headless Chromium and write it as PNG (atomic); returns the path.

    No server is involved: the static HTML of `static_html` is rendered from a temporary file.
    """
    html = static_html(
        source, animate=False, t_s=t_s, scenario=scenario, camera=camera, legend=legend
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
