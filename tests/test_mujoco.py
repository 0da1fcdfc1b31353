"""The MuJoCo plant (issue 19): MuJoCo's model of the URDF against Pinocchio, the obstacles
against the package's closed-form distances, the servo, contacts, the recorded q/v/tau,
settings, sweeps, bench-scenes, and the refusal without the extra."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pinocchio as pin
import pytest

import amsip_pin as ap
from amsip_pin.avoidance.scene import primitive_distance
from amsip_pin.kinematics.robot import example_robot_data_dir

mujoco = pytest.importorskip("mujoco")

from amsip_pin.sim.mujoco_plant import MujocoPlant, build_mujoco_model  # noqa: E402


def _hold(t, q):
    return np.zeros_like(q)


def _through_obstacle_scenario():
    """`straight` with a sphere on the hand's path: under `none` the forearm follows the hand
    into it (as in test_safety)."""
    sc = ap.scenario("straight")
    sphere = ap.Sphere(center=(0.40, 0.05, 0.56), radius=0.05)
    scene = ap.Scene([*sc.scene.primitives, sphere], rho=sc.scene.rho)
    return ap.Scenario("through", sc.robot, scene, sc.path, sc.q0, sc.duration_s)


def _fixture_scenario():
    """`straight` with its fixture grown to 9 cm: `none` drives the upper arm into it, the
    hand's path stays free."""
    sc = ap.scenario("straight")
    work, fixture = sc.scene.primitives
    scene = ap.Scene([work, ap.Sphere(center=fixture.center, radius=0.09)], rho=sc.scene.rho)
    return ap.Scenario("fixture", sc.robot, scene, sc.path, sc.q0, sc.duration_s)


def _rms(run) -> float:
    return float(np.sqrt(np.mean(np.sum((run.r - run.r_d) ** 2, axis=1))))


# ----- the model against Pinocchio (an independent URDF parser) ------------------------------


@pytest.mark.parametrize(
    "name, kw",
    [("pa10", {}), ("planar4", {}), ("panda", {}), ("panda", {"locked_joints": ["panda_joint4"]})],
    ids=["pa10", "planar4", "panda", "panda-joint4-locked"],
)
def test_mujocos_model_of_the_urdf_matches_pinocchios(name, kw):
    """Every link's placement, the joint-space inertia M(q) and the gravity torques g(q) at
    random q. The Panda's fingers are fixed (Pinocchio's reduced model); its joint 4, whose
    limits exclude 0, locked at its upper limit -0.0698 rad (folded into the fixed joint)."""
    robot = ap.load_robot(name, **kw)
    mj = build_mujoco_model(robot, None, 1e-3)
    m, d = mj.model, mujoco.MjData(mj.model)
    pm = robot.model
    pd = pm.createData()
    links = [f for f in pm.frames if f.type == pin.FrameType.BODY]
    assert len(links) >= robot.nq and m.nv == robot.nq
    rng = np.random.default_rng(3)
    for q in robot.random_q(rng, 20):
        d.qpos[mj.qpos] = q
        mujoco.mj_forward(m, d)
        pin.framesForwardKinematics(pm, pd, q)
        for f in links:
            oMf = pd.oMf[pm.getFrameId(f.name, pin.FrameType.BODY)]
            body = m.body(f.name).id
            np.testing.assert_allclose(d.xpos[body], oMf.translation, atol=1e-12)
            np.testing.assert_allclose(d.xmat[body].reshape(3, 3), oMf.rotation, atol=1e-12)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        M_pin = pin.crba(pm, pd, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        np.testing.assert_allclose(
            M[np.ix_(mj.dof, mj.dof)], M_pin, atol=1e-12 * np.abs(M_pin).max()
        )
        g = pin.computeGeneralizedGravity(pm, pd, q)  # MuJoCo's bias at rest is gravity
        np.testing.assert_allclose(d.qfrc_bias[mj.dof], g, atol=1e-10 * max(1.0, np.abs(g).max()))
    # the URDF's effort limits clamp each joint's actuator force
    np.testing.assert_array_equal(m.jnt_actfrcrange[:, 1], pm.effortLimit)
    assert m.opt.timestep == 1e-3 and not mj.mesh_fallbacks


def test_the_panda_reads_its_stl_collision_meshes_from_package_paths():
    robot = ap.load_robot("panda")
    mj = build_mujoco_model(robot, None, 1e-3)
    m = mj.model
    files = sorted(p.name for p in (example_robot_data_dir() / "panda_description" / "meshes"
                                    / "collision").glob("link*.stl"))  # fmt: skip
    assert m.nmesh == len(files) + 1  # link0-7 and the hand (no visual DAE is read)
    meshes = {
        m.body(m.geom_bodyid[g]).name
        for g in mj.robot_geoms
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
    }
    assert {"panda_link1", "panda_link7", "panda_hand"} <= meshes
    # the fingers' boxes are robot geoms too; panda_link0 (fixed to the world) is not moving
    assert "panda_leftfinger" in {m.body(m.geom_bodyid[g]).name for g in mj.robot_geoms}
    assert "panda_link0" not in {m.body(m.geom_bodyid[g]).name for g in mj.robot_geoms}


def test_obstacle_geoms_match_the_packages_closed_form_distances():
    """mj_geomDistance from the PA10's shoulder sphere (r = 0.09 at the frame "shoulder") to
    a sphere, a rotated box and a capsule equals the package's point-primitive distance."""
    c, s = np.cos(0.6), np.sin(0.6)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array(
        [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
    )
    scene = ap.Scene([
        ap.Sphere(center=(0.5, 0.2, 0.4), radius=0.08),
        ap.Box(center=(0.1, -0.6, 0.5), size=(0.3, 0.1, 0.2), rotation=R),
        ap.Capsule(a=(-0.5, 0.3, 0.2), b=(-0.3, 0.5, 0.7), radius=0.05),
    ])  # fmt: skip
    robot = ap.load_robot("pa10")
    mj = build_mujoco_model(robot, scene, 1e-3)
    m, d = mj.model, mujoco.MjData(mj.model)
    link2 = m.body("link2").id
    (probe,) = [
        g
        for g in mj.robot_geoms
        if m.geom_bodyid[g] == link2 and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
    ]
    assert m.geom_size[probe][0] == 0.09 and len(mj.obstacle_geoms) == 3
    rng = np.random.default_rng(0)
    for q in robot.random_q(rng, 10):
        d.qpos[mj.qpos] = q
        mujoco.mj_kinematics(m, d)
        p = robot.frame_position(q, "shoulder")
        for g, prim in zip(mj.obstacle_geoms, scene.primitives, strict=True):
            want = primitive_distance(prim, p, p) - 0.09
            if want > 1e-3:  # (the package's distances are clipped at 0)
                got = mujoco.mj_geomDistance(m, d, probe, int(g), 10.0, None)
                assert got == pytest.approx(float(want), abs=1e-6)


def test_robot_geoms_collide_with_obstacles_only():
    mj = build_mujoco_model(ap.load_robot("pa10"), ap.scenario("straight").scene, 1e-3)
    m = mj.model
    assert np.all(m.geom_contype[mj.robot_geoms] == 1)
    assert np.all(m.geom_conaffinity[mj.robot_geoms] == 0)  # no self-contacts
    assert np.all(m.geom_contype[mj.obstacle_geoms] == 0)  # no obstacle-obstacle contacts
    assert np.all(m.geom_conaffinity[mj.obstacle_geoms] == 1)
    assert np.all(m.body_weldid[m.geom_bodyid[mj.obstacle_geoms]] == 0)  # static


# ----- the servo ---------------------------------------------------------------------------


def test_gravity_compensation_holds_a_pose_and_tau_is_the_gravity():
    robot = ap.load_robot("panda")
    plant = MujocoPlant(robot, None, 0.03)
    q0 = np.array([0.2, -0.6, 0.1, -2.0, 0.1, 1.5, 0.4])
    state = plant.initial(q0)
    for k in range(int(3.0 / 0.03)):
        state, _ = plant.step(k * 0.03, state, _hold)
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q0)
    assert np.abs(g).max() > 1
    assert np.abs(state.q - q0).max() <= 1e-9 and np.abs(state.v).max() <= 1e-9
    np.testing.assert_allclose(plant.tau, g, atol=1e-8)


@pytest.mark.parametrize("bandwidth_hz", [2.0, 5.0, 20.0])
def test_servo_step_response_matches_its_bandwidth(bandwidth_hz):
    """Joint PD at w^2 M_ii, 2 w M_ii: the 10-90 % rise time 3.358 / w of a critically
    damped joint, within the coupling to the other (servoed) joints."""
    robot = ap.load_robot("pa10")
    plant = MujocoPlant(robot, None, 0.001, bandwidth_hz, 1000.0)
    q0 = np.array([0.0, 0.8, 0.0, 1.2, 0.0, 0.6, 0.0])
    for j in (1, 3):
        state = plant.initial(q0)
        plant.q_ref = q0 + np.eye(7)[j] * 0.001  # a 1 mrad step of joint j
        x = []
        for k in range(3000):
            state, _ = plant.step(k * 0.001, state, _hold)
            x.append((state.q[j] - q0[j]) / 0.001)
        x = np.array(x)
        t = (np.arange(x.size) + 1) * 0.001
        rise = t[np.argmax(x >= 0.9)] - t[np.argmax(x >= 0.1)]
        assert rise == pytest.approx(3.3579 / (2 * np.pi * bandwidth_hz), rel=0.10)
        assert x.max() < 1.005 and abs(x[-1] - 1.0) < 1e-6
        assert plant.saturated_steps == 0


# ----- runs ----------------------------------------------------------------------------------


def test_a_run_records_mujocos_q_v_and_tau_and_resolves_its_counts(tmp_path):
    run = ap.simulate("straight", controller="none", plant="mujoco", duration_s=3.0)
    res = run.resolved
    assert res["mujoco_version"] == mujoco.__version__ and res["mujoco_contacts"] == 0
    assert res["mujoco_steps"] == 30 * (len(run.t) - 1) and res["mujoco_mesh_fallbacks"] == []
    assert 0 < res["mujoco_min_distance_m"] < 0.1
    effort = ap.load_robot("pa10").model.effortLimit
    assert run.tau is not None and np.all(np.abs(run.tau) <= effort)
    # q and v are MuJoCo's: the trapezoid rule of v gives the change of q
    h = run.settings["h_s"]
    fd = np.diff(run.q, axis=0) / h
    np.testing.assert_allclose(fd[20:], 0.5 * (run.v[1:] + run.v[:-1])[20:], atol=2e-4)
    assert np.abs(run.v).max() > 0.05
    back = ap.load_run(run.save(tmp_path / "m.npz"))  # the resolved counts are JSON-safe
    assert back.resolved["mujoco_contacts"] == 0
    np.testing.assert_array_equal(back.tau, run.tau)


def test_the_controller_measures_mujocos_angles_with_the_same_noise():
    kw = dict(controller="multi-preview", noise_std=1e-3, seed=4, duration_s=1.5)
    kin = ap.simulate("planar", **kw)
    mj = ap.simulate("planar", plant="mujoco", **kw)
    # the sensor's draws are those of every plant with this seed, added to MuJoCo's q
    np.testing.assert_allclose(mj.q_meas - mj.q, kin.q_meas - kin.q, atol=1e-12)
    assert not np.allclose(mj.q, kin.q, atol=1e-9, rtol=0)  # the physics is not the RK4 arm


def test_none_runs_into_the_obstacle_in_mujoco_and_the_safety_layer_keeps_it_clear():
    """The through-obstacle scene for 6 s (the forearm reaches the sphere at ~4.9 s)."""
    sc = _through_obstacle_scenario()
    free = ap.simulate(sc, controller="none", plant="mujoco", duration_s=6.0)
    assert free.resolved["mujoco_contacts"] > 100
    assert free.resolved["mujoco_min_distance_m"] < 0  # MuJoCo's penetration depth
    safe = ap.simulate(sc, controller="none", plant="mujoco", safety=True, duration_s=6.0)
    assert safe.resolved["mujoco_contacts"] == 0
    assert safe.resolved["mujoco_min_distance_m"] > 0
    assert safe.dist.min() >= 0.02 - 1e-3  # the capsules keep d_safe
    assert _rms(safe) <= 0.010


@pytest.mark.slow
def test_the_whole_through_obstacle_run_and_the_fixture_scene():
    """9 s of the through-obstacle scene (the hand must leave its path round the sphere:
    the same RMS error as the kinematic plant's), and the grown fixture, which only the
    upper arm meets (the hand keeps its path)."""
    sc = _through_obstacle_scenario()
    free = ap.simulate(sc, controller="none", plant="mujoco", duration_s=9.0)
    safe = ap.simulate(sc, controller="none", plant="mujoco", safety=True, duration_s=9.0)
    kin = ap.simulate(sc, controller="none", safety=True, duration_s=9.0)
    assert free.resolved["mujoco_contacts"] > 1000 and safe.resolved["mujoco_contacts"] == 0
    assert _rms(safe) == pytest.approx(_rms(kin), abs=1e-3)
    fx = _fixture_scenario()
    free = ap.simulate(fx, controller="none", plant="mujoco")
    safe = ap.simulate(fx, controller="none", plant="mujoco", safety=True)
    assert free.resolved["mujoco_contacts"] > 1000 and safe.resolved["mujoco_contacts"] == 0
    assert _rms(safe) <= 0.010


@pytest.mark.slow
def test_multi_preview_amsip_in_mujoco_is_the_kinematic_plants():
    kin = ap.simulate("straight", controller="multi-preview")
    mj = ap.simulate("straight", controller="multi-preview", plant="mujoco")
    assert mj.amsip.mean() == pytest.approx(kin.amsip.mean(), rel=0.05)
    assert np.linalg.norm(mj.r - mj.r_d, axis=1).max() < 0.005


# ----- settings, errors, extras ---------------------------------------------------------------


def test_mujoco_plant_settings():
    s = ap.SimSettings(plant="mujoco", servo_rate_hz=2000.0)
    assert ap.SimSettings.from_dict(s.to_dict()) == s
    with pytest.raises(ap.SettingError) as info:
        ap.SimSettings(plant="mujoco", servo_rate_hz=1010.0)
    assert info.value.name == "servo_rate_hz"
    with pytest.raises(ap.SettingError, match="kinematic | dynamic | mujoco"):
        ap.SimSettings(plant="bullet")


def test_a_state_mujoco_resets_is_a_divergence_error_not_a_silent_reset(tmp_path, monkeypatch):
    from amsip_pin.sim.plant import PlantState

    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to ./MUJOCO_LOG.TXT

    plant = MujocoPlant(ap.load_robot("planar4"), None, 0.03)
    plant.initial(np.zeros(4))
    bad = PlantState(np.array([np.nan, 0.0, 0.0, 0.0]), np.zeros(4))
    with pytest.raises(ap.DivergenceError, match="qpos became non-finite") as info:
        plant.step(0.3, bad, _hold)
    assert info.value.step == 11 and info.value.t == pytest.approx(0.33)
    assert "QPOS" in (tmp_path / "MUJOCO_LOG.TXT").read_text()


def test_a_robot_without_a_urdf_file_is_refused():
    robot = ap.load_robot("planar4", link_lengths=[0.3, 0.3, 0.2])
    with pytest.raises(ap.RobotLoadError, match="urdf_path is None"):
        MujocoPlant(robot, None, 0.03)


def test_without_mujoco_the_plant_is_a_setting_error_naming_the_extra():
    code = textwrap.dedent(
        """
        import sys

        class Block:
            def find_spec(self, name, path=None, target=None):
                if name == "mujoco" or name.startswith("mujoco."):
                    raise ImportError("mujoco blocked by the test")

        sys.meta_path.insert(0, Block())
        import amsip_pin as ap
        from amsip_pin.sim import mujoco_plant  # imports without MuJoCo
        for make in (lambda: ap.SimSettings(plant="mujoco"),
                     lambda: ap.simulate("planar", plant="mujoco", duration_s=0.3),
                     lambda: mujoco_plant.MujocoPlant(ap.load_robot("planar4"), None, 0.03)):
            try:
                make()
            except ap.SettingError as exc:
                print("refused:", exc.name, exc)
        print("kinematic:", ap.simulate("planar", controller="none", duration_s=0.3).q.shape)
        print("mujoco imported:", "mujoco" in sys.modules)
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    refused = [line for line in lines if line.startswith("refused: plant")]
    assert len(refused) == 3 and all("pip install amsip_pin[mujoco]" in r for r in refused)
    assert "kinematic: (11, 4)" in lines and "mujoco imported: False" in lines


def test_meshes_mujoco_cannot_read_fall_back_and_are_reported(tmp_path):
    """A DAE collision mesh: an STL of the same name beside it is read instead; else trimesh
    converts it; else (unreadable) it is dropped. Each is reported."""
    pytest.importorskip("collada")
    meshes = example_robot_data_dir() / "panda_description" / "meshes"
    shutil.copy(meshes / "visual" / "link1.dae", tmp_path / "a.dae")  # no STL beside it
    shutil.copy(meshes / "visual" / "link2.dae", tmp_path / "b.dae")
    shutil.copy(meshes / "collision" / "link2.stl", tmp_path / "b.stl")
    (tmp_path / "c.dae").write_text("not a mesh")
    inertial = ('<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" '
                'iyz="0" izz="0.01"/></inertial>')  # fmt: skip
    links, parent = [], "base"
    for i, (mesh, axis) in enumerate((("a.dae", "0 0 1"), ("b.dae", "0 1 0"), ("c.dae", "0 1 0"))):
        links.append(
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="l{i}"/>'
            f'<origin xyz="0 0 {0.3 * (i > 0)}"/><axis xyz="{axis}"/>'
            '<limit lower="-2" upper="2" effort="50" velocity="2"/></joint>'
            f'<link name="l{i}">{inertial}<collision><origin xyz="0 0 0.1" rpy="0 0 0.5"/>'
            f'<geometry><mesh filename="{mesh}"/></geometry></collision></link>'
        )
        parent = f"l{i}"
    urdf = (f'<robot name="meshy"><link name="base"/>{"".join(links)}'
            '<joint name="h" type="fixed"><parent link="l2"/><child link="hand"/>'
            '<origin xyz="0 0 0.3"/></joint><link name="hand"/></robot>')  # fmt: skip
    (tmp_path / "meshy.urdf").write_text(urdf)
    robot = ap.load_robot(tmp_path / "meshy.urdf", link_frames=["l1"], hand_frame="hand")
    mj = build_mujoco_model(robot, None, 1e-3)
    assert mj.mesh_fallbacks == (
        "l0: a.dae converted by trimesh",
        "l1: b.dae read as b.stl",
        "l2: c.dae dropped (MuJoCo reads STL/OBJ; trimesh failed)",
    )
    m = mj.model
    bodies = [m.body(m.geom_bodyid[g]).name for g in mj.robot_geoms]
    assert sorted(bodies) == ["l0", "l1"]  # l2's geometry was dropped
    # the converted mesh sits at the collision's origin in its link
    (g0,) = [g for g in mj.robot_geoms if m.geom_bodyid[g] == m.body("l0").id]
    assert m.geom_type[g0] == mujoco.mjtGeom.mjGEOM_MESH
    q0 = np.array([0.0, 0.5, 0.5])
    start = robot.hand_position(q0)
    path = ap.LinePath(tuple(start), tuple(start + [0.0, 0.02, 0.0]), 0.3)
    sc = ap.Scenario("meshy", robot, ap.Scene([]), path, q0, 0.3)
    out = ap.simulate(sc, controller="none", plant="mujoco")
    assert out.resolved["mujoco_mesh_fallbacks"] == list(mj.mesh_fallbacks)


# ----- sweeps and bench-scenes --------------------------------------------------------------


def test_a_sweep_row_of_a_mujoco_run_equals_the_direct_run():
    from amsip_pin.apps.sweeps.runner import run_row
    from amsip_pin.sim.metrics import run_metrics

    s = ap.SimSettings(scenario="planar", controller="multi-preview", plant="mujoco",
                       duration_s=0.9)  # fmt: skip
    row = run_row(s.to_dict())
    assert row["status"] == "ok" and row["plant"] == "mujoco"
    assert row["mean_amsip"] == run_metrics(ap.simulate(s))["mean_amsip"]


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_one_row_sweep_with_the_mujoco_plant(tmp_path):
    spec = {"fixed": {"scenario": "planar", "duration_s": 0.6, "plant": "mujoco"},
            "grid": {"controller": ["none"]}}  # fmt: skip
    result = ap.sweep(spec, tmp_path, workers=1, progress=False)
    assert result.ran == 1 and result.statuses == {"ok": 1}


def test_bench_scenes_with_the_mujoco_plant(tmp_path, capsys):
    import json

    import pandas as pd

    from amsip_pin.apps.cli import main

    out = tmp_path / "bench"
    argv = ["bench-scenes", "--n", "1", "--robot", "pa10", "--controllers", "none",
            "--safety", "off", "--duration", "1.5", "--plant", "mujoco", "--out", str(out),
            "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    rows = pd.read_parquet(out / "bench_scenes.parquet")
    assert len(rows) == 1 and rows.status[0] == "ok"
    info = json.loads((out / "bench_scenes.json").read_text())["info"]
    assert info["plant"] == "mujoco"
    assert "mujoco plant" in (out / "bench_scenes.md").read_text()
    s = ap.SimSettings.from_dict(
        {**ap.SimSettings(scenario="random", scenario_overrides={"robot": "pa10", "seed": 0,
         "index": 0}, controller="none", duration_s=1.5, plant="mujoco").to_dict()}
    )  # fmt: skip
    run = ap.simulate(s)
    assert rows.mean_amsip[0] == run.amsip.mean()
    assert rows.contact[0] == (run.dist.min() <= 0 or run.resolved["mujoco_contacts"] > 0)
