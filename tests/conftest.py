"""Shared fixtures of the core tests: the three robots, seeded generators, regular configurations.

Everything is offline and seeded. Robots are session-scoped (a `Robot` is immutable).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import amsip_pin as ap

REPO = Path(__file__).resolve().parent.parent
URDF = REPO / "urdf"


@pytest.fixture(scope="session")
def pa10() -> ap.Robot:
    return ap.load_robot("pa10")


@pytest.fixture(scope="session")
def planar4() -> ap.Robot:
    return ap.load_robot("planar4")


@pytest.fixture(scope="session")
def panda() -> ap.Robot:
    return ap.load_robot("panda")


@pytest.fixture(scope="session")
def robots(pa10, planar4, panda) -> dict[str, ap.Robot]:
    return {"pa10": pa10, "planar4": planar4, "panda": panda}


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240611)


def regular_configurations(
    robot: ap.Robot,
    rng: np.random.Generator,
    count: int,
    min_sv: float = 1e-2,
    margin: float = 0.05,
) -> np.ndarray:
    """`count` random configurations within the limits (shrunk by `margin` [rad]) whose hand
    Jacobian has smallest singular value >= `min_sv` (away from singularities).

    The singular values are computed here with numpy from pinocchio's frame Jacobian, not with
    the package's kinematics.
    """
    import pinocchio as pin

    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(robot.hand_frame)
    out = []
    while len(out) < count:
        q = rng.uniform(model.lowerPositionLimit + margin, model.upperPositionLimit - margin)
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        J = J[list(robot.task_axes)]
        if np.linalg.svd(J, compute_uv=False)[-1] >= min_sv:
            out.append(q)
    return np.array(out)


@pytest.fixture
def regular_q():
    """regular_q(robot, rng, count) -> (count, n) configurations away from singularities."""
    return regular_configurations
