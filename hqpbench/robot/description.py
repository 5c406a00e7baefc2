"""The robot description file: what a URDF does not say but tasks need.

Format (YAML, beside the URDF; paths relative to the file)::

    name: hrp2_standin
    urdf: hrp2_standin.urdf      # relative to this file, or pybullet_data:REL
    base: floating               # floating (free-flyer added at load) or fixed
    frames:                      # named frames and points on links, in the URDF link frame
      r_sole: {link: RLEG_LINK5, xyz: [0, 0, -0.105], rpy: [0, 0, 0]}
    soles:                       # support polygons, vertices (x, y) in the sole frame [m]
      r_sole: [[0.13, 0.056], [0.13, -0.075], [-0.10, -0.075], [-0.10, 0.056]]
    camera: {frame: camera, axis: [1, 0, 0]}   # gaze point o and optical axis in that frame
    collision_pairs: [[RARM_LINK5_capsule, CHEST_LINK1_capsule], ...]
    half_sitting: {base_tz: 0.6487, RLEG_JOINT2: -0.4538, ...}   # unnamed joints are 0
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..yamlio import Node, read_yaml

PYBULLET_DATA = "pybullet_data:"  # prefix of a path inside the installed pybullet_data


def data_path(text: str) -> Path:
    """``pybullet_data:REL`` as a path inside pybullet_data; any other text as a plain path."""
    if not text.startswith(PYBULLET_DATA):
        return Path(text)
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / text[len(PYBULLET_DATA):]


_KEYS = ("name", "urdf", "base", "frames", "soles", "camera", "collision_pairs", "half_sitting", "max_velocity",
         "notes")


def rpy_matrix(rpy) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


@dataclass(frozen=True)
class FrameSpec:
    link: str
    xyz: np.ndarray  # (3,) origin in the link frame [m]
    rotation: np.ndarray  # (3, 3) axes in the link frame


@dataclass(frozen=True)
class Camera:
    frame: str
    axis: np.ndarray  # (3,) unit optical axis in the camera frame


@dataclass(frozen=True)
class RobotDescription:
    name: str
    urdf: Path
    floating: bool
    frames: dict[str, FrameSpec] = field(default_factory=dict)
    soles: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (k, 2) polygon
    camera: Camera | None = None
    collision_pairs: tuple[tuple[str, str], ...] = ()
    half_sitting: dict[str, float] = field(default_factory=dict)
    #: joint -> speed bound [rad/s or m/s] over the URDF's; "*" for every joint not named
    max_velocity: dict[str, float] = field(default_factory=dict)
    source: str = ""

    @classmethod
    def for_urdf(cls, urdf: str | Path, floating: bool = False) -> RobotDescription:
        """A bare description: no named frames beyond the links themselves."""
        urdf = Path(urdf)
        return cls(name=urdf.stem, urdf=urdf, floating=floating, source=str(urdf))


def load_description(path: str | Path) -> RobotDescription:
    """Read and check a description file's own structure (names are checked by the model)."""
    path = Path(path)
    root = Node(read_yaml(path), str(path)).mapping(_KEYS, required=("urdf",))
    text = root["urdf"].string()
    urdf = data_path(text) if text.startswith(PYBULLET_DATA) else path.parent / text
    if not urdf.is_file():
        raise root["urdf"].error(f"no such file: {urdf}")
    frames = {}
    if root.has("frames"):
        for name, node in root["frames"].entries():
            node.mapping(("link", "xyz", "rpy"), required=("link",))
            xyz = node.get("xyz", [0, 0, 0]).vector(3)
            rpy = node.get("rpy", [0, 0, 0]).vector(3)
            frames[name] = FrameSpec(node["link"].string(), np.array(xyz), rpy_matrix(rpy))
    soles = {}
    if root.has("soles"):
        for name, node in root["soles"].entries():
            if name not in frames:
                raise node.error(f"no frame named {name!r}; valid frames: {', '.join(sorted(frames))}")
            vertices = [v.vector(2) for v in node.items()]
            if len(vertices) < 3:
                raise node.error("a support polygon needs at least 3 vertices")
            soles[name] = np.array(vertices)
    camera = None
    if root.has("camera"):
        node = root["camera"].mapping(("frame", "axis"), required=("frame", "axis"))
        frame = node["frame"].string(sorted(frames))
        axis = np.array(node["axis"].vector(3))
        if np.linalg.norm(axis) < 1e-9:
            raise node["axis"].error("the optical axis must not be zero")
        camera = Camera(frame, axis / np.linalg.norm(axis))
    pairs = []
    if root.has("collision_pairs"):
        for node in root["collision_pairs"].items():
            items = node.items()
            if len(items) != 2:
                raise node.error(f"expected a pair [link_a, link_b], got {node.value!r}")
            pairs.append((items[0].string(), items[1].string()))
    half_sitting = {}
    if root.has("half_sitting"):
        half_sitting = {name: node.number() for name, node in root["half_sitting"].entries()}
    max_velocity: dict[str, float] = {}
    if root.has("max_velocity"):
        node = root["max_velocity"]
        if isinstance(node.value, dict):
            max_velocity = {name: value.number(0.0, lo_open=True) for name, value in node.entries()}
        else:
            max_velocity = {"*": node.number(0.0, lo_open=True)}
    return RobotDescription(
        name=root.get("name", path.stem).string(),
        urdf=urdf,
        floating=root.get("base", "fixed").string(("floating", "fixed")) == "floating",
        frames=frames,
        soles=soles,
        camera=camera,
        collision_pairs=tuple(pairs),
        half_sitting=half_sitting,
        max_velocity=max_velocity,
        source=str(path),
    )
