"""Estimators (the paper's prediction block): one registry of predictor names, one class each.

`FiniteDifferencePredictor` and its registered forms ("paper": eqs 14/15; "exact":
Lagrange extrapolation) are the stateful blocks of the simulation; `Predictor` is the
stateless form of the same formulas (q(t), q(t-h), q(t-2h) -> q^).
"""

from .base import Estimator, predictor_class, predictor_names, register_predictor
from .finite_difference import (
    FORMS,
    ORDERS,
    FiniteDifferencePredictor,
    LagrangePredictor,
    PaperPredictor,
    Predictor,
    noise_gain,
    prediction_coefficients,
)

__all__ = [
    "FORMS",
    "ORDERS",
    "Estimator",
    "FiniteDifferencePredictor",
    "LagrangePredictor",
    "PaperPredictor",
    "Predictor",
    "noise_gain",
    "prediction_coefficients",
    "predictor_class",
    "predictor_names",
    "register_predictor",
]
