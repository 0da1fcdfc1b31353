"""One per-period state: a period evaluates its measured configuration once per engine.

`Controller.step` makes one `Period`; the law's task term comes from the compiled chain (one
call, with its task part for the limits), the whole-body state from one Pinocchio pass that
the safety layer and a law with the same dampers share. The counts below are of calls whose
configuration is the period's q_meas (the end-of-step checks evaluate other configurations).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import amsip_pin as ap
from amsip_pin.kinematics.ik import HandKinematics

PIN_PASSES = ("computeJointJacobians", "forwardKinematics", "framesForwardKinematics",
              "computeFrameJacobian", "computeJointJacobian")  # fmt: skip


class Counter:
    """Calls of the two engines at one configuration."""

    def __init__(self, monkeypatch, q: np.ndarray):
        self.q, self.compiled, self.pinocchio = q, 0, 0
        real_jv, real_call = HandKinematics.joint_velocity, HandKinematics.__call__

        def joint_velocity(hand, q, *a, **kw):
            self.compiled += self._at(q)
            return real_jv(hand, q, *a, **kw)

        def call(hand, q):
            self.compiled += self._at(q)
            return real_call(hand, q)

        monkeypatch.setattr(HandKinematics, "joint_velocity", joint_velocity)
        monkeypatch.setattr(HandKinematics, "__call__", call)
        for name in PIN_PASSES:
            monkeypatch.setattr(pin, name, self._pin(getattr(pin, name)))

    def _at(self, q) -> bool:
        return bool(np.array_equal(np.asarray(q), self.q))

    def _pin(self, fn):
        def counted(model, data, q, *a, **kw):
            self.pinocchio += self._at(q)
            return fn(model, data, q, *a, **kw)

        return counted


CASES = [
    (law, safety)
    for law in ("none", "multi-preview", "predictive", "gradient", "park", "neo")
    for safety in (False, True)
]


@pytest.mark.parametrize(("controller", "safety"), CASES)
def test_a_period_evaluates_q_meas_once_per_engine(monkeypatch, controller, safety):
    sc = ap.scenario("random", robot="panda", seed=7)
    ctrl = ap.Controller(sc, controller=controller, safety=safety, population=16)
    ctrl.reset()
    h = ctrl.h
    ctrl.step(sc.q0, 0.0)
    q = sc.q0 + 0.001
    counter = Counter(monkeypatch, q)
    ctrl.step(q, h)
    uses_chain = controller != "neo"  # NEO's QP reads the whole-body state only
    assert counter.compiled == int(uses_chain)
    # Pinocchio: the whole-body state (safety, NEO), Park's hand Hessian (and the safety's
    # collision geometry beside it: its own pass)
    expected = int(safety or controller in ("neo", "park")) + int(safety and controller == "park")
    assert counter.pinocchio == expected


def test_neo_and_the_safety_layer_share_one_whole_body_state(monkeypatch):
    sc = ap.scenario("random", robot="panda", seed=7)
    ctrl = ap.Controller(sc, controller="neo", safety=True)
    assert ctrl.law.dampers.geometry_key == ctrl.safety.dampers.geometry_key
    ctrl.reset()
    ctrl.step(sc.q0, 0.0)
    measured = []
    real = type(ctrl.safety.dampers).measure

    def measure(self, q):
        measured.append(self)
        return real(self, q)

    monkeypatch.setattr(type(ctrl.safety.dampers), "measure", measure)
    ctrl.step(sc.q0 + 0.001, ctrl.h)
    assert len(measured) == 1
