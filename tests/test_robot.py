"""Robot: frame Jacobians against finite differences, forward kinematics against yourdfpy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

import amsip_pin as ap
from amsip_pin.kinematics.robot import planar_urdf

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


# ----- any URDF arm: continuous and mimic joints, frames by type, ranks, task axes ----------


def _erd() -> Path:
    from amsip_pin.kinematics.robot import example_robot_data_dir

    return example_robot_data_dir()


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _spatial_chain(kinds=("revolute",) * 4, offset: float = 0.0, mimic: str = "") -> str:
    """A 4-joint spatial arm (axes z, y, x, y), links 0.3 m; `offset` [m] shifts joint 3."""
    axes = ("0 0 1", "0 1 0", "1 0 0", "0 1 0")
    parts = ['<?xml version="1.0"?>\n<robot name="chain">\n  <link name="base"/>\n']
    for i, (kind, axis) in enumerate(zip(kinds, axes, strict=True), start=1):
        origin = f"{offset if i == 3 else 0} 0 {0.1 if i == 1 else 0.3}"
        limit = (
            ""
            if kind == "continuous"
            else '<limit lower="-2.5" upper="2.5" effort="10" velocity="2"/>'
        )
        extra = mimic if i == 4 else ""
        parent = "base" if i == 1 else f"l{i - 1}"
        parts.append(
            f'  <joint name="j{i}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="l{i}"/><origin xyz="{origin}"/><axis xyz="{axis}"/>{limit}{extra}'
            f'</joint>\n  <link name="l{i}"/>\n'
        )
    parts.append(
        '  <joint name="tip" type="fixed"><parent link="l4"/><child link="hand"/>'
        '<origin xyz="0 0 0.3"/></joint>\n  <link name="hand"/>\n</robot>\n'
    )
    return "".join(parts)


def test_continuous_joint_equals_its_revolute_twin(tmp_path, rng):
    """A continuous joint loads with one angle (nq counts angles), limits +-2 pi, and the
    kinematics of a revolute twin (same axes, placements)."""
    from amsip_pin.kinematics.robot import CONTINUOUS_LIMIT

    kinds = ("continuous", "revolute", "continuous", "revolute")
    cont = ap.load_robot(
        _write(tmp_path, "c.urdf", _spatial_chain(kinds)), link_frames=["l2"], hand_frame="hand"
    )
    twin = ap.load_robot(
        _write(tmp_path, "r.urdf", _spatial_chain()), link_frames=["l2"], hand_frame="hand"
    )
    assert cont.nq == twin.nq == 4
    np.testing.assert_array_equal(cont.upper[[0, 2]], CONTINUOUS_LIMIT)
    np.testing.assert_array_equal(cont.lower[[0, 2]], -CONTINUOUS_LIMIT)
    Q = rng.uniform(-2.5, 2.5, (20, 4))
    a, b = cont.kinematics(Q), twin.kinematics(Q)
    np.testing.assert_allclose(a.J_links, b.J_links, atol=1e-15)
    np.testing.assert_allclose(a.r_hand, b.r_hand, atol=1e-15)
    np.testing.assert_allclose(ap.amsi(cont, Q), ap.amsi(twin, Q), rtol=1e-12)
    np.testing.assert_allclose(
        ap.PopulationEvaluator(cont, backend="numpy").evaluate(Q).amsi,
        ap.amsi(twin, Q),
        rtol=1e-9,
    )


def test_kinova_j2s6s200_loads_with_six_angles(rng):
    path = _erd() / "kinova_description" / "robots" / "kinova.urdf"
    robot = ap.load_robot(path, link_frames=["j2s6s200_link_3"], hand_frame="j2s6s200_end_effector")
    assert robot.nq == 6 and robot.task_axes == (0, 1, 2)
    cont = [0, 3, 5]  # j2s6s200_joint_1, _4, _6 are continuous
    np.testing.assert_allclose(robot.upper[cont], 2 * np.pi)
    # kinematics against Pinocchio's own cos/sin model of the same file
    ref = pin.buildModelFromUrdf(str(path))
    data, fid = ref.createData(), ref.getFrameId("j2s6s200_end_effector")
    for q in robot.random_q(rng, 5):
        qr = np.concatenate([[np.cos(a), np.sin(a)] if j in cont else [a] for j, a in enumerate(q)])
        pin.framesForwardKinematics(ref, data, qr)
        np.testing.assert_allclose(robot.hand_position(q), data.oMf[fid].translation, atol=1e-14)


def test_mimic_joint_is_refused_or_locked(tmp_path):
    mimic = '<mimic joint="j2" multiplier="1" offset="0"/>'
    path = _write(tmp_path, "m.urdf", _spatial_chain(mimic=mimic))
    with pytest.raises(ap.RobotLoadError, match="'j4' mimics 'j2'.*locked_joints"):
        ap.load_robot(path, link_frames=["l2"], hand_frame="hand")
    robot = ap.load_robot(path, link_frames=["l2"], hand_frame="hand", locked_joints=["j4"])
    assert robot.nq == 3 and "j4" not in list(robot.model.names)
    with pytest.raises(ap.SettingError, match="locked_joints"):
        ap.load_robot(path, link_frames=["l2"], hand_frame="hand", locked_joints=["nope"])


def test_frames_resolved_by_type_so100():
    """so100 has a joint and a link both named "gripper": the name means the link."""
    robot = ap.load_robot(
        _erd() / "so_arm_description" / "urdf" / "so100.urdf",
        link_frames=["upper_arm", "lower_arm"],
        hand_frame="gripper",
    )
    fid = robot.frame_id("gripper")
    assert robot.model.frames[fid].type == pin.FrameType.BODY
    assert robot.frame_names.count("gripper") == 1
    assert np.isfinite(ap.amsi(robot, np.zeros(robot.nq)))


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>', "j2.*axis"),
        ('lower="-2.5" upper="2.5"', 'lower="2.5" upper="-2.5"', "lower limit 2.5 > upper"),
        ('lower="-2.5" upper="2.5"', 'lower="nan" upper="2.5"', "finite"),
        ('lower="-2.5" upper="2.5"', 'lower="-1e16" upper="1e16"', "beyond.*continuous"),
    ],
)
def test_bad_joint_descriptions_refused(tmp_path, old, new, match):
    path = _write(tmp_path, "bad.urdf", _spatial_chain().replace(old, new, 1))
    with pytest.raises(ap.RobotLoadError, match=match):
        ap.load_robot(path, link_frames=["l2"], hand_frame="hand")


def _offset_pa10(tmp_path: Path, d: float) -> ap.Robot:
    """PA10 with the shoulder axes S1/S3 not meeting (S3 shifted by d along x) and the
    elbow off the S3 axis by d: the elbow gains a third singular value ~ d^2."""
    text = (URDF / "pa10.urdf").read_text()
    text = text.replace(
        '<origin xyz="0 0 0.45" rpy="0 0 0"/>', f'<origin xyz="{d!r} 0 0.45" rpy="0 0 0"/>'
    )
    i = text.index('<joint name="S3"')
    j = text.index('<origin xyz="0 0 0" rpy="0 0 0"/>', i)
    text = text[:j] + f'<origin xyz="{d!r} 0 0" rpy="0 0 0"/>' + text[j + 33 :]
    path = _write(tmp_path, f"pa10_{d}.urdf", text)
    return ap.load_robot(path, link_frames=["elbow", "wrist"], hand_frame="hand")


@pytest.mark.parametrize("d", [0.0, 1e-6, 1e-4, 4.4e-4, 1e-3, 1e-2])
def test_generic_rank_robust_to_submillimetre_offsets(tmp_path, d):
    """The ideal PA10's ranks (2, 2) survive sub-mm offsets (the old absolute rule gave the
    elbow p = 3 from 1e-4 m on, and w_elbow ~ 0); a 5 cm offset is a real third direction."""
    assert _offset_pa10(tmp_path, d).generic_ranks == (2, 2)


def test_generic_rank_sees_a_real_offset(tmp_path):
    assert _offset_pa10(tmp_path, 0.05).generic_ranks == (3, 2)


def test_rank_rule_gap_floor_and_quorum():
    from amsip_pin.kinematics.ranks import gap_ranks, quorum_rank

    s = np.array([[1.0, 1e-2, 1e-12], [1.0, 1e-9, 1e-20], [1e-12, 0.0, 0.0], [1, 0.5, 0.2]])
    np.testing.assert_array_equal(gap_ranks(s, 1.0), [2, 1, 0, 3])
    ranks = np.array([[2]] * 199 + [[3]])  # one outlier sample
    assert quorum_rank(ranks).tolist() == [2]


def test_planar4_by_path_detects_its_task_axes(planar4, rng):
    robot = ap.load_robot(
        URDF / "planar4.urdf",
        link_frames=["link1_tip", "link2_tip", "link3_tip"],
        hand_frame="hand",
    )
    assert robot.task_axes == (0, 1) and robot.generic_ranks == planar4.generic_ranks
    Q = planar4.random_q(rng, 200)
    np.testing.assert_allclose(ap.amsi(robot, Q), ap.amsi(planar4, Q), rtol=1e-12)
    assert np.median(ap.amsi(robot, Q)) == pytest.approx(np.median(ap.amsi(planar4, Q)))


def test_unreachable_task_axis_refused(planar4):
    with pytest.raises(ap.SettingError, match=r"task_axes.*\(0, 1\)"):
        ap.load_robot("planar4", task_axes=(0, 1, 2))


def test_tilted_planar_arm_asks_for_task_axes(tmp_path):
    """A planar arm in a tilted plane moves along x, y and z but only in 2-D."""
    text = planar_urdf().replace(
        '<origin xyz="0.0 0 0" rpy="0 0 0"/>', '<origin xyz="0.0 0 0" rpy="0.3 0.2 0"/>', 1
    )
    path = _write(tmp_path, "tilted.urdf", text)
    with pytest.raises(ap.RobotLoadError, match="2-D subspace.*task_axes"):
        ap.load_robot(path, link_frames=["link1_tip"], hand_frame="hand")
    robot = ap.load_robot(path, link_frames=["link1_tip"], hand_frame="hand", task_axes=(0, 1))
    assert robot.m == 2


def test_kinova_with_continuous_joints_runs_multi_preview():
    """The GA and the laws on an arm with continuous joints: the hand follows its path and
    Multi-Preview raises AMSIP over the pseudo-inverse alone."""
    path = _erd() / "kinova_description" / "robots" / "kinova.urdf"
    robot = ap.load_robot(
        path,
        link_frames=["j2s6s200_link_3", "j2s6s200_link_4"],
        hand_frame="j2s6s200_end_effector",
    )
    q0 = np.array([0.0, 2.9, 1.3, 0.0, 2.0, 0.0])
    r0 = robot.hand_position(q0)
    line = ap.LinePath(tuple(r0), tuple(r0 + np.array([0.1, 0.05, 0.0])), 2.0)
    scene = ap.Scene([ap.Sphere(tuple(r0 + np.array([0.0, 0.0, -0.3])), 0.05)])
    sc = ap.Scenario("kinova-line", robot, scene, line, q0, duration_s=2.0)
    runs = {c: ap.simulate(sc, controller=c) for c in ("none", "multi-preview")}
    for run in runs.values():  # (0.25 mm at the path's end, as on `straight`: RK4 stages
        # past the end of the line see the held path)
        assert np.linalg.norm(run.r - run.r_d, axis=1).max() < 1e-3
    assert runs["multi-preview"].amsip.mean() > runs["none"].amsip.mean()
