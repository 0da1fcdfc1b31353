"""The public interface: `from amsip_pin import *`, no stale `__all__`, the SPEC section 8 names."""

from __future__ import annotations

import numpy as np

import amsip_pin as ap


def test_star_import_and_all_is_not_stale():
    namespace: dict = {}
    exec("from amsip_pin import *", namespace)
    assert len(ap.__all__) == len(set(ap.__all__)), "duplicate names in __all__"
    for name in ap.__all__:
        assert hasattr(ap, name), f"__all__ lists {name!r}, which amsip_pin lacks"
        assert name in namespace, name


def test_core_names_of_spec_section_8_are_public():
    core = [
        "load_robot",
        "avoidance_matrices",
        "shape_indices",
        "amsi",
        "amsip",
        "Scene",
        "Box",
        "Sphere",
        "Capsule",
        "Cylinder",
        "manipulability",
        "AmsipError",
        "Robot",
    ]
    for name in core:
        assert name in ap.__all__, name
    # every exception class the package defines is exported
    from amsip_pin import exceptions

    for name, obj in vars(exceptions).items():
        if isinstance(obj, type) and issubclass(obj, ap.AmsipError):
            assert name in ap.__all__, name


def test_spec_section_8_usage():
    robot = ap.load_robot("pa10")
    assert robot.nq == 7 and robot.link_frames == ("elbow", "wrist") and robot.hand_frame == "hand"
    assert robot.lower.shape == robot.upper.shape == (7,)
    assert robot.model.nq == 7
    q = np.full(7, 0.3)
    Q = np.tile(q, (4, 1))
    k, m, n = robot.n_links, robot.m, robot.nq
    assert ap.avoidance_matrices(robot, q).shape == (k, m, n)
    assert ap.avoidance_matrices(robot, Q).shape == (4, k, m, n)
    assert ap.shape_indices(robot, q).shape == (k,)
    assert ap.shape_indices(robot, Q).shape == (4, k)
    assert isinstance(ap.amsi(robot, q), float) and ap.amsi(robot, Q).shape == (4,)
    scene = ap.Scene(
        [
            ap.Box(center=(0.6, 0, 0.2), size=(0.3, 0.4, 0.4)),
            ap.Sphere(center=(0.4, 0.3, 0.6), radius=0.1),
            ap.Capsule(a=(0.3, -0.4, 0), b=(0.3, -0.4, 0.8), radius=0.05),
        ],
        rho=0.10,
    )
    assert isinstance(ap.amsip(robot, q, scene), float) and ap.amsip(robot, Q, scene).shape == (4,)
    assert isinstance(ap.manipulability(robot, q), float)
    assert ap.manipulability(robot, Q).shape == (4,)
    assert issubclass(ap.SceneError, ap.AmsipError)
    assert isinstance(ap.__version__, str)
