"""Every input error raises an `ap.AmsipError` subclass whose message names the problem."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.avoidance.manipulability import elementary_symmetric
from amsip_pin.kinematics.robot import planar_urdf

URDF = Path(__file__).resolve().parent.parent / "urdf"


def test_missing_urdf(tmp_path):
    path = tmp_path / "nope.urdf"
    with pytest.raises(ap.RobotLoadError, match="not found") as exc:
        ap.load_robot(path, link_frames=["a"], hand_frame="b")
    assert str(path) in str(exc.value)


@pytest.mark.parametrize(
    "text, match",
    [
        ("this is not xml <", "not valid URDF"),
        ("<foo/>", "not valid URDF"),
        (
            '<robot name="r"><link name="a"/><joint name="j" type="revolute"><parent link="a"/>'
            '<child link="missing"/></joint></robot>',
            "not valid URDF",
        ),
        ('<robot name="r"><link name="a"/></robot>', "no movable joint"),
        ("", "not valid URDF"),
    ],
)
def test_invalid_urdf(tmp_path, text, match):
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(ap.RobotLoadError, match=match):
        ap.load_robot(path, link_frames=["a"], hand_frame="a")


def test_unsupported_joint(tmp_path):
    # continuous joints load (as revolute, tests/test_robot.py); a floating one is refused
    text = planar_urdf().replace('name="joint2" type="revolute"', 'name="joint2" type="floating"')
    path = tmp_path / "floating.urdf"
    path.write_text(text)
    with pytest.raises(ap.RobotLoadError, match="joint2.*1-DOF"):
        ap.load_robot(path, link_frames=["link1_tip"], hand_frame="hand")


def test_urdf_without_frames():
    with pytest.raises(ap.RobotLoadError, match="link_frames.*hand_frame.*elbow"):
        ap.load_robot(URDF / "pa10.urdf")


def test_unknown_frame_lists_valid_names(pa10):
    with pytest.raises(ap.UnknownFrameError) as exc:
        ap.load_robot("pa10", link_frames=["elbow", "wirst"])
    msg = str(exc.value)
    assert "'wirst'" in msg and "elbow" in msg and "hand" in msg and "shoulder" in msg
    assert exc.value.name == "wirst" and "wrist" in exc.value.valid
    with pytest.raises(ap.UnknownFrameError, match="'palm'.*valid frames:.*hand"):
        ap.load_robot("pa10", hand_frame="palm")
    with pytest.raises(ap.UnknownFrameError, match="valid frames"):
        pa10.frame_id("nowhere")
    with pytest.raises(ap.UnknownFrameError):
        ap.load_robot("pa10", link_frames=["elbow", 3])
    assert isinstance(exc.value, KeyError)  # also catchable as KeyError


def test_link_frames_must_be_a_list():
    with pytest.raises(ap.RobotLoadError, match="list of frame names.*'elbow'"):
        ap.load_robot("pa10", link_frames="elbow")
    with pytest.raises(ap.RobotLoadError, match="non-empty"):
        ap.load_robot(URDF / "pa10.urdf", link_frames=[], hand_frame="hand")


def test_bad_link_radii():
    with pytest.raises(ap.SettingError, match="link_radii"):
        ap.load_robot("pa10", link_radii=-0.1)
    with pytest.raises(ap.SettingError, match="link_radii.*2 radii"):
        ap.load_robot("pa10", link_radii=[0.1, 0.1, 0.1])


def test_bad_planar_lengths():
    with pytest.raises(ap.SettingError, match="link_lengths"):
        ap.load_robot("planar4", link_lengths=(0.2, -0.1, 0.3))
    with pytest.raises(ap.SettingError, match="link_lengths"):
        ap.load_robot("planar4", link_lengths=(0.2,))


def test_bad_task_axes():
    # (0, 3) is a task since the pose (x and the rotation about x); 6 is no axis, and a task
    # needs a linear axis, given first
    with pytest.raises(ap.SettingError, match="task_axes"):
        ap.load_robot("pa10", task_axes=(0, 6))
    with pytest.raises(ap.SettingError, match="task_axes"):
        ap.load_robot("pa10", task_axes=(3, 4, 5))
    with pytest.raises(ap.SettingError, match="task_axes"):
        ap.load_robot("pa10", task_axes=(3, 0))
    with pytest.raises(ap.SettingError, match="task_axes"):
        ap.load_robot("pa10", task_axes=(0, 0))


FUNCTIONS = [
    ap.amsi,
    ap.manipulability,
    ap.shape_indices,
    ap.avoidance_matrices,
    ap.avoidance_ellipsoids,
    lambda r, q: ap.amsip(r, q, ap.Scene()),
    lambda r, q: ap.link_distances(r, q, ap.Scene()),
    lambda r, q: r.kinematics(q),
    lambda r, q: r.hand_position(q),
]


@pytest.mark.parametrize("fn", FUNCTIONS)
@pytest.mark.parametrize("shape", [(6,), (8,), (2, 6), (7, 1), (2, 3, 7), ()])
def test_q_of_wrong_shape(pa10, fn, shape):
    with pytest.raises(ap.ShapeError) as exc:
        fn(pa10, np.zeros(shape))
    msg = str(exc.value)
    assert "(7,) or (P, 7)" in msg and str(shape) in msg  # expected and given
    assert exc.value.given == shape


def test_q_not_numbers(pa10):
    with pytest.raises(ap.ShapeError, match="numbers"):
        ap.amsi(pa10, ["a"] * 7)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("fn", FUNCTIONS)
def test_non_finite_q(pa10, fn, bad):
    q = np.zeros(7)
    q[3] = bad
    with pytest.raises(ap.NonFiniteError, match="NaN or inf"):
        fn(pa10, q)
    Q = np.zeros((3, 7))
    Q[2, 0] = bad
    with pytest.raises(ap.NonFiniteError, match="NaN or inf"):
        fn(pa10, Q)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: ap.Box(center=(0, 0, 0), size=(0.1, -0.2, 0.3)), "Box.size.*> 0"),
        (lambda: ap.Box(center=(0, 0, 0), size=(0.1, 0.0, 0.3)), "Box.size.*> 0"),
        (lambda: ap.Sphere(center=(0, 0, 0), radius=-0.1), "Sphere.radius.*> 0"),
        (lambda: ap.Sphere(center=(0, 0, 0), radius=np.nan), "Sphere.radius"),
        (lambda: ap.Capsule(a=(0, 0, 0), b=(0, 0, 1), radius=-0.01), "Capsule.radius.*>= 0"),
        (lambda: ap.Box(center=(0, 0, np.inf), size=(1, 1, 1)), "Box.center.*finite"),
        (lambda: ap.Box(center=(0, 0, 0), size=(1, 1, 1), rotation=2 * np.eye(3)), "rotation"),
        (
            lambda: ap.Box(center=(0, 0, 0), size=(1, 1, 1), rotation=np.diag([1.0, 1, -1])),
            "rotation",
        ),
        (lambda: ap.Scene([ap.Sphere((0, 0, 0), 0.1)], rho=0.0), "rho.*> 0"),
        (lambda: ap.Scene([ap.Sphere((0, 0, 0), 0.1)], rho=-1.0), "rho.*> 0"),
        (lambda: ap.Scene(["a box"]), "Box, Sphere, Capsule or Cylinder"),
    ],
)
def test_bad_scene_primitives(make, match):
    with pytest.raises(ap.SceneError, match=match):
        make()


@pytest.mark.parametrize(
    "make, what",
    [
        (lambda: ap.Box(center=(0, 0), size=(1, 1, 1)), "Box.center"),
        (lambda: ap.Box(center=(0, 0, 0), size=(1, 1, 1), rotation=np.eye(2)), "Box.rotation"),
        (lambda: ap.Sphere(center=(0, 0, 0, 0), radius=1.0), "Sphere.center"),
        (lambda: ap.Capsule(a=(0, 0, 0), b=(0, 1), radius=1.0), "Capsule.b"),
    ],
)
def test_bad_primitive_shapes(make, what):
    with pytest.raises(ap.ShapeError, match=f"{what} must have shape \\(3,?( 3)?\\)"):
        make()


def test_unknown_robot_lists_known():
    with pytest.raises(ap.UnknownRobotError) as exc:
        ap.load_robot("pa11")
    msg = str(exc.value)
    assert "'pa11'" in msg and all(n in msg for n in ("pa10", "planar4", "panda"))
    assert msg == exc.value.args[0]  # not quoted like a KeyError


def test_elementary_symmetric_order_out_of_range():
    with pytest.raises(ap.SettingError, match="p=4"):
        elementary_symmetric(np.eye(3), 4)


def test_every_exception_is_an_amsip_error():
    for name in ap.__all__:
        obj = getattr(ap, name)
        if isinstance(obj, type) and issubclass(obj, Exception):
            assert issubclass(obj, ap.AmsipError), name
