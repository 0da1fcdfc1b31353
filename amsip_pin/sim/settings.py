"""`SimSettings`: every setting of a run, in one frozen, validated, JSON-safe object.

The signature of `ap.simulate`, the CLI's flags, the run file's `settings` and the sweep and
cache keys all come from its fields: flat, the controller's (`ControllerSettings`, the same
fields with the same checks) among the run's own: the scenario and its overrides, the plant
and its servo (`PlantSettings`), the sensor noise, the seed and the duration. Each block
reads its slice: `controller_settings()`, `plant_settings()`. Defaults that depend on
other settings stay `None` here and are resolved by the simulation (the run records them
under `Run.resolved`): `duration_s` (the scenario's), `K_v` (the law's default), `weights`
(uniform), `mask` (all joints).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import MISSING, InitVar, dataclass, field, fields
from typing import Any

import numpy as np

from .._checks import check_memory
from ..control.settings import ControllerSettings, check_fields, fields_dict, known_fields
from ..control.settings import setting_field as _f
from ..exceptions import SettingError
from ..planning.ga import GAOptions, ga_bytes
from ..scenarios.library import Scenario, check_overrides, check_scenario_name, scenario_names
from ..scenarios.library import scenario as named_scenario
from .plant import MAX_SERVO_RATE_HZ, PlantSettings

#: Fields added after settings keys were first recorded (sweep tables, run caches), with
#: the value that `canonical_json` leaves out: the one that runs as the package did before
#: the field existed (the default, except `limits`, whose default "urdf" changes results),
#: so the keys of such settings are those recorded before it.
KEY_OMITTED_DEFAULTS: dict[str, Any] = {
    "K_R": None,
    "path_check": True,
    "limits": "none",
    "a_max": None,
    "posture_gain": 3.0,  # acts only on scenarios with a posture target (added with it)
}
_CONTROLLER_FIELDS = {f.name: f for f in fields(ControllerSettings)}


def _cf(name: str) -> Any:
    """The field `name` of `ControllerSettings` (its default and its metadata: help and
    check), for `SimSettings`."""
    f = _CONTROLLER_FIELDS[name]
    if f.default_factory is not MISSING:
        return field(default_factory=f.default_factory, metadata=f.metadata)
    return field(default=f.default, metadata=f.metadata)


@dataclass(frozen=True)
class SimSettings:
    """Every setting of one simulation run (the control laws of the paper's eqs 7-15 and the
    simulation of its section V), validated at construction.

    Fields carry their units; `help` of each field's metadata is the CLI's help text, and
    the rest of the metadata is the field's check (`check_field`). The controller's fields
    are those of `ControllerSettings` (validated by it: `controller_settings()`), the
    plant's make its `PlantSettings` (`plant_settings()`).
    Construct with keywords; `to_dict` / `from_dict` round-trip exactly through JSON;
    `key()` is a stable hash of the canonical JSON.
    """

    scenario: str = _f("straight", "scenario name (straight | planar | curve, or registered)")
    scenario_overrides: dict = _f(
        help="keyword overrides of the scenario, e.g. speed_m_s, back_and_forth, duration_s",
        default_factory=dict,
        kind="dict",
        allowed="a dict of scenario keywords",
    )
    controller: str = _cf("controller")
    order: int = _cf("order")
    predictor: str = _cf("predictor")
    predictor_options: dict = _cf("predictor_options")
    prediction_form: str | None = _cf("prediction_form")
    preview_s: float = _cf("preview_s")
    n_preview: int = _cf("n_preview")
    h_s: float = _cf("h_s")
    noise_std: float = _f(0.0, "joint-angle noise sigma [rad]", kind="number", lo=0.0)
    seed: int = _f(0, "seed of the noise and of the GA (two independent streams)", kind="int", lo=0)
    duration_s: float | None = _f(
        None,
        "simulated time [s] (default: the scenario's)",
        kind="number",
        lo=0.0,
        lo_open=True,
        optional=True,
    )
    path_check: bool = _cf("path_check")
    K_v: float | None = _cf("K_v")
    K_p: float = _cf("K_p")
    K_R: float | None = _cf("K_R")
    weights: tuple[float, ...] | None = _cf("weights")
    mask: tuple[float, ...] | str | None = _cf("mask")
    posture_gain: float = _cf("posture_gain")
    allow_unstable: bool = _cf("allow_unstable")
    plant: str = _f(
        "kinematic",
        "the arm: kinematic (follows q'_d exactly) | dynamic (rigid-body dynamics, joint "
        "servo) | mujoco (MuJoCo physics with contacts; extra: pip install amsip_pin[mujoco])",
    )
    servo_bandwidth_hz: float = _f(
        5.0,
        "dynamic and mujoco plants: joint-servo bandwidth [Hz]",
        kind="number",
        lo=0.0,
        lo_open=True,
    )
    servo_rate_hz: float = _f(
        1000.0,
        "dynamic and mujoco plants: servo rate [Hz] (MuJoCo's timestep 1 / rate), a multiple "
        "of 1 / h_s",
        kind="number",
        lo=0.0,
        hi=MAX_SERVO_RATE_HZ,
        lo_open=True,
    )
    population: int = _cf("population")
    gradient_gain: float = _cf("gradient_gain")
    manipulability_gain: float = _cf("manipulability_gain")
    safety: bool = _cf("safety")
    d_safe: float = _cf("d_safe")
    d_influence: float = _cf("d_influence")
    damper_gain: float = _cf("damper_gain")
    limits: str = _cf("limits")
    a_max: float | None = _cf("a_max")
    ga_options: GAOptions = _cf("ga_options")
    #: True for the settings of a `Scenario` object given to `simulate` (its name need not
    #: be registered).
    given_scenario: InitVar[bool] = False

    def __post_init__(self, given_scenario: bool) -> None:
        object.__setattr__(self, "_given_scenario", bool(given_scenario))
        check_fields(self)  # the fields checked alone, by their metadata
        self._check_scenario(given_scenario)
        cs = ControllerSettings(**{name: getattr(self, name) for name in _CONTROLLER_FIELDS})
        for name in _CONTROLLER_FIELDS:  # the canonical values (resolved predictor, tuples)
            object.__setattr__(self, name, getattr(cs, name))
        object.__setattr__(self, "_controller", cs)
        if self.duration_s is not None:
            check_steps(self.duration_s, self.h_s)
        self.plant_settings()  # the plant's check (servo steps, MuJoCo installed)

    def _check_scenario(self, given_scenario: bool) -> None:
        """A registered scenario and its overrides (any name for a given `Scenario`)."""
        if not given_scenario:
            check_scenario_name(self.scenario)
            check_overrides(self.scenario, self.scenario_overrides)
        elif not isinstance(self.scenario, str):
            raise SettingError("scenario", self.scenario, "a scenario name")

    # ----- the blocks' slices ---------------------------------------------------------------
    def controller_settings(self) -> ControllerSettings:
        """The controller's settings (the fields of `ControllerSettings`)."""
        cs: ControllerSettings = self.__dict__["_controller"]  # set by __post_init__
        return cs

    def plant_settings(self) -> PlantSettings:
        """The plant's settings (validated by the plant's `check_settings`)."""
        return PlantSettings(self.plant, self.h_s, self.servo_bandwidth_hz, self.servo_rate_hz)

    # ----- derived --------------------------------------------------------------------------
    def make_estimator(self):
        """The estimator block of these settings (`ControllerSettings.make_estimator`)."""
        return self.controller_settings().make_estimator()

    def raw_weights(self) -> np.ndarray:
        """The preview weights as given (uniform 1/p by default), before normalisation."""
        return self.controller_settings().raw_weights()

    def seed_streams(self) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
        """The run's two random streams of `seed`, (sensor noise, GA): independent, so the
        noise is the same for every controller with the same seed."""
        noise, ga = np.random.SeedSequence(self.seed).spawn(2)
        return noise, ga

    def preview_offsets(self) -> np.ndarray:
        """i t~ for i = 1..p [s]."""
        return self.controller_settings().preview_offsets()

    # ----- serialisation --------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Every field, JSON-safe (lists for tuples, a dict for the GA options)."""
        return fields_dict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SimSettings:
        """The settings of `to_dict` (or of a run file's `settings`); unknown keys rejected."""
        return cls(**known_fields(cls, d))

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Every setting's name, in field order."""
        return tuple(f.name for f in fields(cls))

    def canonical_json(self) -> str:
        """`to_dict` as JSON with sorted keys and no spaces (the input of `key`), without
        the fields of `KEY_OMITTED_DEFAULTS` at their default (so a field added later does
        not change the keys of the sweeps and caches made before it)."""
        d = {
            k: v
            for k, v in self.to_dict().items()
            if not (k in KEY_OMITTED_DEFAULTS and v == KEY_OMITTED_DEFAULTS[k])
        }
        return json.dumps(d, sort_keys=True, separators=(",", ":"))

    def key(self) -> str:
        """A stable hash of the settings (16 hex digits of the SHA-256 of `canonical_json`)."""
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()[:16]

    def replace(self, **changes: Any) -> SimSettings:
        """A copy with `changes` (validated again)."""
        given = getattr(self, "_given_scenario", False)
        return type(self)(**{**self.to_dict(), **changes}, given_scenario=given)

    @classmethod
    def of(
        cls, sc: object, keywords: dict[str, Any], base: SimSettings | None = None
    ) -> tuple[SimSettings, Scenario]:
        """The run's settings and scenario of `sc` (an `ap.SimSettings`, a scenario name or
        an `ap.Scenario`) and fields as keywords (over `base`'s, a scenario's own fields
        left out: `sc` names it)."""
        if base is not None:
            skip = ("scenario", "scenario_overrides")
            own = {f: getattr(base, f) for f in cls.field_names() if f not in skip}
            keywords = {**own, **keywords}
        if isinstance(sc, SimSettings):
            if keywords:
                sc = sc.replace(**keywords)
            return sc, named_scenario(sc.scenario, **sc.scenario_overrides)
        if isinstance(sc, str):
            settings = cls(scenario=sc, **known_fields(cls, keywords))
            return settings, named_scenario(settings.scenario, **settings.scenario_overrides)
        if isinstance(sc, Scenario):
            kw = known_fields(cls, keywords)
            if "scenario" in kw or "scenario_overrides" in kw:
                raise SettingError(
                    "scenario", kw.get("scenario"), "given once: the Scenario object"
                )
            settings = cls(
                scenario=sc.name, scenario_overrides=sc.overrides, **kw, given_scenario=True
            )
            return settings, sc
        raise SettingError(
            "scenario",
            type(sc).__name__,
            "an ap.SimSettings, an ap.Scenario or one of " + " | ".join(scenario_names()),
        )


def check_steps(duration_s: float, h_s: float) -> int:
    """The number of RK4 steps of `duration_s`, at least one (else SettingError)."""
    ratio = duration_s / h_s
    if not np.isfinite(ratio):
        raise SettingError("duration_s", duration_s, f"duration_s / h_s finite (h_s = {h_s} s)")
    n_steps = int(round(ratio))
    if n_steps < 1:
        raise SettingError("duration_s", duration_s, f">= h_s = {h_s} s (at least one step)")
    return n_steps


def run_bytes(n_steps: int, n: int, p: int, m: int, k: int) -> float:
    """Estimated bytes of a run's arrays: the recorder's (t, q, q_meas, v, tau, r_d, and
    q_pred, q_tilde of p shapes) and the batched kinematics of the recorded configurations
    (hand and link Jacobians, positions, segments), 8 bytes per float."""
    per_step = 1 + 5 * n + 2 * p * n + 2 * m + m * n + k * (m * n + 11)
    return 8.0 * (n_steps + 1) * per_step


def check_run_memory(n_steps: int, h_s: float, robot, p: int, population: int = 0) -> None:
    """Refuse, before allocating, a run whose arrays (`run_bytes` + `ga_bytes`) would not
    fit (`ResourceError` naming the estimated size and the budget)."""
    run = run_bytes(n_steps, robot.nq, p, robot.m, robot.n_links)
    ga = ga_bytes(p, population, robot.nq, robot.m)
    check_memory(
        run + ga,
        f"a run of {n_steps:,.4g} steps (h_s = {h_s} s, {p} x {population} GA individuals)",
        "shorten duration_s or raise h_s" if run >= ga else "lower population or n_preview",
    )


__all__ = ["KEY_OMITTED_DEFAULTS", "SimSettings", "check_run_memory", "check_steps", "run_bytes"]
