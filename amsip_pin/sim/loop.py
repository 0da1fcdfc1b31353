"""The simulation (paper section V, Fig. 3) composed of its blocks.

Each control period k:

1. measure  q_meas[k] = q[k] + eps_k (`JointSensor`);
2. estimate the estimator takes q_meas[k] and the last command, and predicts
            q^(t_k + i t~) (eqs 14, 15);
3. plan     one generation of the 1-step GA per preview point, targets r_d(t_k + i t~);
4. control  the law's joint-velocity command, l(t) held over the step (as the GA output,
            the prediction and the measurement error);
   safety   with ``safety=True``, the QP safety layer (`control.safety`) replaces the
            command by the closest velocity that keeps the whole body d_safe from the
            scene and from itself,
            held constant over the step;
5. record;
6. plant    one RK4 step of the kinematic arm. At every stage the law is evaluated at the
            stage state as the controller measures it (stage state + eps_k) and at the stage
            time (path feed-forward r_d, r'_d), so with sigma = 0 this is plain RK4 of the
            closed loop.

The controller, the Jacobians and the estimator see only measured angles.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._checks import check_array
from ..control import ControlLaw, SafetyFilter, default_mask, law_class
from ..control.settings import SimSettings, check_run_memory, check_steps
from ..estimation import Estimator
from ..exceptions import SettingError
from ..kinematics.collision import robot_collision
from ..kinematics.ik import HandKinematics
from ..planning.ga import OneStepGA
from ..planning.preview import PreviewPlanner
from ..results import Run
from ..scenarios.library import Scenario, check_reachable, scenario_names
from ..scenarios.library import scenario as named_scenario
from .divergence import DivergenceGuard
from .dynamics import DynamicPlant
from .plant import KinematicPlant
from .recorder import Recorder, StepFrame
from .sensor import JointSensor


@dataclass
class Simulation:
    """The blocks of one run, built from its settings by `build_simulation`."""

    settings: SimSettings
    scenario: Scenario
    n_steps: int
    sensor: JointSensor
    estimator: Estimator
    planner: PreviewPlanner | None
    law: ControlLaw
    plant: KinematicPlant | DynamicPlant
    hand: HandKinematics
    recorder: Recorder
    resolved: dict[str, Any]
    safety: SafetyFilter | None = None


def simulate(
    sc: Scenario | str | SimSettings = "straight",
    /,
    *,
    callback: Callable[[StepFrame], None] | None = None,
    progress: Callable[[int, int], None] | None = None,
    **keywords: Any,
) -> Run:
    """Simulate a scenario under a control law (SPEC sections 5-6).

    ``simulate(settings)`` runs an `ap.SimSettings`; ``simulate("straight", **keywords)``
    and ``simulate(scenario_object, **keywords)`` build the settings from the keywords (the
    fields of `SimSettings`: controller, order, preview_s, n_preview, h_s, noise_std, seed,
    duration_s, predictor, predictor_options, K_v, K_p, weights, mask, allow_unstable, population,
    gradient_gain, ga_options, manipulability_gain, safety, d_safe, d_influence, damper_gain).
    The run's `settings` equal ``settings.to_dict()``; the
    values the run resolved (K_v, duration, mask, ...) are in `Run.resolved`.

    Args:
        sc: `SimSettings`, a scenario name, or a `Scenario`.
        callback: Called with a `StepFrame` each control step (live viewers).
        progress: Called with (k, total steps) each step.

    Returns:
        The `Run` record.
    """
    settings, scen = _settings_and_scenario(sc, keywords)
    for name, fn in (("callback", callback), ("progress", progress)):
        if fn is not None and not callable(fn):
            raise SettingError(name, fn, "a callable or None")
    return run_simulation(build_simulation(settings, scen), callback, progress)


def run_simulation(
    sim: Simulation,
    callback: Callable[[StepFrame], None] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Run:
    """Run the blocks of `sim` for its steps; the `Run` record.

    The wall time of every control period (its blocks, and `callback` and `progress` when
    given) is left in ``sim.recorder.period_s``, not in the `Run` (whose files stay
    bit-identical run to run).
    """
    sc, rec, law = sim.scenario, sim.recorder, sim.law
    offsets, T = sim.settings.preview_offsets(), sim.n_steps + 1
    state = sim.plant.initial(sc.q0)
    sim.estimator.reset()
    guard = DivergenceGuard.of(sim)  # stops a blown-up run with a DivergenceError
    for k in range(T):
        tic = time.perf_counter()
        t = rec.t[k]
        q_meas = sim.sensor.measure(state.q)
        sim.estimator.update(q_meas, sim.plant.last_command)
        q_pred = sim.estimator.predict(offsets)
        q_tilde = sim.planner.plan(t) if sim.planner is not None else None
        command = law.command(q_meas, q_tilde, q_pred, sim.hand, sc.path, sim.sensor.held, t=t)
        if sim.safety is not None:  # law -> safety filter -> plant
            command = sim.safety.filter(q_meas, command(t, state.q))
        rec.record(k, state.q, q_meas, q_pred, q_tilde, sc.path(t)[0])
        if callback is not None:
            callback(rec.frame(k, sim.hand(state.q)[1]))
        if progress is not None:
            progress(k + 1, T)
        if k < T - 1:
            new_state, v_cmd = sim.plant.step(t, state, command)
            guard.check(k + 1, new_state.q)
        else:
            new_state, v_cmd = state, command(t, state.q)
        rec.record_motion(k, *sim.plant.motion(state, v_cmd))
        state = new_state
        rec.period_s[k] = time.perf_counter() - tic
    if isinstance(sim.plant, DynamicPlant):
        sim.resolved["saturated_servo_steps"] = sim.plant.saturated_steps
        sim.resolved["servo_steps"] = sim.plant.steps * sim.n_steps
    if sim.safety is not None:
        sim.resolved["safety"] = sim.safety.stats().to_dict()
    return rec.run(sc.robot, sc.scene, sim.settings.to_dict(), sim.resolved)


def build_simulation(settings: SimSettings, sc: Scenario) -> Simulation:
    """The blocks of a run: resolve the defaults that need the scenario, then build."""
    robot, n, p = sc.robot, sc.robot.nq, settings.n_preview
    duration = sc.duration_s if settings.duration_s is None else settings.duration_s
    n_steps = check_steps(duration, settings.h_s)
    check_run_memory(n_steps, settings.h_s, robot, p, settings.population)  # before allocating
    weights = settings.raw_weights()
    mask = _resolve_mask(settings.mask, robot)
    law = law_class(settings.controller).from_settings(settings, weights, mask, robot, sc.scene)
    estimator = settings.make_estimator()
    check_reachable(sc, duration + p * settings.preview_s)
    # independent streams: the noise is the same for every controller with the same seed
    noise_seq, ga_seq = np.random.SeedSequence(settings.seed).spawn(2)
    planner = None
    if law.uses_plan:
        ga = OneStepGA(
            robot,
            sc.scene,
            n_preview=p,
            population=settings.population,
            seed=np.random.default_rng(ga_seq),
            q0=sc.q0,
            options=settings.ga_options,
        )
        planner = PreviewPlanner(ga, sc.path, settings.preview_offsets())
    resolved = dict(
        robot=robot.name,
        K_v=law.K_v,
        duration_s=n_steps * settings.h_s,
        n_steps=n_steps,
        weights=list(law.weights),
        mask=mask.tolist(),
        link_frames=list(robot.link_frames),
        hand_frame=robot.hand_frame,
        uses_plan=law.uses_plan,
        uses_prediction=law.uses_prediction,
        collision=robot_collision(robot).describe(),  # whole-body geometry, or why capsules
    )
    return Simulation(
        settings=settings,
        scenario=sc,
        n_steps=n_steps,
        sensor=JointSensor(settings.noise_std, np.random.default_rng(noise_seq), n),
        estimator=estimator,
        planner=planner,
        law=law,
        plant=_plant(settings, robot),
        hand=HandKinematics(robot),
        recorder=Recorder(n_steps + 1, settings.h_s, n, p, robot.m),
        resolved=resolved,
        safety=SafetyFilter.from_settings(settings, robot, sc.scene) if settings.safety else None,
    )


def _plant(settings: SimSettings, robot) -> KinematicPlant | DynamicPlant:
    if settings.plant == "dynamic":
        return DynamicPlant(
            robot, settings.h_s, settings.servo_bandwidth_hz, settings.servo_rate_hz
        )
    return KinematicPlant(settings.h_s)


def _resolve_mask(mask: tuple[float, ...] | str | None, robot) -> np.ndarray:
    n = robot.nq
    if mask == "auto":
        return default_mask(robot)
    return check_array(
        "mask",
        np.ones(n) if mask is None else mask,
        (n,),
        f"({n},): 0 or 1 per joint, or 'auto'",
        setting=True,
        allow_bool=True,
    )


def _settings_and_scenario(sc: object, keywords: dict) -> tuple[SimSettings, Scenario]:
    if isinstance(sc, SimSettings):
        if keywords:
            sc = sc.replace(**keywords)
        return sc, named_scenario(sc.scenario, **sc.scenario_overrides)
    if isinstance(sc, str):
        settings = SimSettings(scenario=sc, **_known(keywords))
        return settings, named_scenario(settings.scenario, **settings.scenario_overrides)
    if isinstance(sc, Scenario):
        kw = _known(keywords)
        if "scenario" in kw or "scenario_overrides" in kw:
            raise SettingError("scenario", kw.get("scenario"), "given once: the Scenario object")
        settings = SimSettings(
            scenario=sc.name, scenario_overrides=sc.overrides, **kw, given_scenario=True
        )
        return settings, sc
    raise SettingError(
        "scenario",
        type(sc).__name__,
        "an ap.SimSettings, an ap.Scenario or one of " + " | ".join(scenario_names()),
    )


def _known(keywords: dict) -> dict:
    unknown = set(keywords) - set(SimSettings.field_names())
    if unknown:
        raise SettingError("setting", sorted(unknown)[0], ", ".join(SimSettings.field_names()))
    return keywords


__all__ = [
    "Simulation",
    "build_simulation",
    "run_simulation",
    "simulate",
]
