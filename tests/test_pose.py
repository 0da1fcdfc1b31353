"""The hand task with orientation (task axes 3-5): the task axes, SO(3) helpers, the pose
robot's Jacobians and AMSI against Robotics Toolbox, both backends, paths with orientation,
the repair and the GA, and tracking a `PosePath` with every controller (the hand's pose
judged from ``run.q`` by Pinocchio's forward kinematics, not by the package)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import amsip_pin as ap
from amsip_pin.kinematics.pose import (
    check_rotation,
    exp3,
    log3,
    parse_task_axes,
    task_error,
    task_vector,
)
from amsip_pin.sim.metrics import orientation_errors


@pytest.fixture(scope="module")
def panda6() -> ap.Robot:
    return ap.load_robot("panda", task_axes="pose")


@pytest.fixture(scope="module")
def pa10_6() -> ap.Robot:
    return ap.load_robot("pa10", task_axes=(0, 1, 2, 3, 4, 5))


def _world_pose(robot: ap.Robot, q: np.ndarray) -> pin.SE3:
    """The hand frame's pose by Pinocchio's own forward kinematics."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return pin.SE3(data.oMf[robot.model.getFrameId(robot.hand_frame)])


def _regular(robot: ap.Robot, rng, count: int, min_sv: float = 0.02) -> np.ndarray:
    """Random configurations whose 6 x n (task rows) hand Jacobian keeps s_min >= min_sv."""
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(robot.hand_frame)
    out = []
    while len(out) < count:
        q = robot.random_q(rng, margin=0.05)
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        if np.linalg.svd(J[list(robot.task_axes)], compute_uv=False)[-1] >= min_sv:
            out.append(q)
    return np.array(out)


# ----- task axes -----------------------------------------------------------------------------


def test_task_axes_shorthands_and_rules():
    assert parse_task_axes("pose") == (0, 1, 2, 3, 4, 5)
    assert parse_task_axes("position") == (0, 1, 2)
    assert parse_task_axes((0, 1, 5)) == (0, 1, 5)
    assert parse_task_axes(np.array([0, 2, 3])) == (0, 2, 3)
    for bad in ((3, 4, 5), (3, 0, 1), (0, 1, 1), (0, 6), (), "full", None, (0, True), 2):
        with pytest.raises(ap.SettingError, match="task_axes"):
            parse_task_axes(bad)


def test_robot_facts_of_the_pose_task(panda6, panda):
    assert (panda6.m, panda6.m_links, panda6.task_size) == (6, 3, 12)
    assert panda6.position_axes == (0, 1, 2) and panda6.rotation_axes == (0, 1, 2)
    assert (panda.m, panda.m_links, panda.task_size, panda.rotation_axes) == (3, 3, 3, ())
    # one redundant degree of freedom: the elbow and wrist points move with it
    assert panda6.generic_ranks == (1, 1)
    # the PA10's wrist centre is fixed by the hand's pose (a spherical wrist)
    assert ap.load_robot("pa10", task_axes="pose").generic_ranks == (1, 0)
    heading = ap.load_robot("planar4", task_axes=(0, 1, 5))
    assert heading.m == 3 and heading.m_links == 2 and heading.generic_ranks == (1, 1, 0)
    with pytest.raises(ap.SettingError, match=r"a subset of \(0, 1, 5\)"):
        ap.load_robot("planar4", task_axes="pose")


def test_pose_robot_jacobians_are_pinocchios_rows(panda6, rng):
    Q = panda6.random_q(rng, 5)
    kin = panda6.kinematics(Q)
    data = panda6.model.createData()
    ref = pin.LOCAL_WORLD_ALIGNED
    for p, q in enumerate(Q):
        J6 = pin.computeFrameJacobian(panda6.model, data, q, panda6.hand_frame_id, ref)
        np.testing.assert_allclose(kin.J_hand[p], J6, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(panda6.jacobian(q), J6)
        for i, f in enumerate(panda6.link_frames):
            Jl = pin.computeFrameJacobian(panda6.model, data, q, panda6.frame_id(f), ref)
            np.testing.assert_allclose(kin.J_links[p, i], Jl[:3], rtol=0, atol=1e-15)
        M = _world_pose(panda6, q)
        np.testing.assert_allclose(kin.R_hand[p], M.rotation, atol=1e-15)
        x = panda6.hand_task(q)
        np.testing.assert_allclose(x, np.concatenate([M.translation, M.rotation.ravel()]))
        assert panda6.hand_pose(q).isApprox(M, 1e-14)
    np.testing.assert_allclose(panda6.hand_position(Q), kin.r_hand)


# ----- SO(3) -----------------------------------------------------------------------------------


def test_log3_and_exp3_against_pinocchio(rng):
    W = rng.normal(size=(500, 3))
    W *= (rng.uniform(0, np.pi, 500) / np.linalg.norm(W, axis=1))[:, None]
    W[:5] *= 1e-9  # near the identity
    axis = W[5:15] / np.linalg.norm(W[5:15], axis=1)[:, None]
    W[5:15] = axis * (np.pi - np.logspace(-12, -2, 10))[:, None]  # near pi
    R = exp3(W)
    np.testing.assert_allclose(R, [pin.exp3(w) for w in W], atol=1e-15)
    np.testing.assert_allclose(log3(R), W, atol=1e-12)
    np.testing.assert_allclose(log3(R[15:]), [pin.log3(r) for r in R[15:]], atol=1e-12)
    np.testing.assert_allclose(log3(exp3(np.array([0.0, 0.0, np.pi]))), [0, 0, np.pi])
    np.testing.assert_array_equal(log3(np.eye(3)), np.zeros(3))


def test_task_error_is_position_and_rotation_vector(rng):
    axes = (0, 1, 2, 3, 4, 5)
    p, pd = rng.normal(size=3), rng.normal(size=3)
    R, w = exp3(rng.normal(size=3)), np.array([0.2, -0.1, 0.4])
    Rd = exp3(w) @ R
    e = task_error(axes, task_vector(axes, pd, Rd), task_vector(axes, p, R))
    np.testing.assert_allclose(e, np.concatenate([pd - p, w]), atol=1e-15)
    e5 = task_error((0, 1, 5), task_vector((0, 1, 5), pd, Rd), task_vector((0, 1, 5), p, R))
    np.testing.assert_allclose(e5, [pd[0] - p[0], pd[1] - p[1], w[2]], atol=1e-15)
    with pytest.raises(ap.SettingError, match="rotation matrix"):
        check_rotation("R", np.diag([1.0, 1.0, -1.0]))


# ----- AMSI of the pose task: an independent computation ------------------------------------


def _rtb_amsi(rtb_panda, q: np.ndarray, ranks) -> float:
    """AMSI from Robotics Toolbox's Jacobians: the hand's 6 x 7 ``jacob0`` (world frame; the
    panda_link8 flange of both models), the link points' position rows (zero-padded for the
    joints after them), the exact null space of the 6-D task by SVD."""
    J = rtb_panda.jacob0(q, end="panda_link8")
    _, s, Vt = np.linalg.svd(J)
    V0 = Vt[len(s) :].T  # (7, 1): the null space of the 6 x 7 task
    N = V0 @ V0.T
    total = 0.0
    for frame, p in zip(("panda_link4", "panda_link6"), ranks, strict=True):
        Jl = rtb_panda.jacob0(q, end=frame)[:3]
        Jl = np.hstack([Jl, np.zeros((3, 7 - Jl.shape[1]))])
        sv = np.linalg.svd(Jl @ N, compute_uv=False)
        total += float(np.prod(sv[:p])) if p > 0 else 0.0
    return total


def _rtb_generic_ranks(rtb_panda, rng) -> tuple[int, ...]:
    """The links' generic ranks from Robotics Toolbox: the most common numerical rank of
    J_i N over random configurations (relative tolerance 1e-8)."""
    ranks = []
    lo, hi = rtb_panda.qlim
    for _ in range(40):
        q = rng.uniform(lo, hi)
        J = rtb_panda.jacob0(q, end="panda_link8")
        Vt = np.linalg.svd(J)[2]
        N = Vt[6:].T @ Vt[6:]
        row = []
        for frame in ("panda_link4", "panda_link6"):
            Jl = rtb_panda.jacob0(q, end=frame)[:3]
            M = np.hstack([Jl, np.zeros((3, 7 - Jl.shape[1]))]) @ N
            s = np.linalg.svd(M, compute_uv=False)
            row.append(int(np.sum(s > 1e-8 * max(s[0], 1e-300))))
        ranks.append(tuple(row))
    return max(set(ranks), key=ranks.count)


def test_pose_amsi_equals_robotics_toolbox(panda6):
    rtb = pytest.importorskip("roboticstoolbox")
    rtb_panda = rtb.models.Panda()
    rng = np.random.default_rng(11)
    assert _rtb_generic_ranks(rtb_panda, rng) == panda6.generic_ranks
    Q = _regular(panda6, rng, 12)
    want = np.array([_rtb_amsi(rtb_panda, q, panda6.generic_ranks) for q in Q])
    assert want.min() > 1e-3  # a meaningful comparison
    for backend in ("numba", "numpy"):
        got = ap.amsi(panda6, Q, backend=backend)
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=0)


def test_null_space_motion_keeps_the_hand_pose(panda6, rng):
    for q in _regular(panda6, rng, 5):
        J = panda6.jacobian(q)
        N = np.eye(7) - np.linalg.pinv(J) @ J
        dq = N @ rng.normal(size=7)
        dq *= 1e-6 / np.linalg.norm(dq)
        a, b = _world_pose(panda6, q), _world_pose(panda6, pin.integrate(panda6.model, q, dq))
        assert np.linalg.norm(pin.log6(a.inverse() * b).vector) < 1e-11
        # ... while the elbow moves: the avoidance matrix is not 0
        assert np.linalg.norm(ap.avoidance_matrices(panda6, q)[0] @ dq) > 1e-8


def test_pose_manipulability_jacobian_against_finite_differences(panda6, rng):
    from amsip_pin.kinematics.hessian import manipulability_jacobian

    def m(q):
        J = panda6.jacobian(q)
        return np.sqrt(np.linalg.det(J @ J.T))

    h = 1e-6
    for q in _regular(panda6, rng, 3):
        fd = [
            (m(pin.integrate(panda6.model, q, h * e)) - m(pin.integrate(panda6.model, q, -h * e)))
            / (2 * h)
            for e in np.eye(7)
        ]
        np.testing.assert_allclose(manipulability_jacobian(panda6, q), fd, rtol=0, atol=1e-8)
        assert ap.manipulability(panda6, q) == pytest.approx(m(q), rel=1e-10)


# ----- paths with orientation ------------------------------------------------------------------


def _two_poses() -> tuple[pin.SE3, pin.SE3]:
    a = pin.SE3(exp3(np.array([0.1, 0.2, -0.3])), np.array([0.4, -0.1, 0.5]))
    b = pin.SE3(exp3(np.array([0.4, -0.2, 0.5])) @ a.rotation, np.array([0.45, 0.15, 0.35]))
    return a, b


def test_pose_path_is_a_line_and_a_geodesic_at_constant_rates():
    a, b = _two_poses()
    T = 2.0
    path = ap.PosePath(a, b, T)
    assert path.pose(0.0).isApprox(a, 1e-14) and path.pose(T).isApprox(b, 1e-14)
    assert path.pose(-1.0).isApprox(a, 1e-14) and path.pose(T + 1.0).isApprox(b, 1e-14)
    w = pin.log3(b.rotation @ a.rotation.T)
    assert path.angle_rad == pytest.approx(np.linalg.norm(w), rel=1e-12)
    h = 1e-6
    for t in (0.3, 1.0, 1.7):
        x, xi = path(t)
        M = path.pose(t)
        np.testing.assert_allclose(x, np.concatenate([M.translation, M.rotation.ravel()]))
        # the twist: world linear and angular velocity, by central differences of pose(t)
        Mp, Mm = path.pose(t + h), path.pose(t - h)
        v = (Mp.translation - Mm.translation) / (2 * h)
        omega = pin.log3(Mp.rotation @ Mm.rotation.T) / (2 * h)
        np.testing.assert_allclose(xi, np.concatenate([v, omega]), atol=1e-8)
        # constant rates: the twist is the same all along, (b - a) / T and w / T
        np.testing.assert_allclose(xi, np.concatenate([b.translation - a.translation, w]) / T)
        # the geodesic: R(t) = exp3(t / T w) R_0
        np.testing.assert_allclose(M.rotation, pin.exp3(t / T * w) @ a.rotation, atol=1e-14)
    x, xi = path(T + 0.5)
    np.testing.assert_array_equal(xi, np.zeros(6))
    back = ap.PosePath(a, b, T, mode="back-and-forth")
    assert back.pose(T).isApprox(b, 1e-12) and back.pose(2 * T).isApprox(a, 1e-12)
    # homogeneous matrices are accepted; the rows of other task axes
    planar = ap.PosePath(a.homogeneous, b.homogeneous, T, task_axes=(0, 1, 5))
    x5, xi5 = planar(1.0)
    assert x5.shape == (11,) and xi5.shape == (3,)
    np.testing.assert_allclose(xi5, [*(b.translation - a.translation)[:2] / T, w[2] / T])


def test_pose_path_and_orientation_rejections():
    a, b = _two_poses()
    for kwargs, name in (
        (dict(start="a", end=b, duration_s=1.0), "PosePath.start"),
        (dict(start=a, end=np.eye(3), duration_s=1.0), "PosePath.end"),
        (dict(start=a, end=b, duration_s=0.0), "duration_s"),
        (dict(start=a, end=b, duration_s=1.0, mode="loop"), "mode"),
        (dict(start=a, end=b, duration_s=1.0, task_axes=(0, 1, 2)), "task_axes"),
    ):
        with pytest.raises(ap.SettingError, match=name):
            ap.PosePath(**kwargs)
    bad = np.eye(4)
    bad[:3, :3] = np.diag([1.0, 1.0, -1.0])
    with pytest.raises(ap.SettingError, match="rotation"):
        ap.PosePath(a, bad, 1.0)
    with pytest.raises(ap.SettingError, match="orientation"):
        ap.LinePath((0, 0, 0), (1, 0, 0), 1.0, orientation=2 * np.eye(3))
    with pytest.raises(ap.SettingError, match="rotation_axes"):
        ap.LinePath((0, 0, 0), (1, 0, 0), 1.0, orientation=np.eye(3), rotation_axes=(3,))
    with pytest.raises(ap.SettingError, match="orientation"):
        ap.LinePath((0, 0, 0), (1, 0, 0), 1.0).pose(0.5)


def test_line_and_arc_paths_hold_a_fixed_orientation():
    R = exp3(np.array([0.3, 0.1, -0.2]))
    line = ap.LinePath((0.4, -0.1, 0.5), (0.4, 0.2, 0.5), 3.0, orientation=R)
    x, xi = line(1.5)
    np.testing.assert_allclose(x, np.concatenate([[0.4, 0.05, 0.5], R.ravel()]), atol=1e-16)
    np.testing.assert_allclose(xi, [0.0, 0.1, 0.0, 0.0, 0.0, 0.0], atol=1e-16)
    assert line.pose(1.5).isApprox(pin.SE3(R, np.array([0.4, 0.05, 0.5])), 1e-15)
    plain = ap.LinePath((0.4, -0.1, 0.5), (0.4, 0.2, 0.5), 3.0)
    np.testing.assert_array_equal(plain(1.5)[0], x[:3])  # the position rows unchanged
    arc = ap.ArcPath((0.5, 0, 0.4), 0.1, (1, 0, 0), (0, 1, 0), 0.0, 1.0, 2.0, orientation=R)
    xa, xia = arc(1.0)
    pos, vel = ap.ArcPath((0.5, 0, 0.4), 0.1, (1, 0, 0), (0, 1, 0), 0.0, 1.0, 2.0)(1.0)
    np.testing.assert_array_equal(xa, np.concatenate([pos, R.ravel()]))
    np.testing.assert_array_equal(xia, np.concatenate([vel, np.zeros(3)]))
    heading = ap.LinePath((0.5, 0.0), (0.5, 0.2), 2.0, orientation=R, rotation_axes=(2,))
    assert heading(1.0)[0].shape == (11,) and heading(1.0)[1].shape == (3,)


def test_make_scenario_starts_on_the_start_pose(panda6):
    home = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    a = panda6.hand_pose(home)
    b = pin.SE3(exp3(np.array([0.3, -0.2, 0.4])) @ a.rotation, a.translation + [0, 0.2, -0.1])
    b0 = pin.SE3(exp3(np.array([0.5, 0.0, 0.0])) @ a.rotation, a.translation)
    path = ap.PosePath(b0, b, 3.0)  # the start pose is not the seed's
    sc = ap.make_scenario(panda6, None, path, 3.0)
    assert np.linalg.norm(pin.log6(_world_pose(panda6, sc.q0).inverse() * b0).vector) < 1e-9
    with pytest.raises(ap.SettingError, match="task vector"):
        ap.make_scenario(panda6, None, ap.LinePath((0.4, 0, 0.5), (0.5, 0, 0.5), 1.0), 1.0)
    with pytest.raises(ap.SettingError, match=r"r_d \(3,\)"):
        ap.make_scenario("panda", None, path, 3.0)


# ----- the repair and the GA -------------------------------------------------------------------


def test_repair_reaches_pose_targets_on_both_backends(panda6, rng):
    Q = _regular(panda6, rng, 40)
    T = panda6.hand_task(
        np.clip(Q + rng.normal(scale=0.1, size=Q.shape), panda6.lower, panda6.upper)
    )
    ev = {b: ap.PopulationEvaluator(panda6, backend=b) for b in ("numba", "numpy")}
    Qr = {b: e.repair(Q, T, steps=20, tol=1e-12) for b, e in ev.items()}
    np.testing.assert_allclose(Qr["numba"], Qr["numpy"], atol=1e-9)
    e = task_error(panda6.task_axes, T, panda6.hand_task(Qr["numba"]))
    ok = np.linalg.norm(e, axis=1) < 1e-9
    assert ok.mean() > 0.9  # a few may stop at a joint limit
    # one 6-D step is the damped least-squares step of the whole task
    one = ev["numba"].repair(Q[:1], T[:1], steps=1, tol=0.0)[0]
    J = panda6.jacobian(Q[0])
    e0 = task_error(panda6.task_axes, T[0], panda6.hand_task(Q[0]))
    want = np.clip(Q[0] + np.linalg.pinv(J) @ e0, panda6.lower, panda6.upper)
    np.testing.assert_allclose(one, want, atol=1e-12)
    for b, e_ in ev.items():
        r = e_.evaluate(Qr[b]).r_hand
        np.testing.assert_allclose(r, panda6.hand_task(Qr[b]), atol=1e-14)


def test_ga_tracks_pose_targets_and_reports_both_errors(panda6):
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    x0 = panda6.hand_task(q0)
    targets = np.repeat(x0[None], 3, axis=0)
    results = {}
    for backend in ("numba", "numpy"):
        ga = ap.OneStepGA(panda6, None, n_preview=3, population=16, seed=4, q0=q0, backend=backend)
        for _ in range(3):
            res = ga.step(targets)
        results[backend] = res
        assert np.all(res.hand_error < 1e-6) and np.all(res.angle_error < 1e-6)
        e = task_error(panda6.task_axes, targets, panda6.hand_task(res.best_q))
        np.testing.assert_allclose(res.hand_error, np.linalg.norm(e[:, :3], axis=1), atol=1e-12)
        np.testing.assert_allclose(res.angle_error, np.linalg.norm(e[:, 3:], axis=1), atol=1e-12)
    np.testing.assert_allclose(results["numba"].best_q, results["numpy"].best_q, atol=1e-8)
    # the fitness counts 1 mrad as 1 mm: an individual off in angle only is penalised alike
    ga = ap.OneStepGA(panda6, None, n_preview=1, population=8, seed=1, q0=q0, repair_steps=0)
    off = x0.copy()
    off[3:] = (exp3(np.array([0.002, 0.0, 0.0])) @ x0[3:].reshape(3, 3)).ravel()
    res = ga.step(off[None])
    assert res.angle_error[0] == pytest.approx(0.002, rel=1e-9) and res.hand_error[0] < 1e-12
    amsip = ap.amsip(panda6, res.best_q[0])
    assert res.best_fitness[0] == pytest.approx(amsip * np.exp(-1.0), rel=1e-9)


# ----- tracking a PosePath: the hand's pose judged from run.q ------------------------------------

HOME = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])


@pytest.fixture(scope="module")
def pose_line(panda6):
    """A Panda pose scenario: 0.17 m and 0.54 rad in 2.5 s, a sphere near the elbow."""
    a = panda6.hand_pose(HOME)
    b = pin.SE3(exp3(np.array([0.3, -0.2, 0.4])) @ a.rotation, a.translation + [0, 0.15, -0.08])
    path = ap.PosePath(a, b, 2.5)
    scene = ap.Scene([ap.Sphere(center=(0.25, 0.35, 0.55), radius=0.06)], rho=0.10)
    return ap.make_scenario(panda6, scene, path, 2.5, name="pose-line")


def _pose_errors(robot: ap.Robot, path, run) -> tuple[np.ndarray, np.ndarray]:
    """|p - p_d| [m] and |log3(R_d R^T)| [rad] at every step, by Pinocchio's FK of run.q."""
    ep, eR = [], []
    for t, q in zip(run.t, run.q, strict=True):
        M, Md = _world_pose(robot, q), path.pose(float(t))
        ep.append(np.linalg.norm(M.translation - Md.translation))
        eR.append(np.linalg.norm(pin.log3(Md.rotation @ M.rotation.T)))
    return np.array(ep), np.array(eR)


@pytest.mark.parametrize("controller", ["none", "multi-preview", "predictive", "neo"])
def test_tracking_a_pose_path_noise_free(pose_line, controller):
    run = ap.simulate(pose_line, controller=controller)
    ep, eR = _pose_errors(pose_line.robot, pose_line.path, run)
    assert ep.max() <= 0.5e-3 and eR.max() <= 1e-3, (ep.max(), eR.max())
    # the run records the pose: the position rows, and the rotations
    assert run.r.shape == (len(run.t), 3) and run.R.shape == run.R_d.shape == (len(run.t), 3, 3)
    np.testing.assert_allclose(orientation_errors(run), eR, atol=1e-12)
    np.testing.assert_allclose(run.R_d[-1], pose_line.path.pose(float(run.t[-1])).rotation)


@pytest.mark.parametrize("controller, bound", [("gradient", 0.5e-3), ("park", 0.5e-3),
                                               ("pink", 2e-3), ("mink", 2e-3)])  # fmt: skip
def test_the_other_controllers_track_the_pose(pose_line, controller, bound):
    """With the joint limits (the default): the gradient law's k_g = 50 null-space term
    reaches the Panda's velocity limits, and the limits cut it, not the task (with the whole
    command scaled the hand lagged 1.6 mm / 5 mrad; `control.limits`)."""
    if controller in ("pink", "mink"):
        pytest.importorskip(controller)
    run = ap.simulate(pose_line, controller=controller)
    ep, eR = _pose_errors(pose_line.robot, pose_line.path, run)
    assert ep.max() <= bound and eR.max() <= bound, (ep.max(), eR.max())


def test_the_orientation_error_decays_with_K_R(panda6):
    """The closed loop e_R' = -K_R e_R (to first order in e_R) from a start 0.05 rad off."""
    a = panda6.hand_pose(HOME)
    path = ap.PosePath(a, a, 1.0)  # hold the pose
    off = pin.SE3(exp3(np.array([0.05, 0.0, 0.0])) @ a.rotation, a.translation)
    q0, err = ap.kinematics.ik.solve_ik(
        panda6, np.concatenate([off.translation, off.rotation.ravel()]), HOME
    )
    assert err < 1e-9
    sc = ap.make_scenario(panda6, None, path, 0.6, q0=q0)
    for K_R, want in ((None, 10.0), (3.0, 3.0), (0.0, 0.0)):
        run = ap.simulate(sc, controller="none", K_R=K_R)
        _, eR = _pose_errors(panda6, path, run)
        k = int(round(0.3 / 0.03))
        assert eR[k] == pytest.approx(0.05 * np.exp(-want * 0.3), rel=0.02, abs=1e-6), K_R
    with pytest.raises(ap.SettingError, match="K_R"):
        ap.SimSettings(K_R=-1.0)
    # a field added later is left out of the settings key at its default
    assert ap.SimSettings(K_R=None).key() != ap.SimSettings(K_R=10.0).key()
    assert "K_R" not in ap.SimSettings().canonical_json()


def test_multi_preview_raises_amsip_with_one_redundant_dof():
    # scene 1 of the whole-body random scenes (MP / none: 2.7, 2.8, 1.03, 6.1, 2.9, 0.87 on
    # scenes 0-5)
    sc = ap.random_scenes(2, robot="panda", seed=0, task="pose")[1]
    assert sc.robot.m == 6 and sc.robot.nq - sc.robot.m == 1
    runs = {c: ap.simulate(sc, controller=c) for c in ("none", "multi-preview")}
    assert runs["multi-preview"].amsip.mean() > 1.5 * runs["none"].amsip.mean()
    for run in runs.values():
        ep, eR = _pose_errors(sc.robot, sc.path, run)
        assert ep.max() < 1e-3 and eR.max() < 1e-3


@pytest.mark.slow
def test_multi_preview_raises_amsip_on_every_random_pose_scene():
    for sc in ap.random_scenes(3, robot="panda", seed=0, task="pose"):
        none = ap.simulate(sc, controller="none").amsip.mean()
        assert ap.simulate(sc, controller="multi-preview").amsip.mean() > none


# ----- scenes, runs, the controller, the safety layer and the viewer with the pose -------------


def test_random_pose_scenes_are_the_position_scenes_with_the_rotation_held():
    pos = ap.random_scenes(3, robot="panda", seed=0)
    pose = ap.random_scenes(3, robot="panda", seed=0, task="pose")
    for a, b in zip(pos, pose, strict=True):
        assert a.scene == b.scene and np.array_equal(a.q0, b.q0)
        assert b.robot.task_axes == (0, 1, 2, 3, 4, 5) and a.robot.task_axes == (0, 1, 2)
        assert b.overrides == {**a.overrides, "task": "pose"}
        R0 = _world_pose(b.robot, b.q0).rotation
        for t in (0.0, 1.0, b.duration_s):
            x, xi = b.path(t)
            np.testing.assert_array_equal(x[:3], a.path(t)[0])
            np.testing.assert_allclose(x[3:].reshape(3, 3), R0, atol=1e-15)
            np.testing.assert_array_equal(xi, np.concatenate([a.path(t)[1], np.zeros(3)]))
    again = ap.scenario("random", robot="panda", seed=0, index=1, task="pose")
    assert again.scene == pose[1].scene and again.robot.task_axes == pose[1].robot.task_axes
    with pytest.raises(ap.SettingError, match="task"):
        ap.random_scenes(1, robot="panda", task="orientation")


def test_pose_run_files_and_the_controller_replay(tmp_path):
    s = ap.SimSettings(
        scenario="random",
        scenario_overrides=dict(robot="panda", seed=0, index=1, task="pose"),
        controller="multi-preview",
        noise_std=0.002,
        seed=3,
        duration_s=0.6,
    )
    run = ap.simulate(s)
    back = ap.load_run(run.save(tmp_path / "pose.npz"))
    for name in ("r", "r_d", "R", "R_d", "q", "v"):
        np.testing.assert_array_equal(getattr(back, name), getattr(run, name))
    ctrl = ap.Controller(ap.SimSettings.from_dict(run.settings))
    ctrl.reset()
    for k in range(len(run.t)):
        np.testing.assert_array_equal(ctrl.step(run.q_meas[k], float(run.t[k])), run.v[k])


def test_the_safety_layers_soft_task_is_the_whole_pose(panda6):
    """The QP min 1/2 |v - v_d|^2 + w/2 |J (v - v_d)|^2 s.t. the dampers, J the 6 task rows,
    against an independent solver (scipy's SLSQP) of the same problem."""
    from scipy.optimize import minimize

    from amsip_pin.control.safety import HAND_TASK_WEIGHT, Dampers, SafetyFilter

    p4 = panda6.kinematics(HOME).r_links[0, 0]
    # a sphere 25 mm from the elbow's capsule (radius 0.07 m), in the damper's band
    scene = ap.Scene([ap.Sphere(center=tuple(p4 + [0.0, 0.05 + 0.07 + 0.025, 0.0]), radius=0.05)])
    flt = SafetyFilter(panda6, scene, Dampers(panda6, scene, h_s=0.03))
    C, _, clearance = flt.dampers.rows(flt.dampers.measure(HOME))
    row = C[int(np.argmin(clearance))]
    J3 = panda6.jacobian(HOME)[:3]
    N3 = np.eye(7) - np.linalg.pinv(J3) @ J3
    # 1 rad/s of self-motion of the hand position that brings the elbow toward the sphere
    v_d = -(N3 @ row) / np.linalg.norm(N3 @ row)
    v, cons = flt.solve(HOME, v_d)
    assert not cons.satisfied_by(v_d) and cons.satisfied_by(v, tol=1e-7)
    J = panda6.jacobian(HOME)
    H = np.eye(7) + HAND_TASK_WEIGHT * J.T @ J
    act = cons.active()
    ref = minimize(
        lambda x: 0.5 * (x - v_d) @ H @ (x - v_d),
        v_d,
        jac=lambda x: H @ (x - v_d),
        constraints=[
            {
                "type": "ineq",
                "fun": lambda x: cons.C[act] @ x - cons.l[act],
                "jac": lambda x: cons.C[act],
            }
        ],  # fmt: skip
        bounds=list(zip(cons.lb, cons.ub, strict=True)),
        method="SLSQP",
        options=dict(ftol=1e-14, maxiter=500),
    )
    np.testing.assert_allclose(v, ref.x, atol=1e-5)
    # the hand's orientation is part of the task: with the position alone it turns more
    pos = ap.load_robot("panda")
    v3, _ = SafetyFilter(pos, scene, Dampers(pos, scene, h_s=0.03)).solve(HOME, v_d)
    w6, w3 = (np.linalg.norm(J[3:] @ (x - v_d)) for x in (v, v3))
    assert w6 < 1e-3 and w3 > 0.05, (w6, w3)  # [rad/s]


def test_the_viewer_draws_the_target_and_hand_frames(pose_line, tmp_path):
    import base64
    import json
    import re

    import umsgpack

    from amsip_pin.apps import viz

    run = ap.simulate(pose_line, controller="none", duration_s=0.3)
    html = viz.static_html(run, scenario=pose_line, animate=False)
    m = re.search(r"var cmds = (\[.*?\]);", html, re.S)
    cmds = [umsgpack.unpackb(base64.b64decode(b)) for b in json.loads(m.group(1))]
    objects = {c["path"] for c in cmds if c["type"] == "set_object"}
    for frame in ("target_frame", "hand_frame"):
        assert {f"/meshcat/{frame}/{a}" for a in "xyz"} <= objects
    placed = {c["path"]: c["matrix"] for c in cmds if c["type"] == "set_transform"}
    Md = pose_line.path.pose(float(run.t[-1]))
    T = np.array(placed["/meshcat/target_frame"], float).reshape(4, 4).T  # column-major
    np.testing.assert_allclose(T, Md.homogeneous, atol=1e-6)
    T = np.array(placed["/meshcat/hand_frame"], float).reshape(4, 4).T
    np.testing.assert_allclose(T, _world_pose(pose_line.robot, run.q[-1]).homogeneous, atol=1e-6)
    html = viz.static_html(run, scenario=pose_line)
    m = re.search(r"var cmds = (\[.*?\]);", html, re.S)
    cmds = [umsgpack.unpackb(base64.b64decode(b)) for b in json.loads(m.group(1))]
    anim = next(c for c in cmds if c["type"] == "set_animation")["animations"]
    tracks = {a["path"]: a["clip"]["tracks"] for a in anim}
    quat = np.frombuffer(tracks["/meshcat/target_frame"][1]["values"].data, np.float32)
    want = np.array([pin.Quaternion(R).coeffs() for R in run.R_d])
    np.testing.assert_allclose(quat.reshape(-1, 4), want, atol=1e-6)
    assert "/meshcat/hand_frame" in tracks


def test_the_kernels_orientation_error_is_log3_up_to_pi(panda6, rng):
    """The compiled law's angular rows K_R log3(R_d R^T) against `kinematics.pose.log3`
    (numpy), from 1e-9 rad to within 1e-6 rad of pi (where log3 takes the axis from the
    symmetric part)."""
    from amsip_pin.kinematics.ik import HandKinematics

    compiled, reference = HandKinematics(panda6), HandKinematics(panda6, backend="numpy")
    q = _regular(panda6, rng, 1)[0]
    x = panda6.hand_task(q)
    zero, l, mask = np.zeros(6), np.zeros(7), np.ones(7)
    for angle in (1e-9, 1e-4, 0.5, 2.0, 3.0, np.pi - 1e-3, np.pi - 1e-4, np.pi - 1e-6):
        axis = rng.normal(size=3)
        R_d = exp3(angle * axis / np.linalg.norm(axis)) @ x[3:].reshape(3, 3)
        target = np.concatenate([x[:3], R_d.ravel()])
        v = compiled.joint_velocity(q, target, zero, l, 0.0, mask, K_R=1.0)
        v0 = reference.joint_velocity(q, target, zero, l, 0.0, mask, K_R=1.0)
        # R_d R^T is rounded differently by the two paths: ~1e-16 rad absolute
        np.testing.assert_allclose(v, v0, rtol=1e-9, atol=1e-14)
        # the angular rows' error is the rotation vector: J v = e (the task is exact here)
        e = panda6.jacobian(q) @ v
        np.testing.assert_allclose(e[3:], log3(R_d @ x[3:].reshape(3, 3).T), atol=1e-9)
