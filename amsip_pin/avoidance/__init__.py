"""Avoidance manipulability, the paper's eqs (1)-(6) (`manipulability`: avoidance matrices,
shape indices, AMSI), the scene and its distances with AMSIP (`scene`), and the witness
points and normals of link-obstacle pairs (`witness`)."""

from .manipulability import (
    amsi,
    avoidance_ellipsoids,
    avoidance_matrices,
    manipulability,
    shape_indices,
)
from .scene import Box, Capsule, Scene, Sphere, amsip, link_distances

__all__ = [
    "Box",
    "Capsule",
    "Scene",
    "Sphere",
    "amsi",
    "amsip",
    "avoidance_ellipsoids",
    "avoidance_matrices",
    "link_distances",
    "manipulability",
    "shape_indices",
]
