"""`Controller`: one control period of the paper's Fig. 3 as a call, for anyone's loop.

Each call of ``step(q_meas, t)`` is the block diagram, in order:

1. measure   the caller's measured joint angles q_meas (n,) [rad] at time t [s];
2. estimate  the estimator takes q_meas and the velocity the arm executed over the last
             period (`applied`, by default the controller's own last command), and predicts
             q^(t + i t~) (eqs 14, 15);
3. plan      one generation of the 1-step GA per preview point toward r_d(t + i t~)
             (Section III), for the laws that use the imaginary manipulators;
4. control   the law's joint velocity q'_d = J^+ (r'_d + K_p (r_d - r)) + (I - J^+ J) S l
             (eqs 1, 7-9), evaluated at q_meas (with the pose, J^+ (xi_d + K e): the task
             error's orientation rows log3(R_d R^T) with K_R; `kinematics.pose`);
5. safety    with a safety layer, the QP's closest velocity that keeps every damped pair
             d_safe apart (`control.safety`), held over the period.

`step` returns q'_d (n,) [rad/s] for the period [t, t + h): a zero-order-hold command. A
simulator that evaluates the law at every integrator stage (as `simulate`'s RK4 does) uses
`held(t_stage, q_stage_measured)`, the period's law with l(t), the plan and the prediction
held; ``held(t, q_meas)`` is exactly what `step` returned.

**Timing.** The controller keeps a period clock of step h (`h`) from ``reset(t0=...)``:

- the first `step` after `reset` is at t0 +- h/2 (a `TimingError` otherwise);
- a tick within half a period of its slot (t_last + h +- h/2) is a regular period: a late
  or early tick is accepted and the path is read at the t given;
- the same t again (a repeated tick) returns the period's command again, unchanged, without
  touching the estimator, the GA or the safety layer;
- a tick more than 1.5 h after the last one (skipped periods) re-initialises the estimator
  from this measurement (its coefficients assume evenly spaced samples) and is reported
  in ``info.reinitialised``; the GA keeps its population (still a good warm start);
- a tick earlier than t_last + h/2 (but not a repeat), or before t_last, is a `TimingError`.

**Latency.** The GA of a controller built from settings runs numba's serial kernel (the
results are the same as the multi-threaded one's): in a loop that does other work between
periods, the parallel kernel's worker threads sleep, and a woken or preempted thread stalls
its barrier for milliseconds (the measured p99: docs/design/measurements.md). Set
``ctrl.planner.ga.evaluator.parallel = "auto"`` to let it choose by timing; on a fresh
install, where the threaded kernel is neither compiled nor cached, "auto" compiles it only
after 30 s of serial work (`_compiled.PARALLEL_COMPILE_S`), which then stalls one period for
as long: compile it before the loop (one call with ``parallel = True``).

**Real-time mode.** ``with ctrl.realtime(): ...`` around a driver's loop (after `reset`)
collects once, moves every live object to the permanent generation (`gc.freeze`) and turns
the cyclic garbage collector off until the block ends, so that no collection pause lands in
a period: a period allocates only short-lived, acyclic objects (numpy arrays, the
`StepInfo`), freed by reference counting. `amsip-pin bench --only controller_step` reports
p50, p99 and the maximum over 10,000 periods with and without it.

Non-finite or mis-shaped measurements are `NonFiniteError` / `ShapeError`; `step` before
`reset` is a `ControllerStateError`.
"""

from __future__ import annotations

import contextlib
import gc
import math
import time
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from .._checks import check_array, check_number
from ..avoidance.scene import check_scene
from ..estimation import Estimator
from ..exceptions import ControllerStateError, SettingError, TimingError
from ..kinematics.ik import HandKinematics
from ..kinematics.robot import check_robot
from ..planning.ga import OneStepGA
from ..planning.preview import PreviewPlanner
from ..scenarios.library import (
    Scenario,
    check_overrides,
    check_reachable,
    check_scenario_name,
    scenario_names,
)
from ..scenarios.library import scenario as named_scenario
from .base import ControlLaw, HeldCommand, law_class, resolve_mask
from .limits import JointLimits, limit_names
from .period import Period
from .safety import SafetyFilter
from .settings import ControllerSettings, known_fields

if TYPE_CHECKING:
    from ..avoidance.scene import Scene
    from ..kinematics.robot import Robot

#: A tick this close to the last one (relative to h) is the same tick again.
REPEAT_TOL = 1e-9


class StepInfo(NamedTuple):
    """What the controller did in its last period (`Controller.info`)."""

    t: float  # the period's time [s]
    k: int  # the period's index since reset (slot of the period clock)
    q_pred: np.ndarray  # (p, n) the estimator's predictions q^(t + i t~) [rad]
    q_tilde: np.ndarray | None  # (p, n) the GA's imaginary manipulators (None: no planner)
    redundant: np.ndarray | None  # (n,) the redundant term l(t) (None: a whole-velocity law)
    command: np.ndarray  # (n,) the commanded joint velocity [rad/s]
    safety_rows: int | None  # damper rows within d_influence (None: no safety layer)
    clearance_m: float | None  # smallest damped-pair clearance the safety layer saw [m]
    wall_s: float  # wall time of the step [s]
    repeated: bool  # a repeated tick (the period's command returned again)
    reinitialised: bool  # skipped periods re-initialised the estimator
    #: the joint limits that changed the command this period ("velocity", "acceleration",
    #: "position"; `control.limits`), () when none did or without limits
    limited: tuple[str, ...] = ()
    #: how a QP that found no solution this period degraded (the law's, NEO's or pink's,
    #: or the safety layer's; the worse of the two): "relaxed" (its damper rows to "no
    #: approach") or "stopped" (q' = 0 within the joint box); None: no failure
    degraded: str | None = None


@runtime_checkable
class RunSettings(Protocol):
    """What a `Controller` reads of a run's settings (`ap.SimSettings`): the controller's
    slice, the simulated time (the reach of the path check) and how the settings and the
    scenario of a run are made (`SimSettings.of`)."""

    @property
    def duration_s(self) -> float | None: ...
    def controller_settings(self) -> ControllerSettings: ...
    @classmethod
    def of(
        cls, sc: object, keywords: dict[str, Any], base: Any = None
    ) -> tuple[RunSettings, Scenario]: ...


def _scenario(sc: object, overrides: dict | None = None) -> Scenario:
    """The scenario of a name (with its `overrides`) or an `ap.Scenario` (SettingError
    otherwise)."""
    if isinstance(sc, Scenario):
        if overrides:
            raise SettingError("scenario_overrides", overrides, "{} with an ap.Scenario object")
        return sc
    if overrides is not None and not isinstance(overrides, dict):
        raise SettingError("scenario_overrides", overrides, "a dict of scenario keywords")
    if isinstance(sc, str):
        check_scenario_name(sc)
        check_overrides(sc, overrides or {})
        return named_scenario(sc, **(overrides or {}))
    raise SettingError(
        "scenario",
        type(sc).__name__,
        "an ap.SimSettings, an ap.Scenario or one of " + " | ".join(scenario_names()),
    )


class _Clock:
    """The period clock of `Controller.step` (module docstring, Timing)."""

    def __init__(self, h: float, t0: float):
        self.h, self.t0 = h, t0
        self.t_last: float | None = None
        self.k = -1

    def tick(self, t: float) -> str:
        """'first' | 'regular' | 'repeat' | 'skipped' for a tick at t (TimingError if none)."""
        h = self.h
        if self.t_last is None:
            if abs(t - self.t0) > 0.5 * h:
                raise TimingError(
                    f"the first step after reset(t0={self.t0:g}) must be at t0 +- h/2 "
                    f"(h = {h:g} s), got t = {t:g}; call reset(t0=t) to start there",
                    t,
                    (self.t0 - 0.5 * h, self.t0 + 0.5 * h),
                )
            return self._advance(t, 1, "first")
        dt = t - self.t_last
        if abs(dt) <= REPEAT_TOL * h:
            return "repeat"
        if dt < 0.5 * h:
            raise TimingError(
                f"step at t = {t:g} s is {'before' if dt < 0 else 'too soon after'} the last "
                f"step at {self.t_last:g} s: the next period is due at {self.t_last + h:g} s "
                f"(accepted from {self.t_last + 0.5 * h:g} s on; the same t repeats the period)",
                t,
                (self.t_last + 0.5 * h, np.inf),
            )
        slots = max(1, math.floor(dt / h + 0.5))
        return self._advance(t, slots, "regular" if dt <= 1.5 * h else "skipped")

    def _advance(self, t: float, slots: int, kind: str) -> str:
        self.t_last, self.k = t, self.k + slots
        return kind


class Controller:
    """The control laws in anyone's loop: ``reset(q0, t0)``, then ``step(q_meas, t)`` once
    per period h (module docstring: the period's blocks and the timing rules).

    Built from a scenario (a name or an `ap.Scenario`) and its `ControllerSettings`:
    ``Controller("straight", settings=cs)``, or their fields as keywords,
    ``Controller("straight", controller="predictive", safety=True)`` (over `settings` when
    both are given). Or from a run's `ap.SimSettings`, as `simulate` is: ``Controller(s)``,
    or a `SimSettings` given beside a scenario, the base the keywords (any `SimSettings`
    field) override. Or from your own parts with `Controller.from_parts`.

    A scene whose primitives move (`ap.Moving`) is read at each step's t: the GA's evaluator,
    the law's own geometry (the gradient law, NEO) and the safety layer see the obstacles
    where they are in that period, and the safety layer's rows their velocity (design
    notes, the safety layer's derivation).

    Replay contract: for the kinematic plant, ``run.v[k]`` of ``simulate(...)`` is exactly
    (bit for bit) what a fresh Controller with the run's settings returns for
    ``step(run.q_meas[k], run.t[k])``, replayed in order from ``reset()``.

    Attributes:
        h: The control period [s].
        robot, scene, path: The arm, its scene, the hand path t -> (r_d, r'_d).
        settings: The settings it was built from: the `ControllerSettings`, or the run's
            `SimSettings` (None for a controller built from parts).
        controller_settings: The `ControllerSettings` it was built from (None for parts).
        law, estimator, planner, safety: The blocks (planner/safety None when absent).
        info: `StepInfo` of the last step (None before the first).
        resolved: The values the controller resolved (K_v, weights, mask, ...).
        q_posture: The posture target (n,) [rad] of the laws that take one (the scenario's
            `Scenario.q_posture`; None: none).
        posture: The scenario's posture reference t -> (q_r, q_r') on the way to
            `q_posture` (`Scenario.posture`; None: `q_posture` throughout).
    """

    def __init__(
        self,
        scenario: Scenario | str | RunSettings = "straight",
        settings: ControllerSettings | RunSettings | None = None,
        **keywords: Any,
    ):
        of_run = _run_settings(scenario, settings, keywords)
        if of_run is not None:  # a run's settings (ap.SimSettings)
            run, sc = of_run
            self._build(run.controller_settings(), sc, run.duration_s)
            self.settings: ControllerSettings | RunSettings | None = run
            return
        # the run's fields that define the Controller's task: the scenario, the path check's
        # reach (the other run fields belong to the plant and the sensor: `simulate`'s)
        overrides = keywords.pop("scenario_overrides", None)
        duration_s = keywords.pop("duration_s", None)
        if duration_s is not None:
            duration_s = check_number("duration_s", duration_s, lo=0.0, lo_open=True)
        if settings is None:
            cs = ControllerSettings(**known_fields(ControllerSettings, keywords))
        elif isinstance(settings, ControllerSettings):
            cs = settings.replace(**keywords) if keywords else settings
        else:
            raise SettingError(
                "settings", type(settings).__name__, "an ap.ControllerSettings or ap.SimSettings"
            )
        self._build(cs, _scenario(scenario, overrides), duration_s)
        self.settings = cs

    # ----- construction -------------------------------------------------------------------
    def _build(self, s: ControllerSettings, sc: Scenario, duration_s: float | None) -> None:
        """The blocks of `s` for the scenario `sc`; `duration_s`: the run's simulated time
        (None: the scenario's), the reach of the path check with the preview horizon."""
        robot = sc.robot
        law = law_class(s.controller).from_settings(s, robot, sc.scene)
        estimator = s.make_estimator()
        duration = sc.duration_s if duration_s is None else duration_s
        if s.path_check:
            check_reachable(sc, duration + s.n_preview * s.preview_s)
        planner = None
        if law.uses_plan:
            ga = OneStepGA(
                robot,
                sc.scene,
                n_preview=s.n_preview,
                population=s.population,
                seed=np.random.default_rng(s.ga_seed()),
                q0=sc.q0,
                options=s.ga_options,
            )
            # a control period is latency-bound: the serial kernel (identical results); the
            # parallel one stalls for milliseconds whenever a worker thread is preempted
            ga.evaluator.parallel = False
            planner = PreviewPlanner(ga, sc.path, s.preview_offsets())
        safety = SafetyFilter.from_settings(s, robot, sc.scene) if s.safety else None
        limits = JointLimits(robot, s.h_s, s.a_max) if s.limits == "urdf" else None
        self._setup(robot, sc.scene, sc.path, law, estimator, planner, safety, s.h_s,
                    s.preview_offsets(), sc.q0, limits)  # fmt: skip
        self.controller_settings: ControllerSettings | None = s
        self.scenario: Scenario | None = sc
        self.q_posture, self.posture = sc.q_posture, sc.posture
        w = s.raw_weights()  # as given, normalised (the law's own, for the laws with a plan)
        self.resolved.update(mask=resolve_mask(s.mask, robot).tolist(), weights=list(w / w.sum()))

    @classmethod
    def from_parts(
        cls,
        robot: Robot,
        path: Callable[[float], tuple[np.ndarray, np.ndarray]],
        law: ControlLaw,
        estimator: Estimator,
        h: float,
        *,
        scene: Scene | None = None,
        planner: PreviewPlanner | None = None,
        safety: SafetyFilter | None = None,
        offsets_s: np.ndarray | None = None,
        q0: np.ndarray | None = None,
        limits: JointLimits | str = "urdf",
        q_posture: np.ndarray | None = None,
    ) -> Controller:
        """A controller from your own blocks.

        Args:
            robot: The arm.
            path: t -> (r_d (m,), r'_d (m,)) [m, m/s], e.g. an `ap.LinePath`; with angular
                task axes (task vector, twist), e.g. an `ap.PosePath`.
            law: A `ControlLaw` (e.g. ``ap.control.MultiPreview(K_v=2.0)``).
            estimator: An `Estimator` (e.g. ``settings.make_estimator()``).
            h: The control period [s] (> 0).
            scene: The obstacles (the safety layer and the GA have their own copy).
            planner: A `PreviewPlanner` (needed by laws with ``uses_plan``).
            safety: A `SafetyFilter`, or None.
            offsets_s: The preview offsets i t~ [s] of the predictions (default: the
                planner's, else one offset of h).
            q0: The default initial configuration of `reset`.
            limits: "urdf" (the robot's velocity and position limits, `control.limits`),
                "none" (the law's command as it is) or your own `JointLimits` (e.g. with
                ``a_max``).
            q_posture: The posture target (n,) [rad] of the laws that take one
                (`Period.q_posture`; None: none).

        Raises:
            SettingError: An argument of the wrong kind or shape (named), h <= 0, or a law
                that uses the plan without a planner.
        """
        h = float(check_number("h", h, lo=0.0, lo_open=True))
        offsets_s, q0 = _check_parts(robot, path, law, estimator, scene, planner, safety,
                                     offsets_s, q0)  # fmt: skip
        if law.uses_plan and planner is None:
            raise SettingError("planner", None, f"a PreviewPlanner: {law.name!r} uses the plan")
        if offsets_s is None:
            offsets_s = planner.offsets_s if planner is not None else np.array([h])
        self = cls.__new__(cls)
        self._setup(robot, scene, path, law, estimator, planner, safety, h,
                    np.asarray(offsets_s, float), q0, _limits(limits, robot, h))  # fmt: skip
        self.settings, self.controller_settings, self.scenario = None, None, None
        if q_posture is not None:
            n = robot.nq
            q_posture = check_array("q_posture", q_posture, (n,), f"({n},) joint angles [rad]")
        self.q_posture, self.posture = q_posture, None
        return self

    def _setup(
        self,
        robot: Robot,
        scene: Scene | None,
        path: Callable[[float], tuple[np.ndarray, np.ndarray]],
        law: ControlLaw,
        estimator: Estimator,
        planner: PreviewPlanner | None,
        safety: SafetyFilter | None,
        h: float,
        offsets: np.ndarray,
        q0: np.ndarray | None,
        limits: JointLimits | None,
    ) -> None:
        self.robot, self.scene, self.path = robot, scene, path
        self.limits = limits
        self.law, self.estimator, self.planner, self.safety = law, estimator, planner, safety
        self.h, self.offsets_s = h, offsets
        self.q0 = None if q0 is None else np.array(q0, float)
        self.hand = HandKinematics(robot)
        self.info: StepInfo | None = None
        self.resolved: dict[str, Any] = dict(
            robot=robot.name,
            K_v=law.K_v,
            weights=list(law.weights),
            link_frames=list(robot.link_frames),
            hand_frame=robot.hand_frame,
            uses_plan=law.uses_plan,
            uses_prediction=law.uses_prediction,
            limits=limits.describe() if limits is not None else {"mode": "none"},
        )
        self._limited = dict.fromkeys(("velocity", "acceleration", "position"), 0)
        self._clock: _Clock | None = None
        self._held: Callable[[float, np.ndarray], np.ndarray] | None = None
        self._last: np.ndarray | None = None

    # ----- the period ---------------------------------------------------------------------
    def reset(self, q0: np.ndarray | None = None, t0: float = 0.0) -> None:
        """Start a run at t0 [s]: clear the estimator, the GA's population (drawn anew as at
        construction, its generator rewound) and the safety layer's warm start.

        Args:
            q0: The configuration the GA's first population is drawn around (default: the
                scenario's, or `from_parts`' q0).
            t0: The time of the first `step` [s].
        """
        t0 = float(check_number("t0", t0))
        if q0 is not None:
            q0 = check_array("q0", q0, (self.robot.nq,), f"({self.robot.nq},) joint angles")
        self.estimator.reset()
        self.law.reset()
        if self.planner is not None:
            self.planner.ga.reset(q0 if q0 is not None else self.q0)
        if self.safety is not None:
            self.safety.reset()
        self._clock = _Clock(self.h, t0)
        self._held, self._last, self.info = None, None, None
        self._limited = dict.fromkeys(self._limited, 0)

    def step(self, q_meas: np.ndarray, t: float, applied: np.ndarray | None = None) -> np.ndarray:
        """The commanded joint velocity (n,) [rad/s] for the period [t, t + h).

        Args:
            q_meas: The measured joint angles (n,) [rad].
            t: The period's time [s] (module docstring: the timing rules).
            applied: The joint velocity (n,) [rad/s] the arm executed over the last period,
                when it clipped or changed the command (default: the last command).
        """
        tic = time.perf_counter()
        if self._clock is None:
            raise ControllerStateError("call reset() before the first step()")
        n = self.robot.nq
        q_meas = check_array("q_meas", q_meas, (n,), f"({n},) measured joint angles [rad]")
        if self.limits is not None:  # before anything: nothing is commanded on it
            self.limits.check_measurement(q_meas)
        t = float(check_number("t", t))
        if applied is not None:
            applied = check_array("applied", applied, (n,), f"({n},) joint velocities [rad/s]")
        kind = self._clock.tick(t)
        if kind == "repeat" and self._last is not None and self.info is not None:  # the same t
            self.info = self.info._replace(repeated=True, wall_s=time.perf_counter() - tic)
            return self._last.copy()
        if kind == "skipped":
            self.estimator.reset()
        if self.scene is not None and self.scene.moving:
            self._move_obstacles(t)
        self.estimator.update(q_meas, self._last if applied is None else applied)
        q_pred = self.estimator.predict(self.offsets_s)
        q_tilde = self.planner.plan(t) if self.planner is not None else None
        period = Period(t, q_meas, self.path, self.hand,
                        q_pred if self.law.uses_prediction else None, q_tilde,
                        self._posture_at(t))  # fmt: skip
        law = self.law.command(period)
        held, v, bound = self._command(law, period)
        self._held, self._last = held, v
        k = self._clock.k
        self.info = self._info(t, k, q_pred, q_tilde, law, v, kind, time.perf_counter() - tic)
        if bound:
            self.info = self.info._replace(limited=limit_names(bound))
            for name in self.info.limited:
                self._limited[name] += 1
        degraded = self._degraded()
        if degraded is not None:
            self.info = self.info._replace(degraded=degraded)
        return v.copy()

    def _move_obstacles(self, t: float) -> None:
        """Every block that sees the scene reads it at the period's time t (`ap.Moving`): the
        GA's evaluator, the law's dampers (NEO) and the safety layer's."""
        assert self.scene is not None
        if self.planner is not None:
            self.planner.ga.evaluator.set_scene(self.scene.at(t))
        self.law.move_obstacles(t)
        if self.safety is not None:
            self.safety.move_obstacles(t)

    def _posture_at(self, t: float) -> np.ndarray | None:
        """The posture target of the period at t: the scenario's reference q_r(t) where it
        has one (`Scenario.posture`), else its fixed `q_posture` (None: none)."""
        if self.posture is not None:
            return self.posture(t)[0]
        return self.q_posture

    def _degraded(self) -> str | None:
        """The period's worst QP degradation, of the law's and the safety layer's."""
        found = {self.law.degraded, self.safety.last_degraded if self.safety else None}
        return "stopped" if "stopped" in found else "relaxed" if "relaxed" in found else None

    def _command(self, law: HeldCommand, period: Period) -> tuple[HeldCommand, np.ndarray, int]:
        """(the period's held command, its value at (t, q_meas), the limits that bound it):
        the law's command, through the safety layer and the joint limits (`control.limits`)."""
        lim, t, q = self.limits, period.t, period.q
        if self.safety is None:
            law.within(lim, self._last)
            v = law(t, q)
            return law, v, law.bound
        v, task = law.parts(t, q)
        if lim is None:
            v = self.safety.filter(period, v)
            return HeldCommand.hold(v), v, 0
        v0, first = lim.shape(np.asarray(v, float), self._last, task)
        v, second = lim.hold(self.safety.filter(period, v0), q)
        return HeldCommand.hold(v), v, first | second

    @contextlib.contextmanager
    def realtime(self) -> Iterator[Controller]:
        """Real-time mode for the block (module docstring): one `gc.collect`, `gc.freeze`,
        the cyclic collector off; on exit both are restored as they were (`gc.unfreeze`
        only where nothing was frozen before: an application's own freeze, or an outer
        block's, stays). Enter it after `reset` (a `ControllerStateError` before)."""
        if self._clock is None:
            raise ControllerStateError("call reset() before entering realtime()")
        enabled, frozen = gc.isenabled(), gc.get_freeze_count() > 0
        gc.collect()
        gc.freeze()
        gc.disable()
        try:
            yield self
        finally:
            if not frozen:  # an application's own freeze (before a fork, an outer block) stays
                gc.unfreeze()
            if enabled:
                gc.enable()

    def counts(self) -> dict[str, Any]:
        """What the limits and the law's QP did since `reset` (in `run.resolved`): the periods
        each limit changed the command (``limited_periods``), and the periods the law's own
        QP (NEO's, pink's) relaxed or stopped (``law_qp``; the safety layer's are in
        ``resolved["safety"]``)."""
        return {"limited_periods": dict(self._limited), "law_qp": self.law.qp_stats()}

    @property
    def held(self) -> Callable[[float, np.ndarray], np.ndarray]:
        """The last period's law, (stage time [s], measured stage angles (n,)) -> q'_d (n,),
        with l(t), the plan and the prediction held (constant with a safety layer)."""
        if self._held is None:
            raise ControllerStateError("no period yet: call reset() and step() first")
        return self._held

    def _info(self, t, k, q_pred, q_tilde, law, v, kind: str, wall_s: float) -> StepInfo:
        rows = clearance = None
        cons = self.safety.last_constraints if self.safety is not None else None
        if cons is not None:
            rows = int(np.count_nonzero(cons.active()))
            clearance = float(cons.clearance.min()) if cons.clearance.size else None
        return StepInfo(
            t=t,
            k=k,
            q_pred=q_pred,
            q_tilde=q_tilde,
            redundant=law.l,
            command=v,
            safety_rows=rows,
            clearance_m=clearance,
            wall_s=wall_s,
            repeated=False,
            reinitialised=kind == "skipped",
        )


def _limits(limits: JointLimits | str, robot: Robot, h: float) -> JointLimits | None:
    """The limits block of `from_parts`' `limits` argument."""
    if isinstance(limits, JointLimits):
        return limits
    if limits == "urdf":
        return JointLimits(robot, h)
    if limits == "none":
        return None
    raise SettingError("limits", limits, "'urdf' | 'none' | an ap.control.JointLimits")


def _check_parts(
    robot: object,
    path: object,
    law: object,
    estimator: object,
    scene: object,
    planner: object,
    safety: object,
    offsets_s: object,
    q0: object,
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """`Controller.from_parts`' arguments checked (SettingError naming the first wrong
    one); returns (offsets_s (p,) [s], q0 (n,) [rad]) as float arrays (or None)."""
    robot = check_robot(robot)
    if not callable(path):
        raise SettingError("path", type(path).__name__, "a callable t -> (r_d, r'_d)")
    kinds = (  # (argument, value, class, None allowed, what it must be)
        ("law", law, ControlLaw, False, "an ap.control ControlLaw (e.g. MultiPreview())"),
        ("estimator", estimator, Estimator, False, "an Estimator (settings.make_estimator())"),
        ("planner", planner, PreviewPlanner, True, "a PreviewPlanner or None"),
        ("safety", safety, SafetyFilter, True, "a SafetyFilter or None"),
    )
    for name, value, kind, optional, allowed in kinds:
        if not isinstance(value, kind) and not (optional and value is None):
            raise SettingError(name, type(value).__name__, allowed)
    check_scene(scene)
    if offsets_s is not None:
        expected = "(p,) preview offsets i t~ [s], p >= 1, each > 0"
        offsets_s = check_array("offsets_s", offsets_s, (-1,), expected, setting=True)
        if offsets_s.size == 0 or np.any(offsets_s <= 0):
            raise SettingError("offsets_s", offsets_s.tolist(), expected)
    if q0 is not None:
        n = robot.nq
        q0 = check_array("q0", q0, (n,), f"({n},) joint angles [rad]", setting=True)
    return offsets_s, q0


def _run_settings(
    scenario: object, settings: object, keywords: dict[str, Any]
) -> tuple[RunSettings, Scenario] | None:
    """The run's settings and scenario of a `RunSettings` given first, or beside a
    scenario (the base the keywords override; the scenario names itself); None without
    one."""
    if isinstance(settings, RunSettings):
        if isinstance(scenario, RunSettings):
            raise SettingError("settings", "twice", "one ap.SimSettings: the first argument")
        return type(settings).of(scenario, dict(keywords), base=settings)
    if isinstance(scenario, RunSettings):
        return type(scenario).of(scenario, dict(keywords))
    return None


__all__ = [
    "REPEAT_TOL",
    "Controller",
    "StepInfo",
    "RunSettings",
    "resolve_mask",  # re-exported from control.base, where it moved
]
