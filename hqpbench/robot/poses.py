"""World poses of collision shapes and frames, as a run folder records them at every step.

A shape or frame is fixed on a link at a local pose; its world pose is the link's pose (from
the model's last update) composed with it: ``p = p_link + R_link p_local``, ``quat = quat_link
* quat_local``. Poses are (x, y, z, qx, qy, qz, qw), PyBullet's quaternion order.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .description import rpy_matrix
from .urdf import links, mesh_path


def quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k, 4) x (k, 4) Hamilton products of quaternions (x, y, z, w)."""
    ax, ay, az, aw = a.T
    bx, by, bz, bw = b.T
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=1)


def matrix_to_quaternion(rot: np.ndarray) -> np.ndarray:
    """(3, 3) rotation -> unit quaternion (x, y, z, w), w >= 0 (Shepperd's method)."""
    m = np.asarray(rot, dtype=float)
    trace = np.trace(m)
    if trace > 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0] * 4
        q[i], q[j], q[k] = 0.25 * s, (m[j, i] + m[i, j]) / s, (m[k, i] + m[i, k]) / s
        q[3] = (m[k, j] - m[j, k]) / s
    q = np.array(q)
    return q if q[3] >= 0 else -q


def rotation_vector(rot: np.ndarray) -> np.ndarray:
    """The rotation vector (axis times angle in [0, pi]) of a rotation matrix, through its unit
    quaternion, which stays well conditioned near 0 and near pi."""
    x, y, z, w = matrix_to_quaternion(rot)
    s = np.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return 2.0 * np.array([x, y, z])  # first order: angle ~ 2 s
    return (2.0 * np.arctan2(s, w) / s) * np.array([x, y, z])


@dataclass(frozen=True)
class CollisionShape:
    """One ``<collision>`` element of an URDF, in its link frame."""

    name: str
    link: str
    type: str  # sphere, capsule, cylinder, box, mesh
    xyz: np.ndarray
    rpy: np.ndarray
    radius: float = 0.0
    length: float = 0.0  # cylinder: total length; capsule: the cylindrical part (PyBullet's convention)
    half_extents: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mesh: str | None = None  # absolute path, when the file exists
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    group: str = field(default="")

    def as_dict(self) -> dict:
        out = {"name": self.name, "link": self.link, "type": self.type, "group": self.group}
        if self.type in ("sphere", "capsule", "cylinder"):
            out["radius"] = self.radius
        if self.type in ("capsule", "cylinder"):
            out["length"] = self.length
        if self.type == "box":
            out["half_extents"] = list(self.half_extents)
        if self.type == "mesh":
            out.update(mesh=self.mesh, scale=list(self.scale))
        return out


def _floats(text: str | None, default) -> np.ndarray:
    return np.array([float(v) for v in text.split()]) if text else np.array(default, dtype=float)


def _group(link: str) -> str:
    """A colour group from the link name: the part before the first '_' or digit run (RARM, LLEG...)."""
    head = link.split("_")[0].rstrip("0123456789") or link
    return head.lower()


def collision_shapes(robot: ET.Element, urdf_dir: Path) -> list[CollisionShape]:
    """Every collision element of the URDF, in document order; unknown geometry kinds are skipped."""
    shapes = []
    for link in links(robot):
        for i, collision in enumerate(link.findall("collision")):
            geometry = collision.find("geometry")
            if geometry is None or not len(geometry):
                continue
            geo = geometry[0]
            origin = collision.find("origin")
            xyz = _floats(origin.get("xyz") if origin is not None else None, (0, 0, 0))
            rpy = _floats(origin.get("rpy") if origin is not None else None, (0, 0, 0))
            name = link.get("name")
            base = {"name": f"{name}#{i}", "link": name, "xyz": xyz, "rpy": rpy, "group": _group(name)}
            if geo.tag == "sphere":
                shapes.append(CollisionShape(type="sphere", radius=float(geo.get("radius")), **base))
            elif geo.tag in ("capsule", "cylinder"):
                shapes.append(CollisionShape(type=geo.tag, radius=float(geo.get("radius")),
                                             length=float(geo.get("length")), **base))
            elif geo.tag == "box":
                size = _floats(geo.get("size"), (0, 0, 0))
                shapes.append(CollisionShape(type="box", half_extents=tuple(float(v) / 2 for v in size), **base))
            elif geo.tag == "mesh":
                path = mesh_path(geo.get("filename", ""), urdf_dir)
                scale = tuple(float(v) for v in _floats(geo.get("scale"), (1, 1, 1)))
                shapes.append(CollisionShape(type="mesh", mesh=path,
                                             scale=scale, **base))
    return shapes


class PoseRecorder:
    """World poses of a fixed set of points-with-orientation on links, one vectorised pass a step."""

    def __init__(self, model, rows, xyz, quats):
        self.model = model
        self.rows = np.asarray(rows, dtype=int)
        self.xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
        self.quats = np.asarray(quats, dtype=float).reshape(-1, 4)
        # a * b = M(b) a: the product with each fixed local quaternion as one (4, 4) matrix
        self._right = np.stack([quaternion_product(np.eye(4), np.repeat(b[None], 4, axis=0)).T for b in self.quats]) \
            if len(self.quats) else np.zeros((0, 4, 4))

    @classmethod
    def for_shapes(cls, model, shapes: list[CollisionShape]) -> PoseRecorder:
        return cls(model, [model.link_row(s.link) for s in shapes], [s.xyz for s in shapes],
                   [matrix_to_quaternion(rpy_matrix(s.rpy)) for s in shapes])

    @classmethod
    def for_frames(cls, model, frames) -> PoseRecorder:
        specs = [model.frame_spec(name) for name in frames]
        return cls(model, [s[0] for s in specs], [s[1] for s in specs], [matrix_to_quaternion(s[2]) for s in specs])

    def joined(self, other: PoseRecorder) -> PoseRecorder:
        """One recorder for both sets, in this order."""
        return PoseRecorder(self.model, np.r_[self.rows, other.rows], np.r_[self.xyz, other.xyz],
                            np.r_[self.quats, other.quats])

    def poses(self) -> np.ndarray:
        """(k, 7) world poses at the model's current configuration."""
        if not len(self.rows):
            return np.zeros((0, 7))
        pos, rot, quat = self.model.link_frames(self.rows)
        out = np.empty((len(self.rows), 7))
        out[:, :3] = pos + (rot @ self.xyz[:, :, None])[:, :, 0]
        out[:, 3:] = (self._right @ quat[:, :, None])[:, :, 0]
        return out
