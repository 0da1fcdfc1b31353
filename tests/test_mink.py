"""The "mink" peer (issue 29 item 6): mink's differential IK on the kinematics layer's MuJoCo
model. Its hand site against Pinocchio's FK, one step against the damped least squares
solved by hand from Pinocchio's Jacobian, the collision pairs against the package's
collision model, the degraded periods, runs on every plant that keep the whole body clear
(coal's clearance) and the velocity limits, and the refusal without the extra."""

from __future__ import annotations

import sys

import numpy as np
import pinocchio as pin
import pytest

import amsip_pin as ap
from amsip_pin.control import Period, law_class
from amsip_pin.control.baselines import PINK_POSTURE_COST
from amsip_pin.control.limits import velocity_limits
from amsip_pin.kinematics.collision import robot_collision
from amsip_pin.kinematics.ik import HandKinematics

EPS = np.finfo(float).eps
#: The Panda on a random scene whose obstacle the plain law ("none") runs the arm into.
PANDA = dict(scenario_overrides=dict(robot="panda", seed=0, index=1))


def _solver(robot, scene=None, h_s=0.03):
    pytest.importorskip("mink")
    from amsip_pin.control.mink_ik import MinkSolver

    return MinkSolver(robot, scene, h_s, PINK_POSTURE_COST, 0.02, 0.15, 1.0)


def _period(robot, q, path, t=0.0):
    return Period(t, q, path, HandKinematics(robot))


# ----- the refusal -----------------------------------------------------------------------------


@pytest.mark.parametrize("blocked", ["mink", "mujoco"])
def test_mink_missing_is_a_clear_setting_error(monkeypatch, blocked):
    monkeypatch.setitem(sys.modules, blocked, None)  # import -> ImportError
    with pytest.raises(ap.SettingError, match=r"pip install amsip_pin\[mink\]") as exc:
        ap.SimSettings(controller="mink")
    assert exc.value.name == "controller" and exc.value.value == "mink"
    ap.SimSettings(controller="neo")  # the others are unaffected


def test_a_robot_without_a_urdf_file_is_refused():
    pytest.importorskip("mink")
    robot = ap.load_robot("planar4", link_lengths=[0.3, 0.3, 0.2])
    s = ap.ControllerSettings(controller="mink")
    with pytest.raises(ap.RobotLoadError, match="urdf_path is None"):
        law_class("mink").from_settings(s, robot, None)


# ----- the model against Pinocchio -------------------------------------------------------------


@pytest.mark.parametrize("name", ["panda", "pa10"])
def test_the_hand_site_is_pinocchios_hand_frame(name):
    """The site's pose at random q equals `robot.hand_pose(q)` to 1e-12: both compose the
    same ~10 rigid placements of the URDF in double precision (each adds a few eps of
    relative error on ~1 m), the existing bound of the plant's bodies (test_mujoco)."""
    robot = ap.load_robot(name)
    solver = _solver(robot)
    for q in robot.random_q(np.random.default_rng(4), 10):
        solver.update(q)
        want, got = robot.hand_pose(q), solver.hand_pose()
        np.testing.assert_allclose(got.translation, want.translation, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.rotation, want.rotation, rtol=0, atol=1e-12)


def test_collision_pairs_are_the_scene_and_the_allowed_self_pairs():
    """mink constrains every moving robot geom against every scene geom and exactly the
    link pairs of the package's allowed self pairs (the SRDF's: the Panda's adjacent and
    never-colliding links are not constrained)."""
    sc = ap.scenario("random", **PANDA["scenario_overrides"])
    solver = _solver(sc.robot, sc.scene)
    m, mj = solver.mj.model, solver.mj
    (limit,) = [lim for lim in solver.limits if type(lim).__name__ == "CollisionAvoidanceLimit"]
    obstacles = set(mj.obstacle_geoms.tolist())
    scene_pairs = {(a, b) for a, b in limit.geom_id_pairs if b in obstacles or a in obstacles}
    assert scene_pairs == {
        (min(r, o), max(r, o)) for r in mj.robot_geoms.tolist() for o in obstacles
    }
    body = {g: m.body(m.geom_bodyid[g]).name for g in range(m.ngeom)}
    got = {frozenset((body[a], body[b])) for a, b in limit.geom_id_pairs} - {
        frozenset((body[r], body[o])) for r, o in scene_pairs
    }
    collision = robot_collision(sc.robot)
    objects, frames = collision.geometry.geometryObjects, sc.robot.model.frames
    allowed = {
        frozenset(frames[objects[i].parentFrame].name for i in p) for p in collision.self_pairs
    }
    assert got == allowed and len(got) > 10
    assert frozenset(("panda_link1", "panda_link2")) not in got  # adjacent
    assert frozenset(("panda_link0", "panda_link4")) not in got  # the SRDF: never collide


# ----- one step against an independent reference -----------------------------------------------


def _reference(robot, q, goal: pin.SE3, q_posture, h_s, orientation_cost):
    """mink's QP solved by hand without constraints: v = dq / h with
    (sum_i J_i^T W_i^2 J_i + lambda I) dq = -sum_i J_i^T W_i^2 e_i: the hand task e =
    log6(oMh^-1 goal) (a body twist, [v; w]), J = -Jlog6(goal^-1 oMh) J_local (Pinocchio's
    log, its Jacobian and the frame Jacobian), W = diag(1, 1, 1, c_R x 3); the posture task
    e = q - q*, J = I, W = c_p; lambda = 1e-12 (solve_ik's damping). Where the rotation
    error is below sqrt(eps) (a position task: the rotation held), Jlog6 is replaced by the
    identity, as mink's jlog does there (it drops the translation's coupling term -1/2
    [rho]x of Jlog6, 1/2 |rho| ~ 1e-2 here: the first-order model J_local dq = e).
    Returns (v, H)."""
    model, data = robot.model, robot.model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    J_b = pin.getFrameJacobian(model, data, robot.hand_frame_id, pin.LOCAL)
    oMh = data.oMf[robot.hand_frame_id]
    e = pin.log6(oMh.inverse() * goal).vector
    T_tb = goal.inverse() * oMh
    small = np.linalg.norm(pin.log3(T_tb.rotation)) ** 2 < EPS
    J = -(np.eye(6) if small else pin.Jlog6(T_tb)) @ J_b
    W2 = np.diag([1.0, 1.0, 1.0] + [orientation_cost**2] * 3)
    c2 = PINK_POSTURE_COST**2
    H = J.T @ W2 @ J + c2 * np.eye(robot.nq) + 1e-12 * np.eye(robot.nq)
    g = J.T @ W2 @ e + c2 * (q - q_posture)
    return -np.linalg.solve(H, g) / h_s, H


def _inactive(solver, v, h_s):
    """Every row of mink's limits holds v with a margin (the QP's solution is then the
    unconstrained minimiser)."""
    dq = v * h_s
    full = np.zeros(solver.mj.model.nv)
    full[solver.mj.dof] = dq
    for limit in solver.limits:
        G, h = limit.compute_qp_inequalities(solver.configuration, h_s)
        if G is not None:
            finite = np.isfinite(h)
            assert np.all(G[finite] @ full < h[finite] - 1e-6), type(limit).__name__


@pytest.mark.parametrize("task", ["position", "pose"])
def test_one_step_is_the_damped_least_squares_by_hand(task):
    """Without active limits mink's velocity is the minimiser of its two tasks' weighted
    squares, computed here from Pinocchio's Jacobian and log: agreement to
    10 n cond(H) eps |v| (daqp solves the unconstrained KKT system by an LDL^T
    factorisation, backward stable; MuJoCo's and Pinocchio's kinematics agree to ~1e-15).
    The position target is built by hand (r + h (r'_d + K_p (r_d - r)), the rotation held);
    the pose target by `step_target`. The second step aims the posture at q_posture."""
    robot = ap.load_robot("panda", task_axes=task)
    h_s, K_p = 0.03, 10.0
    solver = _solver(robot, h_s=h_s)
    rng = np.random.default_rng(7)
    checked = 0
    for q in robot.random_q(rng, 6, margin=0.4):
        solver.reset()
        oMh = robot.hand_pose(q)
        r_d = oMh.translation + rng.uniform(-0.005, 0.005, 3)
        rdot_d = rng.uniform(-0.02, 0.02, 3)
        if task == "pose":
            R_d = pin.exp3(rng.uniform(-0.05, 0.05, 3)) @ oMh.rotation
            r_d = np.concatenate([r_d, R_d.ravel()])
            rdot_d = np.concatenate([rdot_d, rng.uniform(-0.05, 0.05, 3)])
            from amsip_pin.control.base import step_target

            goal = step_target(robot, oMh, r_d, rdot_d, K_p, None, h_s)
        else:
            p = oMh.translation + h_s * (rdot_d + K_p * (r_d - oMh.translation))
            goal = pin.SE3(oMh.rotation, p)
        q_star = np.clip(q + rng.uniform(-0.02, 0.02, robot.nq), robot.lower, robot.upper)
        for q_posture in (None, q_star):
            v = solver.velocity(q, (r_d, rdot_d), K_p, None, q_posture)
            want, H = _reference(robot, q, goal, q if q_posture is None else q_star, h_s,
                                 1.0 if task == "pose" else 0.0)  # fmt: skip
            _inactive(solver, want, h_s)
            tol = 10 * robot.nq * np.linalg.cond(H) * EPS * np.abs(want).max()
            np.testing.assert_allclose(v, want, rtol=0, atol=tol)
            assert solver.last_degraded is None
            checked += 1
    assert checked == 12


# ----- degraded periods ------------------------------------------------------------------------


def test_mink_relaxes_its_collision_rows_then_stops(monkeypatch):
    pytest.importorskip("mink")
    from mink.exceptions import NoSolutionFound

    from amsip_pin.control import mink_ik

    sc = ap.scenario("random", **PANDA["scenario_overrides"])
    s = ap.ControllerSettings(controller="mink")
    law = law_class("mink").from_settings(s, sc.robot, sc.scene)
    real, calls = mink_ik.mink.solve_ik, []

    def refuse(relaxed_too):
        def solve_ik(conf, tasks, dt, solver, limits, **kw):
            relaxed = limits is law.solver.relaxed_limits
            calls.append(relaxed)
            if relaxed and not relaxed_too:
                return real(conf, tasks, dt, solver, limits=limits, **kw)
            raise NoSolutionFound(solver)

        return solve_ik

    law.reset()
    q = sc.q0
    monkeypatch.setattr(mink_ik.mink, "solve_ik", refuse(relaxed_too=False))
    v = law.velocity(_period(sc.robot, q, sc.path, 0.0))
    assert calls == [False, True] and law.degraded == "relaxed"
    assert np.all(np.isfinite(v)) and np.abs(v).max() > 0
    (relaxed,) = law.solver.relaxed_limits[3:]
    assert relaxed.gain == 0.0 and law.solver.limits[3].gain > 0  # "no approach"
    monkeypatch.setattr(mink_ik.mink, "solve_ik", refuse(relaxed_too=True))
    v = law.velocity(_period(sc.robot, q, sc.path, 0.03))
    assert law.degraded == "stopped" and np.array_equal(v, np.zeros(sc.robot.nq))
    assert law.qp_stats() == {"relaxed_periods": 1, "stopped_periods": 1}
    assert law.solver.failures == 2
    monkeypatch.undo()
    law.velocity(_period(sc.robot, q, sc.path, 0.06))
    assert law.degraded is None
    law.reset()
    assert law.qp_stats() == {"relaxed_periods": 0, "stopped_periods": 0}


# ----- runs ------------------------------------------------------------------------------------


def _commands(run: ap.Run) -> np.ndarray:
    """The controller's commands of `run`, replayed from its measurements (bit for bit:
    tests/test_controller.py)."""
    ctrl = ap.Controller(ap.SimSettings.from_dict(run.settings))
    ctrl.reset()
    return np.array([ctrl.step(q, t) for q, t in zip(run.q_meas, run.t, strict=True)])


@pytest.mark.timeout(240)
@pytest.mark.parametrize("plant", ["kinematic", "dynamic", "mujoco"])
def test_mink_keeps_the_whole_body_clear_on_every_plant(plant):
    """The Panda on a scene whose obstacle "none" runs the arm into (whole-body clearance
    < 0): mink keeps coal's whole-body clearance (the URDF's meshes as coal's hulls) >= 0
    and within 2 mm of d_safe (mink's geoms are MuJoCo's hulls of the same meshes), its
    commands within the velocity limits, and tracks the path."""
    pytest.importorskip("mink")
    assert ap.simulate("random", controller="none", plant=plant, **PANDA).clearance.min() < 0
    run = ap.simulate("random", controller="mink", plant=plant, **PANDA)
    assert np.all(np.isfinite(run.q))
    assert run.clearance.min() >= 0.02 - 0.002
    assert run.self_clearance is None or run.self_clearance.min() > 0
    v = _commands(run)
    assert np.max(np.abs(v) / velocity_limits(ap.load_robot("panda"))) <= 1.0 + 1e-9
    assert np.linalg.norm(run.r - run.r_d, axis=1).max() < 5e-3
    assert run.resolved["law_qp"] == {"relaxed_periods": 0, "stopped_periods": 0}
