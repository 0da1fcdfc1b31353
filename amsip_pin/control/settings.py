"""`SimSettings`: every setting of a run, in one frozen, validated, JSON-safe object.

The signature of `ap.simulate`, the CLI's flags, the run file's `settings` and the sweep and
cache keys all come from its fields. Defaults that depend on other settings stay `None`
here and are resolved by the simulation (the run records them under `Run.resolved`):
`duration_s` (the scenario's), `K_v` (the law's default), `weights` (uniform), `mask` (all
joints).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import InitVar, dataclass, field, fields
from typing import Any

import numpy as np

from .._checks import MAX_PREVIEW_POINTS, check_int, check_memory, check_number
from ..estimation import ORDERS, Estimator, predictor_class
from ..exceptions import SettingError
from ..planning.ga import GAOptions, ga_bytes
from ..scenarios.library import check_overrides, check_scenario_name
from .base import check_mask, check_weights, law_class
from .limits import LIMIT_MODES
from .safety import check_dampers
from .stability import FORM_PREDICTOR

#: The plants (`SimSettings.plant`).
PLANTS = ("kinematic", "dynamic", "mujoco")
#: The MuJoCo plant's floor version (MjSpec's URDF import, mj_geomDistance, the pid actuator
#: with position and velocity setpoints) and the extra that installs it.
MUJOCO_MIN_VERSION = (4, 1)
MUJOCO_EXTRA = "pip install amsip_pin[mujoco]"
#: Fastest servo rate of the dynamic plant [Hz] (real joint servos run at <= 40 kHz; each
#: servo step is one ABA call).
MAX_SERVO_RATE_HZ = 1e6
#: GA options of the on-line (1-step) use, over `GAOptions`' defaults. Random immigrants
#: help the offline `solve` escape local peaks, but on-line they make the best individual jump
#: to distant self-motion branches that the null-space law cannot reach (measured on
#: `straight`: multi-preview mean AMSIP 0.0027 with 2 immigrants, 0.033 without).
ONLINE_GA_OPTIONS: dict[str, Any] = {"immigrants": 0}
#: Fields added after settings keys were first recorded (sweep tables, run caches), with
#: the value that `canonical_json` leaves out: the one that runs as the package did before
#: the field existed (the default, except `limits`, whose default "urdf" changes results),
#: so the keys of such settings are those recorded before it.
KEY_OMITTED_DEFAULTS: dict[str, Any] = {
    "K_R": None,
    "path_check": True,
    "limits": "none",
    "a_max": None,
}


def _online_ga() -> GAOptions:
    return GAOptions(**ONLINE_GA_OPTIONS)


def _f(default: Any = None, help: str = "", **kw: Any) -> Any:
    """A field with its metadata: `help` (the CLI's help text) and how `check_field`
    validates it (`kind` and its keywords; a field without `kind` is checked by a method of
    `SimSettings`, as its rule involves other fields)."""
    if "default_factory" in kw:
        return field(default_factory=kw.pop("default_factory"), metadata={"help": help, **kw})
    return field(default=default, metadata={"help": help, **kw})


def check_field(name: str, value: Any, meta: Any) -> Any:
    """`value` of the field `name` validated by its metadata, in its canonical type.

    Kinds: "number" (`check_number` with lo, hi, lo_open), "int" (`check_int` with lo, hi),
    "bool" (True or False), "choice" (one of `choices`, never a bool; the allowed values are
    given as `allowed`, else the choices joined by " | "), "dict" (a dict, copied; `allowed`
    describes it). `optional=True` also accepts None. Raises `SettingError`.
    """
    kind = meta["kind"]
    if value is None and meta.get("optional", False):
        return None
    if kind == "number":
        return check_number(
            name, value, meta.get("lo"), meta.get("hi"), lo_open=meta.get("lo_open", False)
        )
    if kind == "int":
        return check_int(name, value, meta.get("lo"), meta.get("hi"))
    if kind == "bool":
        if not isinstance(value, bool):
            raise SettingError(name, value, "True or False")
        return value
    if kind == "choice":
        choices = meta["choices"]
        allowed = meta.get("allowed") or " | ".join(str(c) for c in choices)
        if isinstance(value, bool) or value not in choices:
            raise SettingError(name, value, allowed)
        return next(c for c in choices if c == value)  # e.g. the int 2 for 2.0
    if kind == "dict":
        if not isinstance(value, dict):
            raise SettingError(name, value, meta["allowed"])
        return dict(value)
    raise TypeError(f"SimSettings.{name}: unknown kind {kind!r}")  # pragma: no cover


@dataclass(frozen=True)
class SimSettings:
    """Every setting of one simulation run (the control laws of the paper's eqs 7-15 and the
    simulation of its section V), validated at construction.

    Fields carry their units; `help` of each field's metadata is the CLI's help text, and
    the rest of the metadata is the field's check (`check_field`).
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
    controller: str = _f("predictive", "control law")
    order: int = _f(
        2,
        "prediction order, 1 (eq 14) or 2 (eq 15)",
        kind="choice",
        choices=ORDERS,
        allowed="1 or 2",
    )
    predictor: str = _f("paper", "estimator of the predictive law")
    predictor_options: dict = _f(
        help="options of the predictor",
        default_factory=dict,
        kind="dict",
        allowed="a dict of options",
    )
    prediction_form: str | None = _f(
        None,
        "former name of the predictor: paper | exact (= predictor lagrange); resolved "
        "into `predictor` at construction (then None)",
    )
    preview_s: float = _f(
        0.3, "preview time t~ [s] (> 0, a multiple of h_s)", kind="number", lo=0.0, lo_open=True
    )
    n_preview: int = _f(
        3, "number p of preview points t + i t~", kind="int", lo=1, hi=MAX_PREVIEW_POINTS
    )
    h_s: float = _f(0.03, "RK4 step and sampling period h [s]", kind="number", lo=0.0, lo_open=True)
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
    path_check: bool = _f(
        True,
        "refuse a desired hand path that IK cannot reach (within 1 cm, 0.05 rad) when the "
        "run is built; False skips the check (reactive tasks whose path is not known ahead)",
        kind="bool",
    )
    K_v: float | None = _f(
        None,
        "null-space gain [1/s] (default: 2 for multi-preview; for predictive the largest "
        "stable gain without ringing)",
        kind="number",
        lo=0.0,
        optional=True,
    )
    K_p: float = _f(
        10.0, "hand feedback gain [1/s] (0: the paper's literal eq 7)", kind="number", lo=0.0
    )
    K_R: float | None = _f(
        None,
        "hand orientation feedback gain [1/s] of a task with angular axes (default: the "
        "same as K_p)",
        kind="number",
        lo=0.0,
        optional=True,
    )
    weights: tuple[float, ...] | None = _f(None, "preview weights k_i (default uniform)")
    mask: tuple[float, ...] | str | None = _f(
        None, "redundant-joint mask S, one 0/1 per joint, or 'auto' (default: all joints)"
    )
    allow_unstable: bool = _f(False, "accept an unstable predictive K_v", kind="bool")
    plant: str = _f(
        "kinematic",
        "the arm: kinematic (follows q'_d exactly) | dynamic (rigid-body dynamics, joint "
        "servo) | mujoco (MuJoCo physics with contacts; extra: pip install amsip_pin[mujoco])",
        kind="choice",
        choices=PLANTS,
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
    population: int = _f(64, "GA population per preview point", kind="int", lo=4)
    gradient_gain: float = _f(50.0, "k_g of the gradient baseline", kind="number", lo=0.0)
    manipulability_gain: float = _f(
        5.0,
        "k_m of the manipulability baselines park and neo: l = k_m dm/dq [1/s per m^3]",
        kind="number",
        lo=0.0,
    )
    safety: bool = _f(
        False,
        "the safety layer: a QP keeps the whole body (its collision geometry) d_safe from the "
        "scene and from itself",
        kind="bool",
    )
    d_safe: float = _f(0.02, "safety layer and neo: the clearance kept [m]")
    d_influence: float = _f(
        0.15, "safety layer and neo: distance below which a pair's damper acts [m]"
    )
    damper_gain: float = _f(
        1.0,
        "safety layer and neo: damper gain xi [m/s], the approach speed allowed at "
        "d_influence (NEO's; <= (d_influence - d_safe) / h_s)",
    )
    limits: str = _f(
        "urdf",
        "joint limits on every law's command: urdf (the URDF's velocity limits, the whole "
        "command scaled; its position limits through joint dampers) | none (the paper's "
        "unlimited laws)",
        kind="choice",
        choices=LIMIT_MODES,
    )
    a_max: float | None = _f(
        None,
        "with limits=urdf: the largest change of a joint's command per second [rad/s^2] "
        "(default: none; URDFs carry no acceleration limits)",
        kind="number",
        lo=0.0,
        lo_open=True,
        optional=True,
    )
    ga_options: GAOptions = _f(
        help="options of the 1-step GA (over the on-line defaults: no immigrants)",
        default_factory=_online_ga,
    )
    #: True for the settings of a `Scenario` object given to `simulate` (its name need not
    #: be registered).
    given_scenario: InitVar[bool] = False

    def __post_init__(self, given_scenario: bool) -> None:
        object.__setattr__(self, "_given_scenario", bool(given_scenario))
        for f in fields(self):  # the fields checked alone, by their metadata
            if "kind" in f.metadata:
                value = check_field(f.name, getattr(self, f.name), f.metadata)
                object.__setattr__(self, f.name, value)
        self._check_scenario(given_scenario)
        law = law_class(self.controller)
        self._resolve_predictor()
        self._check_timing()
        if self.weights is not None:
            w = check_weights(
                self.weights,
                (self.n_preview,),
                f"({self.n_preview},): one weight per preview point",
            )
            object.__setattr__(self, "weights", tuple(float(x) for x in w))
        object.__setattr__(self, "mask", _check_mask(self.mask))
        if isinstance(self.ga_options, dict):
            object.__setattr__(self, "ga_options", GAOptions.merged(_online_ga(), self.ga_options))
        elif not isinstance(self.ga_options, GAOptions):
            raise SettingError(
                "ga_options", self.ga_options, "a dict of OneStepGA keyword arguments"
            )
        self._check_safety(law.uses_dampers)
        if self.a_max is not None and self.limits == "none":
            raise SettingError("a_max", self.a_max, "None with limits='none' (or limits='urdf')")
        self._check_derived()
        law.check_settings(self, self.raw_weights())

    def _check_scenario(self, given_scenario: bool) -> None:
        """A registered scenario and its overrides (any name for a given `Scenario`)."""
        if not given_scenario:
            check_scenario_name(self.scenario)
            check_overrides(self.scenario, self.scenario_overrides)
        elif not isinstance(self.scenario, str):
            raise SettingError("scenario", self.scenario, "a scenario name")

    def _check_timing(self) -> None:
        """preview_s a multiple of h_s; duration_s at least one step; with the dynamic
        plant, a whole number of servo steps per control period."""
        h_s, preview_s = self.h_s, self.preview_s
        ratio = preview_s / h_s
        if not np.isfinite(ratio):
            raise SettingError("h_s", h_s, f"preview_s / h_s finite (preview_s = {preview_s} s)")
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            raise SettingError("preview_s", preview_s, f"a multiple of h_s = {h_s} s")
        if self.duration_s is not None:
            check_steps(self.duration_s, h_s)
        if self.plant in ("dynamic", "mujoco"):
            servo_steps(h_s, self.servo_rate_hz)
        if self.plant == "mujoco":
            require_mujoco()

    def _check_derived(self) -> None:
        """Refuse settings whose derived quantities overflow: the preview horizon
        p t~, the predictors' coefficients ~ (p t~ / h)^2, the gains times h_s."""
        p, t, h = self.n_preview, np.float64(self.preview_s), np.float64(self.h_s)
        with np.errstate(over="ignore", invalid="ignore"):
            derived = [
                ("preview_s", "n_preview * preview_s (the preview horizon)", p * t),
                (
                    "preview_s",
                    "(n_preview * preview_s / h_s)^2 (predictor terms)",
                    (p * t / h) ** 2,
                ),
                (
                    "noise_std",
                    "noise_std * (n_preview * preview_s / h_s)^2",
                    self.noise_std * (p * t / h) ** 2,
                ),
                ("K_p", "K_p * h_s", self.K_p * h),
                ("K_R", "K_R * h_s", (self.K_R or 0.0) * h),
                ("gradient_gain", "gradient_gain * h_s", self.gradient_gain * h),
            ]
            if self.K_v is not None:
                derived.append(("K_v", "K_v * n_preview * preview_s", self.K_v * p * t))
        for name, what, value in derived:
            if not np.isfinite(value):
                raise SettingError(name, getattr(self, name), f"settings whose {what} is finite")

    def _check_safety(self, law_uses_dampers: bool) -> None:
        """d_safe, d_influence and damper_gain (`check_dampers`; with the safety layer or a
        law with dampers, also against h_s)."""
        h_s = self.h_s if (self.safety or law_uses_dampers) else None
        ds, di, xi = check_dampers(self.d_safe, self.d_influence, self.damper_gain, h_s)
        for name, v in (("d_safe", ds), ("d_influence", di), ("damper_gain", xi)):
            object.__setattr__(self, name, v)

    def _resolve_predictor(self) -> None:
        form = self.prediction_form
        if form is not None:
            if form not in FORM_PREDICTOR:
                raise SettingError("prediction_form", form, " | ".join(FORM_PREDICTOR))
            if self.predictor not in ("paper", FORM_PREDICTOR[form]):
                raise SettingError(
                    "prediction_form",
                    form,
                    f"None with predictor={self.predictor!r} (prediction_form={form!r} means "
                    f"predictor={FORM_PREDICTOR[form]!r})",
                )
            object.__setattr__(self, "predictor", FORM_PREDICTOR[form])
            object.__setattr__(self, "prediction_form", None)  # resolved: one key per run
        self.make_estimator()  # validates the predictor's name and options

    # ----- derived --------------------------------------------------------------------------
    def make_estimator(self) -> Estimator:
        """The estimator block of these settings (predictor, order, h_s, noise_std, options)."""
        cls = predictor_class(self.predictor)
        return cls(self.order, self.h_s, self.noise_std, **self.predictor_options)

    def raw_weights(self) -> np.ndarray:
        """The preview weights as given (uniform 1/p by default), before normalisation."""
        if self.weights is None:
            return np.full(self.n_preview, 1.0 / self.n_preview)
        return np.asarray(self.weights, float)

    def seed_streams(self) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
        """The run's two random streams of `seed`, (sensor noise, GA): independent, so the
        noise is the same for every controller with the same seed."""
        noise, ga = np.random.SeedSequence(self.seed).spawn(2)
        return noise, ga

    def preview_offsets(self) -> np.ndarray:
        """i t~ for i = 1..p [s]."""
        return np.arange(1, self.n_preview + 1) * self.preview_s

    # ----- serialisation --------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Every field, JSON-safe (lists for tuples, a dict for the GA options)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, GAOptions):
                v = v.to_dict()
            elif isinstance(v, tuple):
                v = list(v)
            elif isinstance(v, dict):
                v = dict(v)
            out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SimSettings:
        """The settings of `to_dict` (or of a run file's `settings`); unknown keys rejected."""
        if not isinstance(d, dict):
            raise SettingError("settings", type(d).__name__, "a dict of SimSettings fields")
        unknown = set(d) - set(cls.field_names())
        if unknown:
            raise SettingError("setting", sorted(unknown)[0], ", ".join(cls.field_names()))
        return cls(**d)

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


def check_steps(duration_s: float, h_s: float) -> int:
    """The number of RK4 steps of `duration_s`, at least one (else SettingError)."""
    ratio = duration_s / h_s
    if not np.isfinite(ratio):
        raise SettingError("duration_s", duration_s, f"duration_s / h_s finite (h_s = {h_s} s)")
    n_steps = int(round(ratio))
    if n_steps < 1:
        raise SettingError("duration_s", duration_s, f">= h_s = {h_s} s (at least one step)")
    return n_steps


def _check_mask(mask: object) -> tuple[float, ...] | str | None:
    if mask is None:
        return None
    if isinstance(mask, str):
        if mask == "auto":
            return mask
        raise SettingError("mask", mask, "(n,): 0 or 1 per joint, or 'auto'")
    return tuple(float(x) for x in check_mask(mask, "(n,): 0 or 1 per joint, or 'auto'"))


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


def require_mujoco() -> Any:
    """The `mujoco` module (the MuJoCo plant's optional extra), else a SettingError naming
    the extra: not installed, or older than `MUJOCO_MIN_VERSION`."""
    try:
        import mujoco
    except ImportError as exc:
        raise SettingError(
            "plant",
            "mujoco",
            f"an installed MuJoCo: {MUJOCO_EXTRA} (or pip install "
            f"'mujoco>={MUJOCO_MIN_VERSION[0]}.{MUJOCO_MIN_VERSION[1]}'); import failed: {exc}",
        ) from None
    version = tuple(int(p) for p in mujoco.__version__.split(".")[:2] if p.isdigit())
    if version < MUJOCO_MIN_VERSION:
        raise SettingError(
            "plant",
            "mujoco",
            f"MuJoCo >= {MUJOCO_MIN_VERSION[0]}.{MUJOCO_MIN_VERSION[1]} (installed: "
            f"{mujoco.__version__}): {MUJOCO_EXTRA}",
        )
    return mujoco


def servo_steps(h_s: float, servo_rate_hz: float) -> int:
    """Servo steps per control period (SettingError unless a whole number >= 1)."""
    rate = check_number("servo_rate_hz", servo_rate_hz, lo=0.0, lo_open=True)
    n = h_s * rate
    if abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 1:
        raise SettingError(
            "servo_rate_hz",
            servo_rate_hz,
            f"a whole number of servo steps per control period h_s = {h_s} s "
            f"(h_s x rate = {n:g}), e.g. {1.0 / h_s * max(1, round(n)):g}",
        )
    return int(round(n))
