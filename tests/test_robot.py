"""Robot: frame Jacobians against finite differences, forward kinematics against yourdfpy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

import amsip_pin as ap
from amsip_pin.robot import planar_urdf

URDF = Path(__file__).resolve().parent.parent / "urdf"
FD_STEP = 1e-6  # [rad] central differences: error ~ 1e-10, far below the 1e-6 tolerance


def _perturbed(robot: ap.Robot, q: np.ndarray, h: float) -> np.ndarray:
    """(2n, n): q (+) h e_j and q (+) (-h e_j), j = 0..n-1, with pin.integrate."""
    n = robot.nq
    plus = [pin.integrate(robot.model, q, h * np.eye(n)[j]) for j in range(n)]
    minus = [pin.integrate(robot.model, q, -h * np.eye(n)[j]) for j in range(n)]
    return np.array(plus + minus)


@pytest.mark.parametrize("name", ["pa10", "planar4", "panda"])
def test_frame_jacobians_match_finite_differences(name, robots, rng, regular_q):
    robot = robots[name]
    n, ax = robot.nq, list(robot.task_axes)
    data = robot.model.createData()
    for q in regular_q(robot, rng, 6):
        kin = robot.kinematics(q)
        kp = robot.kinematics(_perturbed(robot, q, FD_STEP))

        def fd(x):  # x: (2n, ..., 3) -> (..., 3, n)
            d = (x[:n] - x[n:]) / (2 * FD_STEP)
            return np.moveaxis(d, 0, -1)

        np.testing.assert_allclose(kin.J_hand[0], fd(kp.r_hand)[ax], atol=1e-6, rtol=0)
        np.testing.assert_allclose(kin.J_links[0], fd(kp.r_links)[:, ax], atol=1e-6, rtol=0)
        # segment ends: their finite-difference Jacobian is pinocchio's frame Jacobian
        pin.computeJointJacobians(robot.model, data, q)
        pin.updateFramePlacements(robot.model, data)
        for i, seg in enumerate(robot.segments):
            for frame, pos in ((seg.start, kp.seg_a[:, i]), (seg.end, kp.seg_b[:, i])):
                J = pin.getFrameJacobian(
                    robot.model, data, robot.model.getFrameId(frame), pin.LOCAL_WORLD_ALIGNED
                )[:3]
                np.testing.assert_allclose(J, fd(pos), atol=1e-6, rtol=0, err_msg=frame)
        # the Jacobian is not trivially zero (the test can fail)
        assert np.abs(kin.J_hand).max() > 0.05


def _yourdfpy_positions(path, frames, joint_names, Q):
    """World positions (P, len(frames), 3) of `frames` from yourdfpy's forward kinematics."""
    urdf = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    order = [joint_names.index(j) for j in urdf.actuated_joint_names]
    base = urdf.base_link
    out = np.empty((len(Q), len(frames), 3))
    for p, q in enumerate(Q):
        urdf.update_cfg(q[order])
        for i, f in enumerate(frames):
            out[p, i] = urdf.get_transform(f, base)[:3, 3]
    return out


@pytest.mark.parametrize("name", ["pa10", "planar4"])
def test_forward_kinematics_matches_yourdfpy(name, robots):
    robot = robots[name]
    rng = np.random.default_rng(7)
    Q = robot.random_q(rng, 1000)
    kin = robot.kinematics(Q)
    if name == "pa10":
        frames = ["shoulder", "elbow", "wrist", "hand"]
        ours = np.concatenate([kin.seg_a[:, :1], kin.r_links, kin.r_hand[:, None]], axis=1)
        assert robot.segments[0].start == "shoulder" and robot.link_frames == ("elbow", "wrist")
    else:
        frames = ["link1_tip", "link2_tip", "link3_tip", "hand"]
        ours = np.concatenate([kin.r_links, kin.r_hand[:, None]], axis=1)
        assert robot.link_frames == tuple(frames[:3])
    ref = _yourdfpy_positions(URDF / f"{name}.urdf", frames, list(robot.model.names[1:]), Q)
    err = np.abs(ours - ref).max()
    assert err < 1e-9, err


def test_pa10_sign_convention_and_lengths(pa10):
    """SPEC section 1: straight up at q = 0; +S2 tips the arm toward +x; lengths."""
    kin = pa10.kinematics(np.zeros(7))
    np.testing.assert_allclose(kin.r_hand[0], [0, 0, 0.317 + 0.45 + 0.48 + 0.07], atol=1e-12)
    np.testing.assert_allclose(kin.seg_a[0, 0], [0, 0, 0.317], atol=1e-12)  # shoulder
    np.testing.assert_allclose(kin.r_links[0], [[0, 0, 0.767], [0, 0, 1.247]], atol=1e-12)
    q = np.zeros(7)
    q[1] = np.pi / 2
    r = pa10.hand_position(q)
    np.testing.assert_allclose(r, [0.45 + 0.48 + 0.07, 0, 0.317], atol=1e-12)
    q = np.zeros(7)
    q[0], q[1] = np.pi / 2, 0.3  # S1 yaw turns the tipped arm from +x toward +y
    r = pa10.hand_position(q)
    assert r[1] > 0.2 and abs(r[0]) < 1e-12


def test_pa10_limits_from_spec(pa10):
    deg = np.array([177, 94, 174, 137, 255, 165, 255], float)
    np.testing.assert_allclose(pa10.upper, np.radians(deg), atol=1e-9)
    np.testing.assert_allclose(pa10.lower, -np.radians(deg), atol=1e-9)
    assert pa10.model.names[1:].tolist() == ["S1", "S2", "S3", "E1", "E2", "W1", "W2"]


def test_planar4_shipped_urdf_is_generated(planar4):
    assert (URDF / "planar4.urdf").read_text() == planar_urdf()
    np.testing.assert_allclose(planar4.hand_position(np.zeros(4)), [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(planar4.upper, np.pi)
    np.testing.assert_allclose(planar4.lower, -np.pi)
    assert planar4.m == 2 and planar4.task_axes == (0, 1)


def test_planar_link_lengths_configurable():
    L = (0.3, 0.2, 0.4, 0.1, 0.25)
    robot = ap.load_robot("planar4", link_lengths=L)
    assert robot.nq == 5 and robot.n_links == 4
    q = np.array([0.3, -0.2, 0.5, 0.1, -0.4])
    phi = np.cumsum(q)
    expected = [np.sum(np.array(L) * np.cos(phi)), np.sum(np.array(L) * np.sin(phi))]
    np.testing.assert_allclose(robot.hand_position(q), expected, atol=1e-12)


def test_panda_model(panda):
    assert panda.nq == 7 and panda.m == 3
    assert panda.hand_frame == "panda_link8"
    assert not any("finger" in n for n in panda.model.names)


def test_urdf_path_loading_equals_named(pa10, rng):
    robot = ap.load_robot(URDF / "pa10.urdf", link_frames=["elbow", "wrist"], hand_frame="hand")
    assert robot.urdf_path == URDF / "pa10.urdf"
    Q = pa10.random_q(rng, 5)
    np.testing.assert_allclose(robot.hand_position(Q), pa10.hand_position(Q), atol=1e-14)
    assert robot.generic_ranks == pa10.generic_ranks
    # default segments of a URDF robot: from the first joint, then from the previous point
    assert [s.start for s in robot.segments] == ["S1", "elbow"]


def test_link_radii_override():
    robot = ap.load_robot("pa10", link_radii=0.1)
    assert [s.radius for s in robot.segments] == [0.1, 0.1]
    robot = ap.load_robot("pa10", link_radii=[0.01, 0.02])
    assert [s.radius for s in robot.segments] == [0.01, 0.02]


def test_random_q_within_limits(pa10, rng):
    Q = pa10.random_q(rng, 500, margin=0.1)
    assert Q.shape == (500, 7)
    assert np.all(Q >= pa10.lower + 0.1) and np.all(Q <= pa10.upper - 0.1)
    assert pa10.random_q(rng).shape == (7,)


def test_kinematics_single_and_batched(pa10, rng):
    Q = pa10.random_q(rng, 4)
    kb = pa10.kinematics(Q)
    assert not kb.single and kb.J_hand.shape == (4, 3, 7) and kb.J_links.shape == (4, 2, 3, 7)
    for p in range(4):
        ks = pa10.kinematics(Q[p])
        assert ks.single
        for name in ("J_hand", "J_links", "r_hand", "r_links", "seg_a", "seg_b"):
            np.testing.assert_array_equal(getattr(ks, name)[0], getattr(kb, name)[p])
    np.testing.assert_array_equal(pa10.hand_position(Q[1]), pa10.hand_position(Q)[1])
    assert pa10.kinematics(Q.tolist()).J_hand.shape == (4, 3, 7)  # lists accepted


def test_jacobian_and_frame_position_of_any_frame_match_kinematics():
    robot = ap.load_robot("pa10")
    q = robot.random_q(np.random.default_rng(11), 5)
    kin = robot.kinematics(q)
    np.testing.assert_allclose(robot.jacobian(q), kin.J_hand, atol=1e-14)
    np.testing.assert_allclose(robot.jacobian(q[0], "elbow"), kin.J_links[0, 0], atol=1e-14)
    np.testing.assert_allclose(robot.frame_position(q, "wrist"), kin.r_links[:, 1], atol=1e-14)
    with pytest.raises(ap.UnknownFrameError, match="elbow"):
        robot.jacobian(q, "knee")
