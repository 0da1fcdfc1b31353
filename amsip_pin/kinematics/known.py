"""The robots `load_robot` knows by name: one `KnownRobot` record each, in `KNOWN`.

A record says how the robot's model is built (`source`), its default link points with their
link segments, its hand frame and its task axes. `load_robot` applies what the user gives
over these defaults, exactly as for a URDF file. A new named robot is one more record.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pinocchio as pin

from .urdf import URDF_DIR, Source, build_model, example_robot_data_dir, planar_urdf

#: A default link point: (its frame, the frame its link segment starts at, the segment's
#: capsule radius [m]); the segment ends at the link point.
LinkPoint = tuple[str, str, float]


@dataclass(frozen=True)
class KnownRobot:
    """A robot `load_robot` loads by name.

    Attributes:
        name: The name given to `load_robot`.
        source: Builds the model: ``source(link_lengths)`` (the lengths are for the planar
            arm; the others ignore them).
        link_points: ``link_points(n)``, n the model's joints: the default link points.
        hand_frame: The default hand frame.
        task_axes: The default world axes of the task space.
        srdf: ``srdf()``: the default SRDF whose disabled pairs leave self-collision pairs
            out (`Robot.collision`), or None.
    """

    name: str
    source: Callable[[object], Source]
    link_points: Callable[[int], tuple[LinkPoint, ...]]
    hand_frame: str
    task_axes: tuple[int, ...]
    srdf: Callable[[], Path | None] = lambda: None


def _pa10_source(link_lengths: object) -> Source:
    path = URDF_DIR / "pa10.urdf"
    model, mimics = build_model(path)
    return Source(model, mimics, path, ())


def _planar_source(link_lengths: object) -> Source:
    if link_lengths is None:
        path = URDF_DIR / "planar4.urdf"
        model, mimics = build_model(path)
        return Source(model, mimics, path, ())
    return Source(pin.buildModelFromXML(planar_urdf(link_lengths)), {}, None, ())


#: The Panda's finger joints, locked at their neutral position (they are not part of q).
PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


def _panda_source(link_lengths: object) -> Source:
    robots = example_robot_data_dir()
    path = robots / "panda_description" / "urdf" / "panda.urdf"
    full, mimics = build_model(path)
    fingers = [full.getJointId(j) for j in PANDA_FINGERS]
    model = pin.buildReducedModel(full, fingers, pin.neutral(full))
    return Source(model, mimics, path, (str(robots.parent.parent),))


KNOWN: dict[str, KnownRobot] = {
    r.name: r
    for r in (
        KnownRobot(
            name="pa10",
            source=_pa10_source,
            link_points=lambda n: (("elbow", "shoulder", 0.07), ("wrist", "elbow", 0.06)),
            hand_frame="hand",
            task_axes=(0, 1, 2),
            srdf=lambda: URDF_DIR / "pa10.srdf",
        ),
        KnownRobot(
            name="planar4",
            source=_planar_source,
            # the tip of every link but the last (the hand), its link as the segment
            link_points=lambda n: tuple((f"link{i}_tip", f"link{i}", 0.02) for i in range(1, n)),
            hand_frame="hand",
            task_axes=(0, 1),
        ),
        KnownRobot(
            name="panda",
            source=_panda_source,
            link_points=lambda n: (
                ("panda_link4", "panda_link2", 0.07),
                ("panda_link6", "panda_link4", 0.06),
            ),
            hand_frame="panda_link8",
            task_axes=(0, 1, 2),
            srdf=lambda: example_robot_data_dir() / "panda_description" / "srdf" / "panda.srdf",
        ),
    )
}
