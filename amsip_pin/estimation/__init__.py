"""Estimators (the paper's prediction block): one registry of predictor names, one class each.

The registered predictors (the `predictor` setting): "paper" (eqs 14/15 as printed),
"lagrange" (exact polynomial extrapolation), "lsq" (least squares over a window), "kalman"
(per-joint Kalman filter), "model" (filtered angle + integrated command). `Predictor` is
the stateless form of the paper's formulas (q(t), q(t-h), q(t-2h) -> q^).
"""

from .base import (
    ORDERS,
    Estimator,
    LinearModel,
    predictor_class,
    predictor_names,
    register_predictor,
)
from .finite_difference import (
    FORMS,
    FiniteDifferencePredictor,
    FIRPredictor,
    LagrangePredictor,
    PaperPredictor,
    Predictor,
    noise_gain,
    prediction_coefficients,
)
from .kalman import KalmanPredictor
from .lsq import LeastSquaresPredictor
from .model import CommandModelPredictor

__all__ = [
    "FORMS",
    "ORDERS",
    "CommandModelPredictor",
    "Estimator",
    "FIRPredictor",
    "FiniteDifferencePredictor",
    "KalmanPredictor",
    "LeastSquaresPredictor",
    "LinearModel",
    "LagrangePredictor",
    "PaperPredictor",
    "Predictor",
    "noise_gain",
    "prediction_coefficients",
    "predictor_class",
    "predictor_names",
    "register_predictor",
]
