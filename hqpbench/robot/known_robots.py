"""Robots known by name: the stand-ins in ``robots/`` and manipulators from ``pybullet_data``."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..exceptions import RobotModelError
from ..shipped_folders import shipped_dir
from .description import PYBULLET_DATA, data_path
from .model import RobotModel

# name -> (where, relative path): "robots" is this repository's robots/ folder
SHIPPED_ROBOTS = {
    "hrp2_standin": ("robots", "hrp2_standin/hrp2_standin.yaml"),
    "xarm6": ("robots", "xarm6/xarm6.yaml"),
    "panda": ("pybullet_data", "franka_panda/panda.urdf"),
    "kuka_iiwa": ("pybullet_data", "kuka_iiwa/model.urdf"),
}


def robots_dir() -> Path:
    """``$HQPBENCH_ROBOTS`` if set, else the shipped robots (checkout or wheel)."""
    env = os.environ.get("HQPBENCH_ROBOTS")
    return Path(env) if env else shipped_dir("robots")


def robot_path(name: str) -> Path:
    if name not in SHIPPED_ROBOTS:
        raise RobotModelError(f"unknown robot {name!r}; shipped robots: {', '.join(SHIPPED_ROBOTS)} "
                              f"(or give the path of a description .yaml or an .urdf, "
                              f"or {PYBULLET_DATA}REL for a file inside pybullet_data)")
    where, rel = SHIPPED_ROBOTS[name]
    if where == "pybullet_data":
        import pybullet_data

        return Path(pybullet_data.getDataPath()) / rel
    return robots_dir() / rel


def load_robot(name_or_path: str | os.PathLike, floating: bool | None = None) -> RobotModel:
    """A shipped robot by name, or a description YAML / URDF by path."""
    text = str(name_or_path)
    if text not in SHIPPED_ROBOTS and Path(text).suffix.lower() not in (".yaml", ".yml", ".urdf"):
        robot_path(text)  # raises: unknown robot, listing the shipped ones
    path = robot_path(text) if text in SHIPPED_ROBOTS else data_path(text)
    if not path.is_file():
        raise RobotModelError(f"no robot file {path}; shipped robots: {', '.join(SHIPPED_ROBOTS)}")
    return RobotModel.from_file(path, floating=floating)


def actuated_joints(name_or_path: str | os.PathLike) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray, int]:
    """(names, lower, upper, velocity limits, first q column) of a robot's actuated joints (the
    free-flyer excluded): what a CAN mapping needs before a run starts."""
    model = load_robot(name_or_path)
    try:
        names, lower, upper, velocity = model.actuated()
        return list(names), lower.copy(), upper.copy(), velocity.copy(), model.n_virtual
    finally:
        model.close()
