"""Read what PyBullet does not tell reliably from an URDF, and add a free-flyer to one.

PyBullet gives a fixed base mass 0 and gives links without ``<inertial>`` 1 kg, so masses and
CoM offsets are read here; and a free-floating base is added as a world root link followed by
six virtual joints, so that PyBullet's Jacobians come out in the world frame (a free base in
PyBullet gives them in the base frame).
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import InputFileError

# (name, type, axis): translations first, then yaw-pitch-roll, so R_base = Rz Ry Rx
FREE_FLYER_JOINTS = (
    ("base_tx", "prismatic", "1 0 0"),
    ("base_ty", "prismatic", "0 1 0"),
    ("base_tz", "prismatic", "0 0 1"),
    ("base_rz", "continuous", "0 0 1"),
    ("base_ry", "continuous", "0 1 0"),
    ("base_rx", "continuous", "1 0 0"),
)
WORLD_LINK = "world"


@dataclass(frozen=True)
class LinkInertial:
    mass: float  # [kg]
    com: np.ndarray  # (3,) CoM in the URDF link frame [m]


def parse(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InputFileError(path, "urdf", f"cannot read the URDF: {exc}") from None


def root_link(robot: ET.Element) -> str:
    children = {j.find("child").get("link") for j in robot.iter("joint")}
    roots = [link.get("name") for link in robot.iter("link") if link.get("name") not in children]
    if len(roots) != 1:
        raise InputFileError("<urdf>", "link", f"expected one root link, found {roots}")
    return roots[0]


def inertials(robot: ET.Element) -> dict[str, LinkInertial]:
    """Mass and CoM offset of every link; links without ``<inertial>`` weigh nothing."""
    out = {}
    for link in robot.iter("link"):
        inertial = link.find("inertial")
        mass, com = 0.0, np.zeros(3)
        if inertial is not None:
            mass_el, origin = inertial.find("mass"), inertial.find("origin")
            mass = float(mass_el.get("value")) if mass_el is not None else 0.0
            if origin is not None:  # the CoM point; the inertial rpy does not move it
                com = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
        out[link.get("name")] = LinkInertial(mass, com)
    return out


def joint_axes(robot: ET.Element) -> dict[str, np.ndarray]:
    """Axis of every movable joint in its child link frame (the URDF joint frame)."""
    axes = {}
    for joint in robot.iter("joint"):
        if joint.get("type") in ("revolute", "continuous", "prismatic"):
            axis = joint.find("axis")
            text = axis.get("xyz", "1 0 0") if axis is not None else "1 0 0"
            vec = np.array([float(v) for v in text.split()])
            axes[joint.get("name")] = vec / np.linalg.norm(vec)
    return axes


def _absolute_mesh_paths(robot: ET.Element, base_dir: Path) -> None:
    for mesh in robot.iter("mesh"):
        name = mesh.get("filename", "")
        if name and "://" not in name and not Path(name).is_absolute():
            mesh.set("filename", str((base_dir / name).resolve()))


def with_free_flyer(path: Path, out_dir: Path | None = None) -> Path:
    """Write a copy of the URDF whose root hangs from ``world`` by six virtual joints."""
    robot = parse(path)
    root = root_link(robot)
    _absolute_mesh_paths(robot, path.parent)
    links = [WORLD_LINK] + [f"{name}_link" for name, _, _ in FREE_FLYER_JOINTS[:-1]]
    children = links[1:] + [root]
    new = [ET.Element("link", name=WORLD_LINK)]
    for name in links[1:]:
        link = ET.Element("link", name=name)
        inertial = ET.SubElement(link, "inertial")  # massless: PyBullet gives 1 kg to links without one
        ET.SubElement(inertial, "mass", value="0")
        ET.SubElement(inertial, "inertia", ixx="0", iyy="0", izz="0", ixy="0", ixz="0", iyz="0")
        new.append(link)
    for (name, kind, axis), parent, child in zip(FREE_FLYER_JOINTS, links, children):
        joint = ET.Element("joint", name=name, type=kind)
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(joint, "axis", xyz=axis)
        if kind == "prismatic":
            ET.SubElement(joint, "limit", lower="-1e3", upper="1e3", effort="0", velocity="0")
        new.append(joint)
    for i, element in enumerate(new):
        robot.insert(i, element)
    out_dir = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="hqpbench-urdf-"))
    out = out_dir / f"{path.stem}_free_flyer.urdf"
    ET.ElementTree(robot).write(out, encoding="unicode", xml_declaration=True)
    return out
