"""An independent judge of whole-body distances for the tests: the URDF read by yourdfpy (its
forward kinematics, its <collision> elements; meshes loaded by trimesh as coal triangle meshes,
not hulls), the SRDF read here, the distances by coal. It shares no code with amsip_pin's
collision model (no Pinocchio GeometryModel, no hulls, no bounding volumes)."""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET
from pathlib import Path

import coal
import numpy as np
import trimesh
import yourdfpy


def _mesh(path: str, scale) -> coal.BVHModelOBBRSS:
    m = trimesh.load(path, force="mesh")
    v = np.asarray(m.vertices, float) * (1.0 if scale is None else np.asarray(scale, float))
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(m.faces), len(v))
    bvh.addVertices(v)
    bvh.addTriangles(np.asarray(m.faces, dtype=np.int64))
    bvh.endModel()
    return bvh


class Judge:
    """Whole-body distances of a URDF with coal (meshes as meshes: exact, unsigned).

    Args:
        urdf: The URDF file.
        joints: The names of the joints q drives, in order (others held at 0).
        package_root: The folder that ``package://`` paths are relative to.
        srdf: An SRDF whose <disable_collisions> pairs are not self pairs.
    """

    def __init__(self, urdf, joints, package_root=None, srdf=None):
        self.urdf = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=False)
        self.joints = list(joints)
        self.shapes = []  # (link, origin 4x4, coal shape)
        for link in self.urdf.robot.links:
            for col in link.collisions:
                g = col.geometry
                if g.box is not None:
                    shape = coal.Box(*g.box.size)
                elif g.cylinder is not None:
                    shape = coal.Cylinder(g.cylinder.radius, g.cylinder.length)
                elif g.sphere is not None:
                    shape = coal.Sphere(g.sphere.radius)
                else:
                    name = g.mesh.filename.replace("package://", f"{package_root}/")
                    shape = _mesh(name, g.mesh.scale)
                origin = np.eye(4) if col.origin is None else np.asarray(col.origin)
                self.shapes.append((link.name, origin, shape))
        parent = {j.child: j.parent for j in self.urdf.robot.joints}
        adjacent = {frozenset((c, p)) for c, p in parent.items()}
        off = set()
        if srdf is not None:
            for el in ET.parse(srdf).getroot().iter("disable_collisions"):
                off.add(frozenset((el.get("link1"), el.get("link2"))))
        self.self_pairs = [
            (i, j)
            for i, j in itertools.combinations(range(len(self.shapes)), 2)
            if self.shapes[i][0] != self.shapes[j][0]
            and frozenset((self.shapes[i][0], self.shapes[j][0])) not in adjacent | off
        ]

    def transforms(self, q) -> list[coal.Transform3s]:
        cfg = {j: 0.0 for j in self.urdf.actuated_joint_names}
        cfg.update(zip(self.joints, np.asarray(q, float), strict=True))
        self.urdf.update_cfg(cfg)
        base = self.urdf.base_link
        out = []
        for link, origin, _ in self.shapes:
            M = self.urdf.get_transform(link, base) @ origin
            out.append(coal.Transform3s(M[:3, :3], M[:3, 3]))
        return out

    @staticmethod
    def _distance(s1, T1, s2, T2) -> float:
        req, res = coal.DistanceRequest(), coal.DistanceResult()
        d = coal.distance(s1, T1, s2, T2, req, res)
        if d <= 0.0:  # a mesh's distance stops at 0: report the contact as 0
            return 0.0
        return float(d)

    def obstacle_distance(self, q, obstacles) -> float:
        """Smallest distance of the robot to `obstacles` [(coal shape, 4x4 placement)] [m]."""
        T = self.transforms(q)
        best = np.inf
        for (_, _, s), Ts in zip(self.shapes, T, strict=True):
            for shape, M in obstacles:
                To = coal.Transform3s(M[:3, :3], M[:3, 3])
                best = min(best, self._distance(s, Ts, shape, To))
        return best

    def self_distance(self, q) -> float:
        """Smallest distance between the self pairs [m] (0: contact)."""
        T = self.transforms(q)
        return min(
            self._distance(self.shapes[i][2], T[i], self.shapes[j][2], T[j])
            for i, j in self.self_pairs
        )


def scene_obstacles(scene) -> list:
    """The primitives of an `ap.Scene` as (coal shape, 4x4 placement), built here."""
    import amsip_pin as ap

    out = []
    for p in scene.primitives:
        M = np.eye(4)
        if isinstance(p, ap.Sphere):
            M[:3, 3] = p.center
            out.append((coal.Sphere(p.radius), M))
        elif isinstance(p, ap.Box):
            M[:3, :3], M[:3, 3] = p.R, p.center
            out.append((coal.Box(*p.size), M))
        elif isinstance(p, ap.Cylinder):  # coal's axis: the local z, as the Cylinder's
            M[:3, :3], M[:3, 3] = p.R, p.center
            out.append((coal.Cylinder(p.radius, p.height), M))
        else:
            a, b = np.asarray(p.a), np.asarray(p.b)
            L = float(np.linalg.norm(b - a))
            z = (b - a) / L if L > 0 else np.array([0.0, 0.0, 1.0])
            x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
            x /= np.linalg.norm(x)
            M[:3, :3] = np.column_stack([x, np.cross(z, x), z])
            M[:3, 3] = 0.5 * (a + b)
            out.append((coal.Capsule(p.radius, L), M))
    return out


def robot_judge(name: str) -> Judge:
    """The judge of a named robot ("pa10" or "panda", fingers at 0)."""
    from amsip_pin.kinematics.robot import URDF_DIR, example_robot_data_dir

    if name == "pa10":
        return Judge(
            URDF_DIR / "pa10.urdf",
            ["S1", "S2", "S3", "E1", "E2", "W1", "W2"],
            srdf=URDF_DIR / "pa10.srdf",
        )
    robots = example_robot_data_dir()
    return Judge(
        robots / "panda_description" / "urdf" / "panda.urdf",
        [f"panda_joint{i}" for i in range(1, 8)],
        package_root=Path(robots).parent.parent,
        srdf=robots / "panda_description" / "srdf" / "panda.srdf",
    )
