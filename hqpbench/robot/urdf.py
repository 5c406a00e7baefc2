"""Read what PyBullet does not tell reliably from an URDF, and rewrite one for loading.

PyBullet gives a fixed base mass 0 and gives links without ``<inertial>`` 1 kg, so masses and
CoM offsets are read here. Joints of several degrees of freedom are rewritten as chains of
one-degree joints joined by massless links, so that every column of q is one scalar joint
with one axis, and Jacobians and limits stay per column:

- a free-floating base: a world root link followed by six joints ``base_tx, base_ty, base_tz,
  base_rz, base_ry, base_rx`` (PyBullet gives a free base's Jacobians in the base frame; here
  they come out in the world frame);
- a ``spherical`` joint J (PyBullet's extension): ``J_rz, J_ry, J_rx`` about the joint frame's
  axes, so that the child's rotation is Rz Ry Rx (PyBullet's cone limits are not kept);
- a ``planar`` joint J with normal n: ``J_tx, J_ty`` along two axes of the plane, then ``J_rz``
  about n;
- a ``floating`` joint J: ``J_tx, J_ty, J_tz, J_rz, J_ry, J_rx``.

``<mimic>`` is not modelled (PyBullet ignores it too): a mimic joint is a column of q of its
own, listed in :attr:`Structure.mimic` so that a task can couple it.
"""

from __future__ import annotations

import logging
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..exceptions import InputFileError

log = logging.getLogger(__name__)

MOVABLE = ("revolute", "continuous", "prismatic")  # the one-degree joints PyBullet loads as such
WORLD_LINK = "world"
_X, _Y, _Z = "1 0 0", "0 1 0", "0 0 1"
_ROTATIONS = (("rz", "continuous", _Z), ("ry", "continuous", _Y), ("rx", "continuous", _X))
_TRANSLATIONS = (("tx", "prismatic", _X), ("ty", "prismatic", _Y), ("tz", "prismatic", _Z))
# (suffix, type, axis in the joint frame): R_child = Rz Ry Rx
FREE_FLYER_JOINTS = tuple((f"base_{s}", kind, axis) for s, kind, axis in _TRANSLATIONS + _ROTATIONS)
EXPANDED = {"spherical": _ROTATIONS, "floating": _TRANSLATIONS + _ROTATIONS}  # planar: see _planar_chain
TRANSLATION_LIMIT = 1e3  # [m] the bounds PyBullet needs on a virtual prismatic joint


@dataclass(frozen=True)
class LinkInertial:
    mass: float  # [kg]
    com: np.ndarray  # (3,) CoM in the URDF link frame [m]


@dataclass
class Structure:
    """An URDF as hqpbench loads it: the (rewritten) tree, the file PyBullet loads, and what was
    rewritten."""

    tree: ET.Element
    load_path: Path  # the original file, or a rewritten copy in a temporary folder
    expanded: dict[str, tuple[str, ...]] = field(default_factory=dict)  # joint -> its one-degree joints
    mimic: dict[str, tuple[str, float, float]] = field(default_factory=dict)  # joint -> (master, k, offset)

    def discard(self) -> None:
        """Remove a rewritten copy (PyBullet has read it)."""
        if self.load_path.name.endswith("_hqpbench.urdf"):
            self.load_path.unlink(missing_ok=True)
            try:
                self.load_path.parent.rmdir()
            except OSError:
                pass


def _text(path: Path) -> str:
    data = path.read_bytes()
    # PyBullet reads past a byte-order mark, a trailing NUL and blanks before the declaration
    text = data.decode("utf-8-sig", errors="replace").replace("\x00", "")
    return text.strip()


def parse(path: Path) -> ET.Element:
    try:
        root = ET.fromstring(_text(Path(path)))
    except (OSError, ET.ParseError) as exc:
        raise InputFileError(str(path), "urdf", f"cannot read the URDF: {exc}") from None
    if root.tag != "robot":
        raise InputFileError(str(path), "urdf", f"the root element is <{root.tag}>, expected <robot>")
    return root


def joints(robot: ET.Element) -> list[ET.Element]:
    """The robot's own ``<joint>`` elements (a ``<transmission>`` holds ``<joint>`` elements too)."""
    return robot.findall("joint")


def links(robot: ET.Element) -> list[ET.Element]:
    return robot.findall("link")


def _link_of(joint: ET.Element, tag: str, source: str) -> str:
    element = joint.find(tag)
    name = element.get("link") if element is not None else None
    if not name:
        raise InputFileError(source, f"joint {joint.get('name')!r}", f"has no <{tag} link=...>")
    return name


def root_link(robot: ET.Element, source: str = "<urdf>") -> str:
    children = {_link_of(j, "child", source) for j in joints(robot)}
    roots = [link.get("name") for link in links(robot) if link.get("name") not in children]
    if len(roots) != 1:
        raise InputFileError(source, "link", f"expected one root link (a link no joint has as child), "
                             f"found {len(roots)}: {', '.join(map(str, roots[:10]))}")
    return roots[0]


def inertials(robot: ET.Element) -> dict[str, LinkInertial]:
    """Mass and CoM offset of every link; links without ``<inertial>`` weigh nothing."""
    out = {}
    for link in links(robot):
        inertial = link.find("inertial")
        mass, com = 0.0, np.zeros(3)
        if inertial is not None:
            mass_el, origin = inertial.find("mass"), inertial.find("origin")
            mass = float(mass_el.get("value")) if mass_el is not None else 0.0
            if origin is not None:  # the CoM point; the inertial rpy does not move it
                com = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
        out[link.get("name")] = LinkInertial(mass, com)
    return out


def _axis(joint: ET.Element, source: str = "<urdf>") -> np.ndarray:
    axis = joint.find("axis")
    text = axis.get("xyz", "1 0 0") if axis is not None else "1 0 0"
    try:
        vec = np.array([float(v) for v in text.split()])
    except ValueError:
        vec = np.zeros(0)
    norm = np.linalg.norm(vec) if vec.shape == (3,) else 0.0
    if vec.shape != (3,) or not np.isfinite(norm) or norm < 1e-12:
        raise InputFileError(source, f"joint {joint.get('name')!r}", f"axis {text!r} is not a non-zero 3-vector")
    return vec / norm


def joint_axes(robot: ET.Element, source: str = "<urdf>") -> dict[str, np.ndarray]:
    """Axis of every one-degree joint in its child link frame (the URDF joint frame)."""
    return {j.get("name"): _axis(j, source) for j in joints(robot) if j.get("type") in MOVABLE}


def mesh_path(filename: str, urdf_dir: Path) -> str | None:
    """The mesh file a URDF names, as PyBullet finds it: relative to the URDF, and a
    ``package://PKG/rest`` address tried as ``rest`` and as ``PKG/rest`` there and in the
    folders above; None if absent."""
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        tail = rest.split("/", 1)[1] if "/" in rest else rest
        folders = [urdf_dir, *list(urdf_dir.resolve().parents)[:4]]
        candidates = [folder / c for folder in folders for c in (tail, rest)]
    elif "://" in filename:
        return None
    else:
        candidates = [urdf_dir / filename]
    for path in candidates:
        if path.is_file():
            return str(path.resolve())
    return None


def _absolute_mesh_paths(robot: ET.Element, base_dir: Path) -> None:
    for mesh in robot.iter("mesh"):
        name = mesh.get("filename", "")
        if not name or Path(name).is_absolute():
            continue
        path = mesh_path(name, base_dir)
        if path is None:
            log.warning("mesh %s (relative to %s) not found; the link keeps no geometry from it", name, base_dir)
        else:
            mesh.set("filename", path)


def _massless_link(name: str) -> ET.Element:
    link = ET.Element("link", name=name)
    inertial = ET.SubElement(link, "inertial")  # massless: PyBullet gives 1 kg to links without one
    ET.SubElement(inertial, "mass", value="0")
    ET.SubElement(inertial, "inertia", ixx="0", iyy="0", izz="0", ixy="0", ixz="0", iyz="0")
    return link


def _chain(name: str, parent: str, child: str, origin: ET.Element | None, dofs) -> tuple[list, list]:
    """One-degree joints (name_suffix) from parent to child through massless links; the first
    joint carries the original origin, so every axis is in the original joint frame."""
    names = [f"{name}_{suffix}" for suffix, _, _ in dofs]
    inner = [f"{n}_link" for n in names[:-1]]
    new_links = [_massless_link(n) for n in inner]
    new_joints = []
    for i, ((_, kind, axis), joint_name) in enumerate(zip(dofs, names)):
        joint = ET.Element("joint", name=joint_name, type=kind)
        ET.SubElement(joint, "parent", link=([parent] + inner)[i])
        ET.SubElement(joint, "child", link=(inner + [child])[i])
        if i == 0 and origin is not None:
            joint.append(origin)
        else:
            ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(joint, "axis", xyz=axis)
        if kind == "prismatic":
            ET.SubElement(joint, "limit", lower=str(-TRANSLATION_LIMIT), upper=str(TRANSLATION_LIMIT),
                          effort="0", velocity="0")
        new_joints.append(joint)
    return new_links, new_joints


def _planar_dofs(joint: ET.Element, source: str):
    n = _axis(joint, source)
    u = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    text = lambda a: " ".join(repr(float(c)) for c in a)  # noqa: E731
    return (("tx", "prismatic", text(u)), ("ty", "prismatic", text(v)), ("rz", "continuous", text(n)))


def load(path: str | Path, floating: bool = False, out_dir: Path | None = None) -> Structure:
    """Parse an URDF and write the copy PyBullet should load when a joint had to be rewritten
    (see the module's docstring), or when a free-flyer is added."""
    path = Path(path)
    source = str(path)
    robot = parse(path)
    for i, joint in enumerate(joints(robot)):
        if not joint.get("name"):
            raise InputFileError(source, f"joint [{i}]", "has no name")
    root = root_link(robot, source)
    expanded, mimic = {}, {}
    for joint in joints(robot):
        name, kind = joint.get("name"), joint.get("type")
        if kind in EXPANDED or kind == "planar":
            dofs = _planar_dofs(joint, source) if kind == "planar" else EXPANDED[kind]
            if kind == "spherical" and joint.find("limit") is not None:
                log.warning("%s: spherical joint %s: PyBullet's cone limits are not kept; its three angles are "
                            "unbounded", source, name)
            index = list(robot).index(joint)
            new_links, new_joints = _chain(name, _link_of(joint, "parent", source), _link_of(joint, "child", source),
                                           joint.find("origin"), dofs)
            robot.remove(joint)
            for element in reversed(new_links + new_joints):
                robot.insert(index, element)
            expanded[name] = tuple(j.get("name") for j in new_joints)
        elif kind not in MOVABLE and kind != "fixed":
            raise InputFileError(source, f"joint {name!r}", f"unknown joint type {kind!r}; valid types: "
                                 "revolute, continuous, prismatic, fixed, planar, floating, spherical")
        element = joint.find("mimic")
        if element is not None and kind in MOVABLE:
            mimic[name] = (element.get("joint", ""), float(element.get("multiplier", 1)),
                           float(element.get("offset", 0)))
    joint_axes(robot, source)  # refuse a bad axis here, naming the file
    if floating:
        new_links, new_joints = _chain("base", WORLD_LINK, root, None, _TRANSLATIONS + _ROTATIONS)
        for i, element in enumerate([ET.Element("link", name=WORLD_LINK)] + new_links + new_joints):
            robot.insert(i, element)
    if mimic:
        log.info("%s: mimic joints %s are independent columns of q", source, ", ".join(mimic))
    if not expanded and not floating:
        return Structure(robot, path, expanded, mimic)
    _absolute_mesh_paths(robot, path.parent)
    out_dir = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="hqpbench-urdf-"))
    out = out_dir / f"{path.stem}_hqpbench.urdf"
    ET.ElementTree(robot).write(out, encoding="unicode", xml_declaration=True)
    return Structure(robot, out, expanded, mimic)
