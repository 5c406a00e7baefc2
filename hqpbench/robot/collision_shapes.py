"""The collision elements of an URDF as shapes on their links (sphere, capsule, cylinder, box,
mesh), with the colour group the viewer and snapshots draw each in."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .urdf import links, mesh_path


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
