"""Redundancy control: one class per law (`laws`), their common form and registry (`base`),
and the stability analysis of the predictive loop (`stability`)."""

from .base import (
    ControlLaw,
    HeldCommand,
    LawSettings,
    check_mask,
    check_weights,
    default_mask,
    joint_velocity,
    law_class,
    law_names,
    register_law,
)
from .laws import DEFAULT_K_V, AmsipGradient, MultiPreview, NoRedundancy, Predictive, amsip_gradient
from .stability import (
    RINGING_MAX,
    predictive_loop_poles,
    predictive_loop_radius,
    stable_gain,
    stable_gain_limit,
)

#: The registered controller names ("none", "multi-preview", "predictive", "gradient").
CONTROLLERS = law_names()
#: Controllers that need the 1-step GA's imaginary manipulators.
USES_GA = tuple(n for n in CONTROLLERS if law_class(n).uses_plan)

__all__ = [
    "CONTROLLERS",
    "DEFAULT_K_V",
    "RINGING_MAX",
    "USES_GA",
    "AmsipGradient",
    "ControlLaw",
    "HeldCommand",
    "LawSettings",
    "MultiPreview",
    "NoRedundancy",
    "Predictive",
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
    "stable_gain",
    "stable_gain_limit",
]
