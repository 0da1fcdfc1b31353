"""Robot models for problem sets: a set's own model from its URDF and SRDF, and a model with
its locked joints (a gripper's fingers) held elsewhere than at 0.

**A set's own model** is `ap.load_robot` of the set's URDF with the link points, link
segments, hand frame and task axes of a named robot (`kinematics.known`), so that AMSI,
AMSIP and the hand task mean the same on both models. Loaded once per folder.

**Held joints.** example-robot-data's Panda ("panda") locks its fingers at 0, closed;
MotionBenchMaker's goals are grasps whose fingers stand 6.5 cm apart, so a closed hand
penetrates the grasped object at nearly every goal. `hold_joints` rebuilds a robot's model
from its URDF with the joints outside q held at given positions (clipped to their limits),
e.g. the Panda's fingers fully open (0.04 m each), the kinematics of q unchanged.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import SettingError
from ..kinematics.known import LinkPoint
from ..kinematics.robot import LinkSegment, Robot, check_robot, load_robot
from ..kinematics.urdf import build_model


@functools.lru_cache(maxsize=8)
def set_model(
    name: str,
    urdf: Path,
    srdf: Path | None,
    link_points: tuple[LinkPoint, ...],
    hand_frame: str,
    task_axes: tuple[int, ...],
    locked_joints: tuple[str, ...] = (),
) -> Robot:
    """The robot of `urdf` (and `srdf`) named `name`, with these link points (frame,
    segment start, radius [m]), hand frame, task axes and locked joints."""
    loaded = load_robot(
        urdf,
        link_frames=[frame for frame, _, _ in link_points],
        hand_frame=hand_frame,
        task_axes=task_axes,
        locked_joints=list(locked_joints) or None,
        srdf=srdf,
    )
    segments = tuple(LinkSegment(start, frame, radius) for frame, start, radius in link_points)
    return dataclasses.replace(loaded, name=name, segments=segments)


def hold_joints(robot: Robot, positions: Mapping[str, float], name: str | None = None) -> Robot:
    """`robot` with the URDF joints outside its q held at `positions` {joint: value} [rad
    or m] (clipped to their limits; the others outside q at 0, clipped, as `load_robot`
    locks them), named `name` (default: the robot's).

    Raises:
        SettingError: The robot has no URDF file, or a joint is not one of its URDF's joints
            outside q.
    """
    robot = check_robot(robot)
    if robot.urdf_path is None:
        raise SettingError("robot", robot.name, "a robot loaded from a URDF file")
    full, _ = build_model(Path(robot.urdf_path))
    in_q = {str(n) for n in robot.model.names[1:]}
    outside = [str(n) for n in full.names[1:] if str(n) not in in_q]
    for joint in positions:
        if joint not in outside:
            raise SettingError(
                "hold_joints joint", joint, "joints outside q: " + (", ".join(outside) or "none")
            )
    q0 = np.clip(np.zeros(full.nq), full.lowerPositionLimit, full.upperPositionLimit)
    for joint, value in positions.items():
        j = full.joints[full.getJointId(joint)]
        q0[j.idx_q] = np.clip(float(value), full.lowerPositionLimit[j.idx_q],
                              full.upperPositionLimit[j.idx_q])  # fmt: skip
    reduced = pin.buildReducedModel(full, [full.getJointId(j) for j in outside], q0)
    if [str(n) for n in reduced.names[1:]] != [str(n) for n in robot.model.names[1:]]:
        raise SettingError("robot", robot.name, "a robot whose q is its URDF's other joints")
    return dataclasses.replace(robot, model=reduced, name=name or robot.name)
