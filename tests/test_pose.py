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
    for backend in ("compiled", "numpy"):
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
