"""Redundancy control: one class per law (`laws`, the baselines in `baselines`), their common
form, the period's command and their registry (`base`), one period's inputs (`period`), the
stability analysis of the predictive loop (`stability`) and the QP safety layer (`safety`),
the controller's settings (`settings`: `ControllerSettings`) and `Controller`, one control
period as a call (`controller`)."""

from .base import (
    ControlLaw,
    HeldCommand,
    NullSpaceLaw,
    check_mask,
    check_weights,
    default_mask,
    joint_velocity,
    law_class,
    law_names,
    register_law,
    resolve_mask,
)
from .baselines import (
    ManipulabilityGradient,
    MinkIK,
    Neo,
    PinkCapsules,
    PinkIK,
    VelocityLaw,
    require_mink,
    require_pink,
)
from .controller import Controller, RunSettings, StepInfo
from .dampers import Dampers
from .laws import DEFAULT_K_V, AmsipGradient, MultiPreview, NoRedundancy, Predictive, amsip_gradient
from .period import Period
from .safety import SafetyFilter, SafetyStats
from .settings import ControllerSettings
from .stability import (
    RINGING_MAX,
    predictive_loop_poles,
    predictive_loop_radius,
    stable_gain,
    stable_gain_limit,
)

#: The registered controller names ("none", "multi-preview", "predictive", "gradient", "park",
#: "neo", "pink", "pink-capsules", "mink").
CONTROLLERS = law_names()
#: Controllers that need the 1-step GA's imaginary manipulators.
USES_GA = tuple(n for n in CONTROLLERS if law_class(n).uses_plan)

__all__ = [
    "Controller",
    "ControllerSettings",
    "RunSettings",
    "StepInfo",
    "CONTROLLERS",
    "DEFAULT_K_V",
    "RINGING_MAX",
    "USES_GA",
    "AmsipGradient",
    "ControlLaw",
    "Dampers",
    "HeldCommand",
    "ManipulabilityGradient",
    "MinkIK",
    "MultiPreview",
    "Neo",
    "NoRedundancy",
    "NullSpaceLaw",
    "Period",
    "PinkCapsules",
    "PinkIK",
    "Predictive",
    "SafetyFilter",
    "SafetyStats",
    "VelocityLaw",
    "amsip_gradient",
    "check_mask",
    "check_weights",
    "default_mask",
    "joint_velocity",
    "law_class",
    "law_names",
    "predictive_loop_poles",
    "predictive_loop_radius",
    "register_law",
    "require_mink",
    "require_pink",
    "resolve_mask",
    "stable_gain",
    "stable_gain_limit",
]
