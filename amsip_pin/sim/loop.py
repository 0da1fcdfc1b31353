"""The simulation (paper section V, Fig. 3): a `Controller` in a loop with a sensor, a plant
and a recorder, as a user's own loop would run it.

Each control period k:

1. measure  q_meas[k] = q[k] + eps_k (`JointSensor`);
2. control  ``controller.step(q_meas[k], t_k, applied=plant.last_command)``: estimate,
            plan (1-step GA), the law, and the safety layer (`control.controller`), which keeps
            the whole body d_safe from the scene and from itself;
3. record;
4. plant    one step of the plant. The kinematic plant is RK4 of q' = held(t, q + eps_k):
            at every stage the period's law (l(t), the plan and the prediction held) is
            evaluated at the stage state as the controller measures it and at the stage time
            (path feed-forward r_d, r'_d), so with sigma = 0 this is plain RK4 of the closed
            loop. Its first stage is the command `step` returned. The dynamic plant holds
            the command over the period (zero-order hold) and clips it to the velocity
            limits, which reaches the estimator through `applied`.

The controller, the Jacobians and the estimator see only measured angles.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from ..control.controller import Controller, StepInfo
from ..exceptions import SettingError
from ..kinematics.collision import robot_collision
from ..results import Run
from ..scenarios.library import Scenario
from .divergence import DivergenceGuard
from .plant import Plant, make_plant
from .recorder import Recorder, StepFrame
from .sensor import JointSensor
from .settings import SimSettings, check_run_memory, check_steps


@dataclass
class Simulation:
    """The blocks of one run, built from its settings by `build_simulation`."""

    settings: SimSettings
    scenario: Scenario
    n_steps: int
    sensor: JointSensor
    controller: Controller
    plant: Plant
    recorder: Recorder
    resolved: dict[str, Any]

    @property
    def law(self):
        """The controller's law."""
        return self.controller.law

    @property
    def safety(self):
        """The controller's safety layer (None without one)."""
        return self.controller.safety

    @property
    def planner(self):
        """The controller's preview planner (None for laws without a plan)."""
        return self.controller.planner


def simulate(
    sc: Scenario | str | SimSettings = "straight",
    /,
    *,
    callback: Callable[[StepFrame], None] | None = None,
    progress: Callable[[int, int], None] | None = None,
    **keywords: Any,
) -> Run:
    """Simulate a scenario under a control law: the laws of the paper's eqs 7-15 on the
    simulated arm of its section V, one control period after the other: a `Controller` in
    a loop with the sensor, a plant and the recorder (module docstring).

    ``simulate(settings)`` runs an `ap.SimSettings`; ``simulate("straight", **keywords)``
    and ``simulate(scenario_object, **keywords)`` build the settings from the keywords,
    which are the fields of `SimSettings` (all of them but `scenario`, which `sc` gives;
    `SimSettings.field_names()` lists them, and each field's ``help`` metadata gives its
    meaning, unit and default, as ``amsip-pin simulate --help`` shows). The run's
    `settings` equal ``settings.to_dict()``; the values the run resolved (K_v, duration,
    mask, ...) are in `Run.resolved`.

    Replay contract: with the kinematic plant, ``run.v[k]`` is exactly, bit for bit, what a
    fresh ``Controller(SimSettings.from_dict(run.settings))`` returns for
    ``step(run.q_meas[k], run.t[k])`` replayed in order from ``reset()`` (for every
    controller, with noise and with the safety layer; `tests/test_controller.py`).

    Args:
        sc: `SimSettings`, a scenario name, or a `Scenario`.
        callback: Called with a `StepFrame` each control step (live viewers).
        progress: Called with (k, total steps) each step.

    Returns:
        The `Run` record.
    """
    settings, scen = SimSettings.of(sc, keywords)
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
    sc, rec, ctrl, sensor = sim.scenario, sim.recorder, sim.controller, sim.sensor
    T = sim.n_steps + 1
    state = sim.plant.initial(sc.q0)
    ctrl.reset(sc.q0, float(rec.t[0]))
    guard = DivergenceGuard.of(sim)  # stops a blown-up run with a DivergenceError

    def command(t: float, q: np.ndarray) -> np.ndarray:  # the law at a stage, as measured
        return ctrl.held(t, sensor.held(q))

    for k in range(T):
        tic = time.perf_counter()
        t = rec.t[k]
        q_meas = sensor.measure(state.q)
        v = ctrl.step(q_meas, t, applied=sim.plant.last_command)
        info = cast(StepInfo, ctrl.info)  # set by the step just taken
        rec.record(k, state.q, q_meas, info.q_pred, info.q_tilde, sc.path(t)[0])
        if callback is not None:
            callback(rec.frame(k, ctrl.hand(state.q)[1]))
        if progress is not None:
            progress(k + 1, T)
        if k < T - 1:
            new_state, v_cmd = sim.plant.step(t, state, command, first=v)
            guard.check(k + 1, new_state.q)
        else:
            new_state, v_cmd = state, v
        rec.record_motion(k, *sim.plant.motion(state, v_cmd))
        state = new_state
        rec.period_s[k] = time.perf_counter() - tic
    sim.resolved.update(sim.plant.resolved())  # e.g. the dynamic plant's saturated steps
    sim.resolved.update(ctrl.counts())  # the periods each joint limit bound
    if ctrl.safety is not None:
        sim.resolved["safety"] = ctrl.safety.stats().to_dict()
    return rec.run(sc.robot, sc.scene, sim.settings.to_dict(), sim.resolved)


def build_simulation(settings: SimSettings, sc: Scenario) -> Simulation:
    """The blocks of a run: the controller of the settings, the sensor, the plant and the
    recorder (the run's length and memory checked before anything is allocated)."""
    robot, n, p = sc.robot, sc.robot.nq, settings.n_preview
    duration = sc.duration_s if settings.duration_s is None else settings.duration_s
    n_steps = check_steps(duration, settings.h_s)
    check_run_memory(n_steps, settings.h_s, robot, p, settings.population)  # before allocating
    controller = Controller(sc, settings)
    noise_seq = settings.seed_streams()[0]
    resolved = dict(
        controller.resolved,
        duration_s=n_steps * settings.h_s,
        n_steps=n_steps,
        collision=robot_collision(robot).describe(),  # whole-body geometry, or why capsules
    )
    return Simulation(
        settings=settings,
        scenario=sc,
        n_steps=n_steps,
        sensor=JointSensor(settings.noise_std, np.random.default_rng(noise_seq), n),
        controller=controller,
        plant=make_plant(settings.plant_settings(), robot, sc.scene),
        recorder=Recorder(
            n_steps + 1, settings.h_s, n, p, robot.m_links, bool(robot.rotation_axes)
        ),
        resolved=resolved,
    )


__all__ = [
    "Simulation",
    "build_simulation",
    "run_simulation",
    "simulate",
]
