"""The estimator block of the paper's Fig. 3: what the controller knows of the future.

An estimator is updated with each measurement q_meas(t_k) and the command of the period
that led to it (the joint velocity q'_d the law sent, or None at the first step), and is
asked for the configurations it expects at offsets t_k + dt. One registry maps the names
of the settings (`prediction_form`) to the classes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import ClassVar

import numpy as np

from .._registry import Registry


class Estimator(ABC):
    """Base of the estimators: `update` with each measurement, then `predict` at offsets."""

    #: Name in the registry (the `prediction_form` setting).
    name: ClassVar[str] = ""

    def __init__(self, order: int, h_s: float) -> None:
        """The simulation builds every registered estimator as `cls(order, h_s)`: the
        prediction order (the `order` setting) and the sampling step h [s]."""
        self.order, self.h_s = order, h_s

    @abstractmethod
    def update(self, q_meas: np.ndarray, command: np.ndarray | None = None) -> None:
        """Take the measurement q_meas(t_k) (n,) [rad] and the last command (n,) [rad/s]."""

    @abstractmethod
    def predict(self, offsets_s: np.ndarray) -> np.ndarray:
        """q^(t_k + dt) for each offset dt [s] of `offsets_s` (p,): shape (p, n) [rad]."""

    @abstractmethod
    def noise_gain(self, offsets_s: np.ndarray) -> np.ndarray:
        """Analytic std(q^) / sigma for white measurement noise, one per offset: (p,)."""

    @abstractmethod
    def reset(self) -> None:
        """Forget every measurement."""


#: The predictors by name (the `prediction_form` setting).
PREDICTORS: Registry[type[Estimator]] = Registry("prediction_form")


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
