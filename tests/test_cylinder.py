"""Cylinder: the primitive, its validation, its place in a Scene and the public API."""

from __future__ import annotations

import numpy as np
import pytest

import amsip_pin as ap


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def test_cylinder_fields_and_axis():
    R = _rot_x(np.pi / 2)  # local z -> world -y
    cyl = ap.Cylinder(center=(0.5, 0.1, 0.2), radius=0.05, height=0.4, rotation=R)
    assert cyl.center == (0.5, 0.1, 0.2)
    assert isinstance(cyl.radius, float) and isinstance(cyl.height, float)
    np.testing.assert_array_equal(cyl.R, R)
    np.testing.assert_array_equal(ap.Cylinder((0, 0, 0), 0.1, 0.2).R, np.eye(3))
    # the axis capsule: center -+ (height / 2) times the world axis R[:, 2] = (0, -1, 0)
    cap = cyl.axis_capsule
    np.testing.assert_allclose(cap.a, (0.5, 0.3, 0.2), atol=1e-15)
    np.testing.assert_allclose(cap.b, (0.5, -0.1, 0.2), atol=1e-15)
    assert cap.radius == 0.05
    # frozen and hashable (scenes are cached by value)
    with pytest.raises(AttributeError):
        cyl.radius = 1.0  # type: ignore[misc]
    assert hash(cyl) == hash(ap.Cylinder((0.5, 0.1, 0.2), 0.05, 0.4, R))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(center=(0, 0), radius=0.1, height=0.2), r"\(3,\)"),
        (dict(center=(0, 0, np.nan), radius=0.1, height=0.2), "finite"),
        (dict(center=(0, 0, 0), radius=0.0, height=0.2), "radius.*> 0"),
        (dict(center=(0, 0, 0), radius=-0.1, height=0.2), "radius.*> 0"),
        (dict(center=(0, 0, 0), radius=0.1, height=0.0), "height.*> 0"),
        (dict(center=(0, 0, 0), radius=0.1, height=np.inf), "height.*> 0"),
        (dict(center=(0, 0, 0), radius=0.1, height=(0.2, 0.3)), "height.*one number"),
        (dict(center=(0, 0, 0), radius="a", height=0.2), "real numbers"),
        (dict(center=(0, 0, 0), radius=0.1, height=0.2, rotation=np.eye(2)), r"\(3, 3\)"),
        (
            dict(center=(0, 0, 0), radius=0.1, height=0.2, rotation=np.diag([1.0, 1, -1])),
            "Cylinder.rotation must be a rotation",
        ),
        (
            dict(center=(0, 0, 0), radius=0.1, height=0.2, rotation=2 * np.eye(3)),
            "Cylinder.rotation must be a rotation",
        ),
    ],
)
def test_bad_cylinder(kwargs, match):
    with pytest.raises((ap.SceneError, ap.ShapeError), match=match):
        ap.Cylinder(**kwargs)


def test_scene_accepts_cylinders_and_lists_the_kind():
    cyl = ap.Cylinder((0.5, 0, 0.2), 0.1, 0.3)
    scene = ap.Scene([cyl, ap.Sphere((0, 0, 1), 0.1)])
    assert scene.target is cyl
    with pytest.raises(ap.SceneError, match="list of primitives"):
        ap.Scene(cyl)  # type: ignore[arg-type]
    with pytest.raises(ap.SceneError, match="Box, Sphere, Capsule or Cylinder"):
        ap.Scene([cyl, "a cylinder"])  # type: ignore[list-item]
    with pytest.raises(ap.SceneError, match="Box, Sphere, Capsule or Cylinder"):
        ap.Scene(3)  # type: ignore[arg-type]


def test_cylinder_is_exported():
    assert "Cylinder" in ap.__all__
    from amsip_pin import avoidance

    assert "Cylinder" in avoidance.__all__ and avoidance.Cylinder is ap.Cylinder
