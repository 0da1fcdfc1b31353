"""Avoidance manipulability, the paper's eqs (1)-(6) (`manipulability`: avoidance matrices,
shape indices, AMSI), the scene and its distances with AMSIP (`scene`), the witness
points and normals of link-obstacle pairs (`witness`), and the whole body's distances to the
scene and to itself from the robot's collision geometry (`body`)."""

from .body import body_clearance, self_clearance
from .manipulability import (
    amsi,
    avoidance_ellipsoids,
    avoidance_matrices,
    manipulability,
    shape_indices,
)
from .scene import Box, Capsule, Cylinder, Moving, Scene, Sphere, amsip, link_distances

__all__ = [
    "Box",
    "Capsule",
    "Cylinder",
    "Moving",
    "Scene",
    "Sphere",
    "amsi",
    "amsip",
    "avoidance_ellipsoids",
    "avoidance_matrices",
    "body_clearance",
    "link_distances",
    "manipulability",
    "self_clearance",
    "shape_indices",
]
