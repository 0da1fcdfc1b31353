"""Kinematics: the robot model (`robot`: Pinocchio model, link points, hand, generic ranks,
`load_robot`), the rank rule and task axes (`ranks`), URDF loading (`urdf`), the robots known
by name (`known`), the URDF and a scene as a MuJoCo model (`mujoco_model`, for the MuJoCo
plant and the laws on MuJoCo's kinematics), inverse kinematics (`ik`), the kinematic Hessian
(`hessian`), the damped pseudo-inverse (`linalg`) and the bridge from a `Robot` to the
compiled kernel (`_compiled`)."""

from .robot import Kinematics, LinkSegment, Robot, check_robot, load_robot

__all__ = ["Kinematics", "LinkSegment", "Robot", "check_robot", "load_robot"]
