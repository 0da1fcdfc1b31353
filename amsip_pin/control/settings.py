"""`ControllerSettings`: what a `Controller` needs, in one frozen, validated, JSON-safe object.

The law and its gains, the estimator, the GA and the preview planner, the safety layer and
the joint limits: the slice of a run's settings (`ap.SimSettings`, `sim.settings`) that the
controller reads, and all that ``ap.Controller(scenario, settings=cs)`` takes beside the
scenario. Each block reads its own part: the law (`ControlLaw.from_settings`), the
estimator (`make_estimator`), the GA (`population`, `ga_options`, `ga_seed`). Defaults
that depend on other settings stay `None` and are resolved by the controller (in
`Controller.resolved`): `K_v` (the law's default), `weights` (uniform), `mask` (all joints).

`noise_std` is here as the estimator's assumed measurement noise (the predictors' noise
terms, the derived-overflow check); in a run it is also the sensor's noise. `seed` is here
as the GA's seed (the second of the two streams of ``SeedSequence(seed).spawn(2)``, so a
Controller draws the same GA as the run with the same seed).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from .._checks import MAX_PREVIEW_POINTS, check_int, check_number
from ..estimation import ORDERS, Estimator, predictor_class
from ..exceptions import SettingError
from ..planning.ga import GAOptions
from .base import check_mask, check_weights, law_class
from .dampers import check_dampers
from .limits import LIMIT_MODES
from .stability import FORM_PREDICTOR

#: GA options of the on-line (1-step) use, over `GAOptions`' defaults. Random immigrants
#: help the offline `solve` escape local peaks, but on-line they make the best individual jump
#: to distant self-motion branches that the null-space law cannot reach (measured on
#: `straight`: multi-preview mean AMSIP 0.0027 with 2 immigrants, 0.033 without).
ONLINE_GA_OPTIONS: dict[str, Any] = {"immigrants": 0}


def _online_ga() -> GAOptions:
    return GAOptions(**ONLINE_GA_OPTIONS)


def setting_field(default: Any = None, help: str = "", **kw: Any) -> Any:
    """A field with its metadata: `help` (the CLI's help text) and how `check_field`
    validates it (`kind` and its keywords; a field without `kind` is checked by a method of
    the settings class, as its rule involves other fields)."""
    if "default_factory" in kw:
        return field(default_factory=kw.pop("default_factory"), metadata={"help": help, **kw})
    return field(default=default, metadata={"help": help, **kw})


_f = setting_field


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
    raise TypeError(f"setting {name}: unknown kind {kind!r}")  # pragma: no cover


def check_fields(obj: Any) -> None:
    """Validate every field of the dataclass `obj` that has a `kind` (`check_field`), and
    store its canonical value."""
    for f in fields(obj):
        if "kind" in f.metadata:
            object.__setattr__(obj, f.name, check_field(f.name, getattr(obj, f.name), f.metadata))


@dataclass(frozen=True)
class ControllerSettings:
    """Everything a `Controller` reads (the control laws of the paper's eqs 7-15, its
    estimator, its GA, its safety layer and joint limits), validated at construction.

    Fields carry their units; `help` of each field's metadata is the CLI's help text, and
    the rest of the metadata is the field's check (`check_field`). Construct with keywords;
    `to_dict` / `from_dict` round-trip through JSON. `ap.SimSettings` has the same fields
    (and the run's: scenario, plant, duration); `SimSettings.controller_settings()` is
    its slice.
    """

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
    noise_std: float = _f(
        0.0, "joint-angle noise sigma the estimator assumes [rad]", kind="number", lo=0.0
    )
    seed: int = _f(0, "seed of the GA (its stream of the run's two)", kind="int", lo=0)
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
    posture_gain: float = _f(
        3.0,
        "null-space posture gain k_q [1/s] of the null-space laws: l + k_q (q_p - q) toward "
        "the scenario's posture target q_p (a problem's goal configuration); no effect "
        "without one; 0: off",
        kind="number",
        lo=0.0,
    )
    allow_unstable: bool = _f(False, "accept an unstable predictive K_v", kind="bool")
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

    def __post_init__(self) -> None:
        check_fields(self)
        law = law_class(self.controller)
        self._resolve_predictor()
        self._check_preview()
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

    def _check_preview(self) -> None:
        """preview_s a multiple of h_s."""
        h_s, preview_s = self.h_s, self.preview_s
        ratio = preview_s / h_s
        if not np.isfinite(ratio):
            raise SettingError("h_s", h_s, f"preview_s / h_s finite (preview_s = {preview_s} s)")
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            raise SettingError("preview_s", preview_s, f"a multiple of h_s = {h_s} s")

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

    def ga_seed(self) -> np.random.SeedSequence:
        """The GA's random stream of `seed`: the second of ``SeedSequence(seed).spawn(2)``
        (the first is a run's sensor noise, `SimSettings.seed_streams`)."""
        return np.random.SeedSequence(self.seed).spawn(2)[1]

    def preview_offsets(self) -> np.ndarray:
        """i t~ for i = 1..p [s]."""
        return np.arange(1, self.n_preview + 1) * self.preview_s

    # ----- serialisation --------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Every field, JSON-safe (lists for tuples, a dict for the GA options)."""
        return fields_dict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ControllerSettings:
        """The settings of `to_dict`; unknown keys rejected."""
        return cls(**known_fields(cls, d))

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Every setting's name, in field order."""
        return tuple(f.name for f in fields(cls))

    def replace(self, **changes: Any) -> ControllerSettings:
        """A copy with `changes` (validated again)."""
        return type(self)(**{**self.to_dict(), **known_fields(type(self), changes)})


def fields_dict(obj: Any) -> dict[str, Any]:
    """Every field of the settings dataclass `obj`, JSON-safe (lists for tuples, a dict for
    the GA options)."""
    out: dict[str, Any] = {}
    for f in fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, GAOptions):
            v = v.to_dict()
        elif isinstance(v, tuple):
            v = list(v)
        elif isinstance(v, dict):
            v = dict(v)
        out[f.name] = v
    return out


def known_fields(cls: Any, d: object) -> dict[str, Any]:
    """`d`, a dict of fields of the settings class `cls` (SettingError naming the first
    unknown key, or a `d` that is no dict)."""
    if not isinstance(d, dict):
        raise SettingError("settings", type(d).__name__, f"a dict of {cls.__name__} fields")
    names = cls.field_names()
    unknown = set(d) - set(names)
    if unknown:
        raise SettingError("setting", sorted(unknown)[0], ", ".join(names))
    return d


def _check_mask(mask: object) -> tuple[float, ...] | str | None:
    if mask is None:
        return None
    if isinstance(mask, str):
        if mask == "auto":
            return mask
        raise SettingError("mask", mask, "(n,): 0 or 1 per joint, or 'auto'")
    return tuple(float(x) for x in check_mask(mask, "(n,): 0 or 1 per joint, or 'auto'"))


__all__ = ["ONLINE_GA_OPTIONS", "ControllerSettings", "check_field", "setting_field"]
