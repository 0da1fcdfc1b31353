"""Least-squares (Savitzky-Golay) prediction: the polynomial of the prediction order fitted
to the last W measurements, extrapolated to each preview time.

With the fitted polynomial's value and derivatives at the newest sample (Savitzky-Golay
coefficients, scipy), q^(t + dt) = p(0) + dt p'(0) + dt^2 p''(0) / 2 is exact for the
polynomial, so the predictor is exact for motion of its order and averages white noise over
the window: its noise gain falls roughly as W^(-1/2) (value) and (dt / (W h))^order W^(-1/2)
(extrapolation), while a motion of higher order than the fit gives a bias that grows with W.

Default window W: 20 samples for order 1, 60 for order 2 (0.6 s and 1.8 s at h = 0.03 s).
At t~ = 0.3 s, h = 0.03 s, p = 3 their noise gains at the first preview point are 0.79 and
0.69 (below 1, where eqs 14/15 have 14.9 and 135). Measured on `straight` at sigma =
0.03 rad with the predictive law (3 seeds): order 1 with W = 10 / 20 / 40 predicts the
true future within 0.055 / 0.042 / 0.049 rad at K_v = 2 /s (the no-motion guess: 0.058); a
longer window lags the motion, a shorter one passes noise. Order 2 needs the longer window
to bring its gain below 1 (W = 40: 1.07); its loop is stable only up to K_v = 1.60 /s.
"""

from __future__ import annotations

from math import factorial
from typing import Any

import numpy as np

from .._checks import check_number
from ..exceptions import SettingError
from .base import register_predictor
from .finite_difference import FIRPredictor

#: Default window W [samples] of each order.
LSQ_WINDOW = {1: 20, 2: 60}


@register_predictor("lsq")
class LeastSquaresPredictor(FIRPredictor):
    """Least-squares polynomial of the order over the last `window` samples (module
    docstring). Options: window (samples, >= order + 1; default 20 for order 1, 60 for
    order 2)."""

    OPTIONS = {"window": None}

    def __init__(self, order: int, h_s: float, noise_std: float = 0.0, **options: Any):
        super().__init__(order, h_s, noise_std, **options)
        w = self.options["window"]
        w = LSQ_WINDOW[self.order] if w is None else w
        if isinstance(w, bool) or not isinstance(w, int | np.integer) or w < self.order + 1:
            raise SettingError("window", w, f"an integer >= order + 1 = {self.order + 1}")
        self.options["window"] = int(check_number("window", w, lo=self.order + 1, integer=True))

    @property
    def window(self) -> int:
        return int(self.options["window"])

    def _coefficients(self, a: np.ndarray) -> np.ndarray:
        from scipy.signal import savgol_coeffs

        W = self.window
        # derivative m [per step^m] at the newest sample, on a window in time order
        # (oldest first); reversed to the newest-first order of the history
        d = np.stack([savgol_coeffs(W, self.order, deriv=m, pos=W - 1, use="dot")[::-1]
                      for m in range(self.order + 1)])  # fmt: skip
        taylor = np.stack([a**m / factorial(m) for m in range(self.order + 1)], axis=-1)
        return taylor @ d
