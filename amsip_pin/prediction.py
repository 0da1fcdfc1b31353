"""Former home of the predictors; they live in `amsip_pin.estimation` now (kept as an alias
so that ``from amsip_pin.prediction import Predictor`` keeps working)."""

from .estimation.finite_difference import (
    FORMS,
    ORDERS,
    Predictor,
    noise_gain,
    prediction_coefficients,
)

__all__ = ["FORMS", "ORDERS", "Predictor", "noise_gain", "prediction_coefficients"]
