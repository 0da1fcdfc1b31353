"""The estimator block of the paper's Fig. 3: what the controller knows of the future.

An estimator is updated with each measurement q_meas(t_k) and the command of the period
that led to it (the joint velocity q'_d the law sent, or None at the first step), and is
asked for the configurations it expects at offsets t_k + dt. One registry maps the names
of the `predictor` setting to the classes.

For analysis every estimator also describes one joint as a linear system (`LinearModel`;
an adaptive filter by its steady state): with the post-update state s_k,

    s_k = A s_{k-1} + B_y y_k + B_u u_{k-1},     q^(t_k + dt_i) = C_i s_k,

y the measured angle and u the commanded joint velocity. From it come the analytic noise
gain (`noise_gain`) and the poles of the closed predictive loop (`control.stability`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, ClassVar, NamedTuple

import numpy as np

from .._checks import check_number
from .._registry import Registry
from ..exceptions import SettingError

ORDERS = (1, 2)

#: Rows kept per estimator by `Estimator.per_offsets` (one entry per distinct preview offsets
#: asked for; a controller asks for the same ones every period).
OFFSETS_CACHE_SIZE = 16


class LinearModel(NamedTuple):
    """One joint of an estimator as a linear system (module docstring); state dimension m."""

    A: np.ndarray  # (m, m)
    B_y: np.ndarray  # (m,) measurement input
    B_u: np.ndarray  # (m,) command input
    C: np.ndarray  # (p, m) prediction at each offset


class Estimator(ABC):
    """Base of the estimators: `update` with each measurement, then `predict` at offsets."""

    #: Name in the registry (the `predictor` setting).
    name: ClassVar[str] = ""
    #: The estimator's options (`predictor_options`) and their defaults.
    OPTIONS: ClassVar[dict[str, Any]] = {}

    def __init__(self, order: int, h_s: float, noise_std: float = 0.0, **options: Any) -> None:
        """Every registered estimator is built as `cls(order, h_s, noise_std, **options)`.

        Args:
            order: Prediction order, 1 or 2 (the `order` setting).
            h_s: Sampling step h [s] (> 0).
            noise_std: The measurement noise sigma [rad] of the run (>= 0).
            **options: The estimator's own options (`OPTIONS`).
        """
        if order not in ORDERS or isinstance(order, bool):
            raise SettingError("order", order, "1 or 2")
        self.order = int(order)
        self.h_s = check_number("h_s", h_s, lo=0.0, lo_open=True)
        self.noise_std = check_number("noise_std", noise_std, lo=0.0)
        unknown = set(options) - set(self.OPTIONS)
        if unknown:
            allowed = ", ".join(sorted(self.OPTIONS)) or "none"
            raise SettingError(
                "predictor_options", sorted(unknown)[0], f"the options of {self.name!r}: {allowed}"
            )
        self.options: dict[str, Any] = {**self.OPTIONS, **options}
        self._by_offsets: dict[tuple[float, ...], np.ndarray] = {}

    def per_offsets(
        self, offsets_s: np.ndarray, build: Callable[[tuple[float, ...]], np.ndarray]
    ) -> np.ndarray:
        """`build(offsets)` (the offsets [s] as a tuple of floats): rows that depend on the
        offsets only, built once per offsets and kept read-only, for at most
        `OFFSETS_CACHE_SIZE` offsets (all dropped beyond: offsets that keep changing)."""
        key = tuple(np.asarray(offsets_s, dtype=float).tolist())
        cache = self._by_offsets
        if key not in cache:
            if len(cache) >= OFFSETS_CACHE_SIZE:
                cache.clear()
            rows = build(key)
            rows.setflags(write=False)
            cache[key] = rows
        return cache[key]

    @abstractmethod
    def linear_model(self, offsets_s: np.ndarray) -> LinearModel:
        """One joint as a linear system, predicting at `offsets_s` (p,) [s]."""

    def fir(self, offsets_s: np.ndarray) -> np.ndarray | None:
        """Coefficients (p, W) on q(t), q(t-h), ... for a finite-impulse-response predictor;
        None for a recursive filter."""
        return None

    def analysis_key(self, offsets_s: np.ndarray) -> tuple:
        """A hashable description of the linear model (caches of the loop analysis)."""
        opts = tuple(sorted((k, repr(v)) for k, v in self.options.items()))
        return (self.name, self.order, self.h_s, self.noise_std, opts,
                tuple(float(x) for x in offsets_s))  # fmt: skip

    @abstractmethod
    def update(self, q_meas: np.ndarray, command: np.ndarray | None = None) -> None:
        """Take the measurement q_meas(t_k) (n,) [rad] and the last command (n,) [rad/s]."""

    @abstractmethod
    def predict(self, offsets_s: np.ndarray) -> np.ndarray:
        """q^(t_k + dt) for each offset dt [s] of `offsets_s` (p,): shape (p, n) [rad]."""

    def noise_gain(self, offsets_s: np.ndarray) -> np.ndarray:
        """Analytic std(q^) / sigma for white measurement noise, one per offset: (p,).

        The stationary response of the linear model to unit white noise on y (the command
        taken as known and noise-free): P = A P A^T + B_y B_y^T, gain_i = sqrt(C_i P C_i^T).
        """
        from scipy.linalg import solve_discrete_lyapunov

        A, B_y, _, C = self.linear_model(offsets_s)
        P = solve_discrete_lyapunov(A, np.outer(B_y, B_y))
        return np.sqrt(np.clip(np.einsum("pi,ij,pj->p", C, P, C), 0.0, None))

    @abstractmethod
    def reset(self) -> None:
        """Forget every measurement."""


#: The predictors by name (the `predictor` setting).
PREDICTORS: Registry[type[Estimator]] = Registry("predictor")


def register_predictor(name: str) -> Callable[[type[Estimator]], type[Estimator]]:
    """Class decorator: make an `Estimator` available under `name`."""

    def add(cls: type[Estimator]) -> type[Estimator]:
        cls.name = name
        return PREDICTORS.add(name, cls)

    return add


def predictor_names() -> tuple[str, ...]:
    """Every registered predictor name, in registration order."""
    return PREDICTORS.names()


def predictor_class(name: str) -> type[Estimator]:
    """The estimator class registered under `name` (SettingError listing the names)."""
    return PREDICTORS[name]
