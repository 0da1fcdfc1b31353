"""The scene drawn into a meshcat Visualizer: materials, tubes, floor, primitives, ellipsoids,
the robot's visual (or stick) model, ghost arms, camera, and a run's animation (the numpy
geometry behind them: `geometry`).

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
                          (control laws that use the GA's plan)
``predicted/<i>``         translucent purple ghosts of the predicted shapes q^(t_i*)
                          (control laws that use the prediction)
``target_frame``          a task with angular axes: the desired hand frame (R_d, p_d), a
                          triad of x, y, z bars (vermillion, green, blue)
``hand_frame``            ... and the hand frame (R, p), a thinner, shorter triad of the same
                          colours
``collision``             the robot's collision geometry (`Robot.collision`: primitives, mesh
                          hulls), translucent orange; drawn with ``show_collision=True``
                          (toggle it in the viewer's scene tree, or ``set_visible``)
``closest/{p1,p2,gap}``   the closest pair of the whole body and the scene: its witness
                          points on the robot (p1) and on the obstacle (p2), and the segment
                          between them, vermilion; animated along a replay
========================  ===================================================================

meshcat 0.3.2 pitfall handled here: camera settings go through the scene tree
(``/Cameras/default`` and its ``rotated/<object>``), never pinocchio's setCameraPosition /
captureImage (they call methods 0.3.2 does not have).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pinocchio as pin

from ...control import law_class
from .geometry import (
    _auto_ellipsoid_scale,
    _closest_transforms,
    _ellipsoid_transforms,
    _embed,
    _frames_along,
    _scene_points,
    _se3_matrix,
    _target_rotation,
)
from .transport import _Raw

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
    "collision": (0xE69F00, 0.35),
    "closest": (0xD55E00, 1.0),
}
#: Colours of the x, y, z bars of the frame triads.
TRIAD_COLORS = (0xD55E00, 0x009E73, 0x0072B2)
#: (length, width) [m] of the target frame's and the hand frame's triad bars.
TRIAD_SIZES_M = {"target_frame": (0.10, 0.006), "hand_frame": (0.07, 0.012)}

_PATH_RADIUS_M = 0.004
_TRACE_RADIUS_M = 0.003
_CLOSEST_POINT_M = 0.008
_CLOSEST_GAP_RADIUS_M = 0.002


def _rgba(key: str) -> list[float]:
    c, a = COLORS[key]
    return [((c >> 16) & 255) / 255, ((c >> 8) & 255) / 255, (c & 255) / 255, a]


# ===== drawing helpers ============================================================================


def _draw_triad(vis, length: float, width: float) -> None:
    """A frame's x, y, z axes as three bars (`TRIAD_COLORS`) from the node's origin."""
    import meshcat.geometry as mg

    for i, (axis, color) in enumerate(zip("xyz", TRIAD_COLORS, strict=True)):
        size = [width] * 3
        size[i] = length
        offset = np.zeros(3)
        offset[i] = 0.5 * length
        vis[axis].set_object(mg.Box(size), mg.MeshPhongMaterial(color=color))
        vis[axis].set_transform(_se3_matrix(p=offset))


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


#: The rotation about x by +90 deg, taking meshcat's cylinder axis (local y) onto local z.
_Y_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _draw_primitive(vis, prim, key: str) -> None:
    import meshcat.geometry as mg

    from ...avoidance.scene import Box, Capsule, Cylinder, Sphere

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
    elif isinstance(prim, Cylinder):  # meshcat's cylinder axis is its local y: turn y onto z
        vis.set_object(mg.Cylinder(prim.height, prim.radius), mat)
        vis.set_transform(_se3_matrix(prim.R @ _Y_TO_Z, prim.center))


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


def _ghost_flags(controller: str | None) -> tuple[bool, bool]:
    """(show_imaginary, show_predicted) for a control law, from the control-law registry: the
    imaginary manipulators for a law that uses the GA's plan (``uses_plan``), the predicted
    shapes for one that uses the prediction (``uses_prediction``); both for None.

    Raises:
        SettingError: `controller` is not a registered control law.
    """
    if controller is None:
        return True, True
    law = law_class(controller)
    return bool(law.uses_plan), bool(law.uses_prediction)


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
        show_collision: bool = False,
    ):
        import meshcat.geometry as mg

        self.vis, self.robot, self.scene = vis, robot, scene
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
        self.collision_arm = (
            _Arm(robot, robot.collision, vis, "collision", color=_rgba("collision"))
            if show_collision
            else None
        )
        # the closest pair of the whole body and the scene
        self.has_closest = scene is not None and bool(scene.primitives)
        if self.has_closest:
            from ...avoidance.body import BodyDistances

            self._body = BodyDistances(robot, scene)
            for name in ("p1", "p2"):
                vis["closest"][name].set_object(mg.Sphere(_CLOSEST_POINT_M), _material("closest"))
            vis["closest"]["gap"].set_object(
                mg.Cylinder(1.0, _CLOSEST_GAP_RADIUS_M), _material("closest")
            )
        self.ghosts: dict[str, list[_Arm]] = {"imaginary": [], "predicted": []}
        for kind, show in (("imaginary", show_imaginary), ("predicted", show_predicted)):
            if not show:
                continue
            rgba = _rgba(kind)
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
        # the target and hand frames of a task with angular axes
        self.frames = bool(robot.rotation_axes)
        if self.frames:
            for name, (length, width) in TRIAD_SIZES_M.items():
                _draw_triad(vis[name], length, width)
        self.show_pose(q0)

    # ----- a single pose (live frames) ---------------------------------------------------------
    def show_pose(self, q, q_tilde=None, q_pred=None, r_d=None) -> None:
        q = np.asarray(q, float)
        self.arm.display(q)
        if self.collision_arm is not None:
            self.collision_arm.display(q)
        if self.has_closest:
            p1, p2, quat, length = _closest_transforms(self._body, q[None])
            R = pin.Quaternion(*np.roll(quat[0], 1)).toRotationMatrix()
            self.vis["closest"]["p1"].set_transform(_se3_matrix(p=p1[0]))
            self.vis["closest"]["p2"].set_transform(_se3_matrix(p=p2[0]))
            self.vis["closest"]["gap"].set_transform(
                _se3_matrix(R, 0.5 * (p1[0] + p2[0]), (1.0, max(length[0], 1e-6), 1.0))
            )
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
        if self.frames:
            hand = self.robot.hand_pose(q)
            self.vis["hand_frame"].set_transform(np.array(hand.homogeneous))
            if r_d is not None and np.size(r_d) == self.robot.task_size:
                R_d = _target_rotation(self.robot, r_d)
                self.vis["target_frame"].set_transform(_se3_matrix(R_d, _embed(self.robot, r_d)))

    def add_trace(self, chunk_id: int, points: np.ndarray) -> None:
        if len(points) >= 2:
            self.vis["hand_trace"][f"c{chunk_id:05d}"].set_object(
                _tube(points, _TRACE_RADIUS_M, sides=6), _material("hand_trace")
            )

    # ----- a whole run (animation) -------------------------------------------------------------
    def animation(self, run, repetitions: int = 1000) -> dict:
        """The ``set_animation`` command of a run: every moving node keyed at run.t [s]."""
        t = np.asarray(run.t, np.float32)
        clips = _arm_clips(self.arm, run.q, t)
        if self.collision_arm is not None:
            clips += _arm_clips(self.collision_arm, run.q, t)
        offsets = getattr(run, "obstacle_offsets", None)
        if self.has_closest:
            clips += _closest_clips(self._body, run.q, t, self._scenes(offsets))
        if offsets is not None and self.scene is not None:
            clips += _obstacle_clips(self.scene, offsets, t)
        for kind, Q in (("imaginary", run.q_tilde), ("predicted", run.q_pred)):
            for i, ghost in enumerate(self.ghosts[kind]):
                finite = np.all(np.isfinite(Q[:, i]), axis=-1)
                clips += _arm_clips(ghost, Q[:, i], t)
                visible = _visibility(t, [bool(v) for v in finite])
                clips.append(_clip(f"/meshcat/{ghost.root}", [visible]))
        pos, quat, scale = _ellipsoid_transforms(self.robot, run.q, self.ellipsoid_scale)
        for j, path in enumerate(self.ellipsoid_paths):
            tracks = [
                _track("position", "vector3", t, pos[:, j]),
                _track("quaternion", "quaternion", t, quat[:, j]),
                _track("scale", "vector3", t, scale[:, j]),
            ]
            clips.append(_clip(path, tracks))
        desired = _track("position", "vector3", t, _embed(self.robot, run.r_d))
        clips.append(_clip("/meshcat/desired", [desired]))
        if self.frames and run.R is not None and run.R_d is not None:
            for name, p, R in (("target_frame", run.r_d, run.R_d), ("hand_frame", run.r, run.R)):
                quat = np.array([pin.Quaternion(Ri).coeffs() for Ri in R])
                frame = [
                    _track("position", "vector3", t, _embed(self.robot, p)),
                    _track("quaternion", "quaternion", t, quat),
                ]
                clips.append(_clip(f"/meshcat/{name}", frame))
        clips += self._trace_clips(_embed(self.robot, run.r), t)
        return {
            "type": "set_animation",
            "path": "",
            "animations": clips,
            "options": {"play": True, "repetitions": int(repetitions)},
        }

    def _scenes(self, offsets: np.ndarray | None) -> list | None:
        """The scene at each frame of a run whose obstacles move (its recorded
        `Run.obstacle_offsets` applied to the primitives), None for a fixed scene."""
        if offsets is None or self.scene is None:
            return None
        from ...avoidance.scene import Scene, translated

        prims, rho = self.scene.primitives, self.scene.rho
        return [Scene([translated(p, o) for p, o in zip(prims, off, strict=True)], rho)
                for off in offsets]  # fmt: skip

    def _trace_clips(self, r: np.ndarray, t: np.ndarray) -> list[dict]:
        """The hand trace `r` in chunks, each revealed at its end time (discrete visibility
        tracks); draws the chunks and records their end times in `trace_end_times`."""
        edges = np.unique(np.linspace(0, len(t) - 1, min(len(t), 61)).round().astype(int))
        self.trace_end_times = []
        clips = []
        for c, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
            self.add_trace(c, r[a : b + 1])
            self.trace_end_times.append(float(t[b]))
            times = np.array([0.0, t[b]], np.float32) if t[b] > 0 else np.array([0.0])
            vals = [False, True] if t[b] > 0 else [True]
            clips.append(_clip(f"/meshcat/hand_trace/c{c:05d}", [_visibility(times, vals)]))
        return clips


# ----- animation clips (meshcat's set_animation format) -------------------------------------------


def _packed(x) -> Any:
    """`x` as meshcat's packed float32 array."""
    from meshcat.geometry import pack_numpy_array

    return pack_numpy_array(np.ascontiguousarray(x, np.float32).reshape(-1, 1))["array"]


def _track(name: str, kind: str, times, values) -> dict:
    """A keyframe track of the property `name` (a "vector3", "quaternion" ...)."""
    return {"name": "." + name, "type": kind, "times": _packed(times), "values": _packed(values)}


def _visibility(times, values: list[bool]) -> dict:
    """A discrete (step) track of the node's visibility."""
    return {
        "name": ".visible",
        "type": "boolean",
        "times": _packed(times),
        "values": values,
        "interpolation": 2300,
    }


def _clip(path: str, tracks: list[dict]) -> dict:
    """The animation of the node `path`: its tracks."""
    return {"path": path, "clip": {"fps": 1.0, "name": "default", "tracks": tracks}}


def _obstacle_clips(scene, offsets: np.ndarray, t: np.ndarray) -> list[dict]:
    """The clips of the primitives that move (`Run.obstacle_offsets` (T, k, 3)): each node's
    position along the run (a box's, sphere's or cylinder's node sits at its centre; a
    capsule's children are placed in the world, so its node moves by the offset)."""
    from ...avoidance.scene import Capsule

    clips = []
    for j, prim in enumerate(scene.primitives):
        if not np.any(offsets[:, j]):
            continue
        base = np.zeros(3) if isinstance(prim, Capsule) else np.asarray(prim.center, float)
        name = "target_object" if j == 0 else f"obstacle_{j}"
        track = _track("position", "vector3", t, base + offsets[:, j])
        clips.append(_clip(f"/meshcat/scene/{name}", [track]))
    return clips


def _closest_clips(body, Q: np.ndarray, t: np.ndarray, scenes: list | None = None) -> list[dict]:
    """The clips of the closest pair of the whole body and the scene along Q (`scenes`: the
    scene at each frame, where its obstacles move): its witness points and the segment
    between them."""
    p1, p2, quat, length = _closest_transforms(body, Q, scenes)
    scale = np.stack([np.ones_like(length), np.maximum(length, 1e-6), np.ones_like(length)], 1)
    gap = [
        _track("position", "vector3", t, 0.5 * (p1 + p2)),
        _track("quaternion", "quaternion", t, quat),
        _track("scale", "vector3", t, scale),
    ]
    return [
        _clip("/meshcat/closest/p1", [_track("position", "vector3", t, p1)]),
        _clip("/meshcat/closest/p2", [_track("position", "vector3", t, p2)]),
        _clip("/meshcat/closest/gap", gap),
    ]


def _arm_clips(arm, Q: np.ndarray, t: np.ndarray) -> list[dict]:
    """The clips of an arm's link geometries along the configurations Q, keyed at t."""
    pos, quat = arm.placements(Q)
    return [
        _clip(
            path,
            [
                _track("position", "vector3", t, pos[:, g]),
                _track("quaternion", "quaternion", t, quat[:, g]),
            ],
        )
        for g, path in enumerate(arm.node_paths)
    ]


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
        if robot.m_links == 2:  # planar: from above, slightly tilted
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
