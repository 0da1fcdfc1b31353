"""Simulation (paper section V): scenarios, RK4 integration, measurement noise, recording.

The manipulator is kinematic: the true state integrates q' = q'_d with classical RK4 at step
h. Each control period k:

1. measure  q_meas[k] = q[k] + eps_k,  eps_k ~ N(0, sigma^2 I) white;
2. plan     one generation of the 1-step GA per preview point, targets r_d(t_k + i t~);
3. predict  q^(t_k + i t~) from q_meas[k], q_meas[k-1], q_meas[k-2] (eqs 14, 15);
4. control  l(t) of the chosen law (held over the step, as the GA output and the prediction);
5. integrate one RK4 step. At every stage the law is evaluated at the stage state as the
   controller measures it (stage state + eps_k, the period's measurement error) and at the
   stage time (path feed-forward r_d, r'_d), so with sigma = 0 this is plain RK4 of the
   closed loop.

The controller, the Jacobians and the predictor see only measured angles. Quantities of the
true configuration (hand position, AMSI, AMSIP, clearances) are computed once, batched, after
the run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ._checks import check_array, check_number
from .control import (
    CONTROLLERS,
    USES_GA,
    ControlLaw,
    joint_velocity,
    predictive_loop_radius,
    stable_gain,
    stable_gain_limit,
)
from .exceptions import SettingError, UnreachablePathError
from .manipulability import damped_pinv
from .prediction import ORDERS, Predictor
from .results import Run, versions
from .robot import Robot, load_robot
from .scene import Box, Capsule, Scene, Sphere, amsip_terms

# ----- paths -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class LinePath:
    """Straight segment from `start` to `end` [m] in `duration_s` [s].

    mode "once": constant speed, then held at `end` (so preview targets past the end stay
    reachable). mode "back-and-forth": s(t) = (1 - cos(pi t / T)) / 2, a smooth ping-pong.
    """

    start: tuple
    end: tuple
    duration_s: float
    mode: str = "once"

    def __post_init__(self):
        object.__setattr__(self, "_a", np.asarray(self.start, float))
        object.__setattr__(self, "_ab", np.asarray(self.end, float) - self._a)

    def __call__(self, t: float):
        T = self.duration_s
        if self.mode == "back-and-forth":
            s = 0.5 * (1.0 - np.cos(np.pi * t / T))
            ds = 0.5 * np.pi / T * np.sin(np.pi * t / T)
        elif t < 0:
            s, ds = 0.0, 0.0
        elif t < T:
            s, ds = t / T, 1.0 / T
        else:
            s, ds = 1.0, 0.0
        return self._a + s * self._ab, ds * self._ab


@dataclass(frozen=True)
class ArcPath:
    """Circular arc [m]: centre, radius, in the plane spanned by unit `u`, `v`; angle from
    `angle0` to `angle1` [rad] at constant speed in `duration_s`, then held."""

    center: tuple
    radius: float
    u: tuple
    v: tuple
    angle0: float
    angle1: float
    duration_s: float

    def __call__(self, t: float):
        c, u, v = (np.asarray(x, float) for x in (self.center, self.u, self.v))
        s = min(max(t / self.duration_s, 0.0), 1.0)
        w = (self.angle1 - self.angle0) / self.duration_s if 0 <= t < self.duration_s else 0.0
        th = self.angle0 + s * (self.angle1 - self.angle0)
        r = c + self.radius * (np.cos(th) * u + np.sin(th) * v)
        rdot = self.radius * w * (-np.sin(th) * u + np.cos(th) * v)
        return r, rdot


# ----- scenarios -------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Scenario:
    """A robot, its scene, a desired hand path and the initial configuration.

    `path(t)` returns (r_d, r'_d) in the task axes of the robot [m, m/s].
    """

    name: str
    robot: Robot
    scene: Scene
    path: Callable
    q0: np.ndarray
    duration_s: float
    overrides: dict = field(default_factory=dict)


SCENARIOS = ("straight", "planar", "curve")


class _HandKinematics:
    """Hand position and Jacobian of one configuration (owns its pin.Data workspace)."""

    def __init__(self, robot: Robot):
        self.model, self.data = robot.model, robot.model.createData()
        self.fid, self.ax = robot.hand_frame_id, list(robot.task_axes)

    def __call__(self, q):
        J = pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.LOCAL_WORLD_ALIGNED)[
            :3
        ][self.ax]
        return J, self.data.oMf[self.fid].translation[self.ax]


def solve_ik(
    robot: Robot,
    target,
    q_seed,
    iters: int = 200,
    tol_m: float = 1e-10,
    q_rest=None,
    rest_gain: float = 0.1,
) -> tuple[np.ndarray, float]:
    """Hand-position IK by damped least squares from `q_seed`, staying near `q_rest`.

    Returns (q, hand error [m]).
    """
    q = np.array(q_seed, float)
    q_rest = q if q_rest is None else np.asarray(q_rest, float)
    hand = _HandKinematics(robot)
    err = np.inf
    for _ in range(iters):
        J, r = hand(q)
        e = np.asarray(target) - r
        err = float(np.linalg.norm(e))
        if err < tol_m:
            break
        Jp = damped_pinv(J)
        q = q + Jp @ e + rest_gain * (np.eye(robot.nq) - Jp @ J) @ (q_rest - q)
        q = np.clip(q, robot.lower, robot.upper)
    return q, err


def _straight(speed_m_s=0.05, back_and_forth=False, duration_s=None, **kw):
    robot = load_robot("pa10")
    # The workpiece (target object) is a box in front of the robot; the hand (a tool 0.10 m
    # above the surface) runs along its near top edge. A spherical fixture hangs where the
    # elbow passes: the plain pseudo-inverse ("none") brings the upper arm 11 mm and the
    # forearm 19 mm from it, so avoidance matters.
    workpiece = Box(center=(0.55, 0.0, 0.20), size=(0.30, 0.90, 0.40))
    scene = Scene([workpiece, Sphere(center=(0.12, 0.10, 0.86), radius=0.06)], rho=0.10)
    start, end = np.array([0.40, -0.30, 0.50]), np.array([0.40, 0.30, 0.50])
    T = float(np.linalg.norm(end - start) / speed_m_s)
    path = LinePath(tuple(start), tuple(end), T, "back-and-forth" if back_and_forth else "once")
    q_seed = np.array([-0.6, 0.9, 0.0, 1.0, 0.0, 1.4, 0.0])
    q0, _ = solve_ik(robot, path(0.0)[0], q_seed)
    return robot, scene, path, q0, duration_s or T


def _planar(speed_m_s=0.06, back_and_forth=False, duration_s=None, **kw):
    robot = load_robot("planar4")
    scene = Scene(
        [
            Box(center=(0.78, 0.0, 0.0), size=(0.16, 0.8, 0.1)),
            Sphere(center=(0.35, 0.38, 0.0), radius=0.06),
        ],
        rho=0.10,
    )
    start, end = np.array([0.62, -0.25]), np.array([0.62, 0.25])
    T = float(np.linalg.norm(end - start) / speed_m_s)
    path = LinePath(tuple(start), tuple(end), T, "back-and-forth" if back_and_forth else "once")
    q0, _ = solve_ik(robot, path(0.0)[0], np.array([0.9, -0.9, -0.6, 0.4]))
    return robot, scene, path, q0, duration_s or T


def _curve(speed_m_s=0.05, duration_s=None, **kw):
    robot = load_robot("pa10")
    workpiece = Capsule(a=(0.55, 0.0, 0.0), b=(0.55, 0.0, 0.40), radius=0.12)
    scene = Scene([workpiece], rho=0.10)
    radius = 0.25
    angle0, angle1 = np.pi - 1.2, np.pi + 1.2
    T = float(radius * (angle1 - angle0) / speed_m_s)
    path = ArcPath((0.55, 0.0, 0.48), radius, (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), angle0, angle1, T)
    q0, _ = solve_ik(robot, path(0.0)[0], np.array([-0.6, 0.5, 0.0, 1.6, 0.0, 1.0, 0.0]))
    return robot, scene, path, q0, duration_s or T


_BUILDERS = {"straight": _straight, "planar": _planar, "curve": _curve}
_SCENARIO_KEYS = {"speed_m_s", "back_and_forth", "duration_s"}


def scenario(name: str = "straight", **overrides) -> Scenario:
    """A named scenario: "straight" (PA10 along a workpiece), "planar" (planar4, Fig. 4),
    "curve" (PA10 along an arc, the paper's future work).

    Keyword overrides: speed_m_s [m/s], back_and_forth (bool), duration_s [s].
    """
    if name not in _BUILDERS:
        raise SettingError("scenario", name, " | ".join(SCENARIOS))
    unknown = set(overrides) - _SCENARIO_KEYS
    if unknown:
        raise SettingError(
            "scenario override", sorted(unknown)[0], ", ".join(sorted(_SCENARIO_KEYS))
        )
    for key in ("speed_m_s", "duration_s"):
        if overrides.get(key) is not None:
            overrides[key] = check_number(key, overrides[key], lo=0.0, lo_open=True)
    if "back_and_forth" in overrides and not isinstance(overrides["back_and_forth"], bool):
        raise SettingError("back_and_forth", overrides["back_and_forth"], "True or False")
    robot, scene, path, q0, duration = _BUILDERS[name](**overrides)
    return Scenario(name, robot, scene, path, q0, float(duration), dict(overrides))


def check_reachable(sc: Scenario, t_end: float, samples: int = 60, tol_m: float = 1e-4) -> None:
    """Raise `UnreachablePathError` if the path leaves the workspace on [0, t_end].

    Follows the path with warm-started IK at `samples` times; reports the first failure.
    """
    q = sc.q0
    for t in np.linspace(0.0, t_end, samples):
        r = sc.path(float(t))[0]
        q, err = solve_ik(sc.robot, r, q, iters=100, tol_m=tol_m * 1e-3)
        if err > tol_m:
            raise UnreachablePathError(
                f"the desired hand path of scenario {sc.name!r} is not reachable by "
                f"{sc.robot.name} at t = {t:.2f} s (r_d = {np.round(r, 3).tolist()} m; closest "
                f"hand error {err * 1000:.1f} mm)"
            )


# ----- RK4 -------------------------------------------------------------------------------------


def rk4_step(f: Callable, t: float, y: np.ndarray, h: float) -> np.ndarray:
    """One classical Runge-Kutta step of y' = f(t, y)."""
    k1 = f(t, y)
    k2 = f(t + 0.5 * h, y + 0.5 * h * k1)
    k3 = f(t + 0.5 * h, y + 0.5 * h * k2)
    k4 = f(t + h, y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


class StepFrame(NamedTuple):
    """What a live viewer gets each control step."""

    k: int
    t: float
    q: np.ndarray  # (n,) true [rad]
    q_meas: np.ndarray  # (n,) measured [rad]
    q_pred: np.ndarray  # (p, n) predicted shapes [rad]
    q_tilde: np.ndarray  # (p, n) imaginary manipulators [rad] (NaN without GA)
    r: np.ndarray  # (m,) true hand position [m]
    r_d: np.ndarray  # (m,) desired hand position [m]


#: GA settings of the on-line (1-step) use, over `OneStepGA`'s defaults. Random immigrants
#: help the offline `solve` escape local peaks, but on-line they make the best individual jump
#: to distant self-motion branches that the null-space law cannot reach (measured on
#: `straight`: multi-preview mean AMSIP 0.0027 with 2 immigrants, 0.033 without).
ONLINE_GA_OPTIONS = {"immigrants": 0}
#: Keyword arguments `ga_options` may set.
GA_OPTION_NAMES = frozenset(
    {
        "crossover_rate",
        "blend_alpha",
        "mutation_rate",
        "mutation_std",
        "tournament",
        "n_elite",
        "repair_steps",
        "repair_tol",
        "error_eps",
        "init_std",
        "immigrants",
        "backend",
    }
)


def default_mask(robot: Robot, samples: int = 50, seed: int = 7) -> np.ndarray:
    """Mask S of eq (8): every joint that moves the hand or a link point.

    A joint whose Jacobian columns vanish for the hand and every link point at all sampled
    configurations (the PA10's last roll W2, on whose axis the hand lies) changes nothing
    the task or AMSIP sees; the GA leaves it random, so it is excluded from l(t).
    """
    kin = robot.kinematics(robot.random_q(np.random.default_rng(seed), samples))
    cols = np.concatenate(
        [np.abs(kin.J_hand), np.abs(kin.J_links).reshape(samples, -1, robot.nq)], axis=1
    ).max(axis=(0, 1))
    return (cols > 1e-9).astype(float)


def simulate(
    sc: Scenario | str,
    controller: str = "predictive",
    order: int = 2,
    preview_s: float = 0.3,
    n_preview: int = 3,
    h_s: float = 0.03,
    noise_std: float = 0.0,
    seed: int = 0,
    *,
    duration_s: float | None = None,
    prediction_form: str = "paper",
    K_v: float | None = None,
    K_p: float = 10.0,
    weights=None,
    mask=None,
    allow_unstable: bool = False,
    population: int = 64,
    gradient_gain: float = 50.0,
    ga_options: dict | None = None,
    callback: Callable[[StepFrame], None] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Run:
    """Simulate a scenario under a control law (SPEC sections 5-6).

    Args:
        sc: A `Scenario` or a scenario name.
        controller: "none" | "multi-preview" | "predictive" | "gradient".
        order: Prediction order, 1 (eq 14) or 2 (eq 15).
        prediction_form: "paper" (eqs 14-15 as printed) or "exact" (Lagrange extrapolation;
            see `amsip_pin.prediction`).
        preview_s: Preview time t~ [s] (> 0, a multiple of h_s).
        n_preview: Number p of preview points t_i* = t + i t~.
        h_s: RK4 step and sampling period h [s] (> 0).
        noise_std: sigma [rad] of the white Gaussian noise on each measured joint angle (>= 0).
        seed: Seed (integer >= 0) of the noise and of the GA, as two independent streams.
        duration_s: Simulated time [s] (>= h_s; default: the scenario's), rounded to a whole
            number of steps (the settings record the simulated time).
        K_v: Null-space gain [1/s]. Default: 2.0 for multi-preview; for predictive the
            largest gain whose linearised discrete loop is stable without ringing
            (`control.stable_gain`).
            A K_v that makes the predictive loop unstable is rejected.
        K_p: Hand feedback gain [1/s] (0 = the paper's literal eq 7).
        allow_unstable: Accept an unstable predictive K_v (to study the instability).
        weights: Preview weights k_i (default uniform; normalised to sum 1).
        mask: Redundant-joint mask S of eq (8), one 0/1 per joint (default: all joints, as
            SPEC section 5; "auto": `default_mask`, every joint that moves the hand or a link
            point).
        population: GA population per preview point.
        gradient_gain: k_g of the gradient baseline.
        ga_options: Keyword arguments of `OneStepGA`, over ONLINE_GA_OPTIONS.
        callback: Called with a `StepFrame` each control step (live viewers).
        progress: Called with (k, total steps) each step.

    Returns:
        The `Run` record.
    """
    if isinstance(sc, str):
        sc = scenario(sc)
    if not isinstance(sc, Scenario):
        raise SettingError(
            "scenario", type(sc).__name__, "an ap.Scenario or one of " + " | ".join(SCENARIOS)
        )
    if controller not in CONTROLLERS:
        raise SettingError("controller", controller, " | ".join(CONTROLLERS))
    if order not in ORDERS:
        raise SettingError("order", order, "1 or 2")
    h_s = check_number("h_s", h_s, lo=0.0, lo_open=True)
    preview_s = check_number("preview_s", preview_s, lo=0.0, lo_open=True)
    ratio = preview_s / h_s
    if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
        raise SettingError("preview_s", preview_s, f"a multiple of h_s = {h_s} s")
    n_preview = check_number("n_preview", n_preview, lo=1, integer=True)
    noise_std = check_number("noise_std", noise_std, lo=0.0)
    seed = check_number("seed", seed, lo=0, integer=True)
    duration = (
        sc.duration_s
        if duration_s is None
        else check_number("duration_s", duration_s, lo=0.0, lo_open=True)
    )
    n_steps = int(round(duration / h_s))
    if n_steps < 1:
        raise SettingError("duration_s", duration, f">= h_s = {h_s} s (at least one step)")
    population = check_number("population", population, lo=4, integer=True)
    robot, n = sc.robot, sc.robot.nq
    weights = check_array(
        "weights",
        np.full(n_preview, 1.0 / n_preview) if weights is None else weights,
        (n_preview,),
        f"({n_preview},): one weight per preview point",
        setting=True,
    )
    if isinstance(mask, str) and mask == "auto":
        mask = default_mask(robot)
    mask = check_array(
        "mask",
        np.ones(n) if mask is None else mask,
        (n,),
        f"({n},): 0 or 1 per joint, or 'auto'",
        setting=True,
    )
    if ga_options is not None and not isinstance(ga_options, dict):
        raise SettingError("ga_options", ga_options, "a dict of OneStepGA keyword arguments")
    for name, fn in (("callback", callback), ("progress", progress)):
        if fn is not None and not callable(fn):
            raise SettingError(name, fn, "a callable or None")
    ga_options = dict(ga_options or {})
    unknown = set(ga_options) - GA_OPTION_NAMES
    if unknown:
        raise SettingError("ga_options", sorted(unknown)[0], ", ".join(sorted(GA_OPTION_NAMES)))
    if K_v is None:
        K_v = 2.0
        if controller == "predictive":
            K_v = stable_gain(order, h_s, preview_s, weights, prediction_form)
    law = ControlLaw(
        controller,
        K_p=check_number("K_p", K_p, lo=0.0),
        K_v=check_number("K_v", K_v, lo=0.0),
        weights=weights,
        mask=mask,
        gradient_gain=check_number("gradient_gain", gradient_gain, lo=0.0),
    )
    if controller == "predictive" and not allow_unstable:
        radius = predictive_loop_radius(order, h_s, preview_s, law.weights, K_v, prediction_form)
        if radius >= 1.0:
            limit = stable_gain_limit(order, h_s, preview_s, law.weights, prediction_form)
            raise SettingError(
                "K_v",
                K_v,
                f"0 <= K_v < {limit:.4g} /s: with order {order}, h_s = {h_s}, "
                f"preview_s = {preview_s} the predictive loop's spectral radius is "
                f"{radius:.3g} >= 1 (unstable; allow_unstable=True to run it anyway)",
            )
    predictor = Predictor(order, h_s, preview_s, n_preview, form=prediction_form)
    check_reachable(sc, duration + n_preview * preview_s)

    T = n_steps + 1
    duration = n_steps * h_s  # the simulated time, a whole number of steps
    # independent streams: the noise is the same for every controller with the same seed
    noise_seq, ga_seq = np.random.SeedSequence(seed).spawn(2)
    rng = np.random.default_rng(noise_seq)
    ga = None
    if controller in USES_GA:
        from .ga import OneStepGA

        ga = OneStepGA(
            robot,
            sc.scene,
            n_preview=n_preview,
            population=population,
            seed=np.random.default_rng(ga_seq),
            q0=sc.q0,
            **{**ONLINE_GA_OPTIONS, **ga_options},
        )
    grad_fn = _amsip_gradient(robot, sc.scene) if controller == "gradient" else None
    hand = _HandKinematics(robot)

    t_arr = np.arange(T) * h_s
    q_true = np.empty((T, n))
    q_meas = np.empty((T, n))
    q_pred = np.empty((T, n_preview, n))
    q_tilde = np.full((T, n_preview, n), np.nan)
    r_d = np.empty((T, robot.m))
    q = sc.q0.copy()
    mask_arr = np.asarray(law.mask)
    preview_offsets = np.arange(1, n_preview + 1) * preview_s
    for k in range(T):
        t = t_arr[k]
        eps = rng.normal(0.0, noise_std, n) if noise_std > 0 else np.zeros(n)
        q_true[k], q_meas[k] = q, q + eps
        r_d[k] = sc.path(t)[0]
        qm1 = q_meas[k - 1] if k >= 1 else q_meas[0]
        qm2 = q_meas[k - 2] if k >= 2 else qm1
        q_pred[k] = predictor.predict(q_meas[k], qm1, qm2)
        if ga is not None:
            targets = np.array([sc.path(t + dt)[0] for dt in preview_offsets])
            q_tilde[k] = ga.step(targets).best_q
        l = law.redundant_term(
            q_meas[k], q_tilde[k], q_pred[k], grad_fn(q_meas[k]) if grad_fn else None
        )
        if callback is not None:
            callback(
                StepFrame(
                    k,
                    t,
                    q.copy(),
                    q_meas[k].copy(),
                    q_pred[k].copy(),
                    q_tilde[k].copy(),
                    hand(q)[1].copy(),
                    r_d[k].copy(),
                )
            )
        if progress is not None:
            progress(k + 1, T)
        if k == T - 1:
            break

        def f(ts, qs, eps=eps, l=l):
            J, r = hand(qs + eps)
            rd, rdot = sc.path(ts)
            return joint_velocity(J, r, rd, rdot, l, law.K_p, mask_arr)

        q = rk4_step(f, t, q, h_s)

    # quantities of the true configuration, batched
    kin = robot.kinematics(q_true)
    w, dist, amsip_v = amsip_terms(kin, robot, sc.scene)
    settings = dict(
        scenario=sc.name,
        scenario_overrides=sc.overrides,
        robot=robot.name,
        controller=controller,
        order=order,
        prediction_form=prediction_form,
        preview_s=preview_s,
        n_preview=n_preview,
        h_s=h_s,
        noise_std=noise_std,
        seed=seed,
        duration_s=duration,
        K_v=K_v,
        K_p=K_p,
        weights=list(law.weights),
        mask=list(law.mask),
        population=population,
        gradient_gain=gradient_gain,
        ga_options=ga_options,
        link_frames=list(robot.link_frames),
        hand_frame=robot.hand_frame,
    )
    return Run(
        t=t_arr,
        q=q_true,
        q_meas=q_meas,
        q_pred=q_pred,
        q_tilde=q_tilde,
        r=kin.r_hand[:, list(robot.task_axes)],
        r_d=r_d,
        amsi=w.sum(axis=-1),
        amsip=amsip_v,
        dist=dist,
        settings=settings,
        metadata={"versions": versions()},
    )


def _amsip_gradient(robot: Robot, scene: Scene, step: float = 1e-6):
    """grad_q AMSIP by central differences, all 2n configurations in one evaluator batch."""
    from .evaluator import PopulationEvaluator

    evaluator = PopulationEvaluator(robot, scene)
    n = robot.nq
    E = np.vstack([np.eye(n), -np.eye(n)]) * step

    def grad(q):
        vals = evaluator.evaluate(q[None, :] + E).amsip
        return (vals[:n] - vals[n:]) / (2 * step)

    return grad
