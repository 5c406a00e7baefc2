"""The files a run of an experiment reads, besides hqpbench itself: the experiment file, the
robot description, its URDF and meshes, a DBC or EDS file. Robots shipped with hqpbench and
named by name, and files inside pybullet_data, are not listed (every installation has them).
Used to send a study's files to cluster workers (study.bundle)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

PATH_KEYS = ("robot", "can.dbc", "can.eds")  # experiment keys that name files
ROBOT_FILES = (".yaml", ".yml", ".urdf")  # a robot: ... ending so is a path; otherwise a shipped name
PYBULLET_DATA = "pybullet_data:"  # robot.description.PYBULLET_DATA; not imported: the robot package loads PyBullet


def resolve_file(key: str, text: str, base: Path) -> str:
    """The file ``text`` that key ``key`` names, absolute (relative paths start at ``base``, the
    experiment's folder); a shipped robot's name and ``pybullet_data:REL`` stay as they are."""
    if text.startswith(PYBULLET_DATA) or Path(text).is_absolute():
        return text
    if key == "robot" and not text.endswith(ROBOT_FILES):
        return text
    return str((Path(base) / text).resolve())


def absolute_paths(doc: dict, base: Path) -> dict:
    """``doc`` (an experiment document) with every file it names absolute: the one place where
    paths are rewritten, for the loader's resolved document and for files written elsewhere
    (a tuning's best.yaml)."""
    doc = dict(doc)
    if isinstance(doc.get("robot"), str):
        doc["robot"] = resolve_file("robot", doc["robot"], base)
    can = doc.get("can")
    if isinstance(can, dict):
        doc["can"] = {k: resolve_file(f"can.{k}", v, base) if k in ("dbc", "eds") and isinstance(v, str) else v
                      for k, v in can.items()}
    return doc


def _installed(path: Path) -> bool:
    """Inside pybullet_data: every worker has it."""
    try:
        import pybullet_data

        return path.resolve().is_relative_to(Path(pybullet_data.getDataPath()).resolve())
    except ImportError:
        return False


def _robot_files(robot: str) -> list[Path]:
    """The description, the URDF and the meshes of a robot given by path (none for a shipped name)."""
    from ..robot.description import load_description
    from ..robot.known_robots import SHIPPED_ROBOTS
    from ..robot.urdf import mesh_path

    if robot in SHIPPED_ROBOTS or robot.startswith(PYBULLET_DATA):
        return []
    path = Path(robot)
    out = [path]
    urdf = path
    if path.suffix.lower() in (".yaml", ".yml"):
        urdf = Path(load_description(path).urdf)
        out.append(urdf)
    if _installed(urdf):
        return [p for p in out if not _installed(p)]
    try:
        tree = ET.parse(urdf)
    except (OSError, ET.ParseError):
        return out  # the run itself will say what is wrong with it
    for mesh in tree.getroot().iter("mesh"):
        name = mesh.get("filename", "")
        found = Path(name) if name and Path(name).is_absolute() else (mesh_path(name, urdf.parent) if name else None)
        if found is not None and Path(found).is_file():
            out.append(Path(found))
    return [p for p in out if not _installed(p)]


def files_of(experiment: str, overrides=()) -> tuple[list[Path], list[tuple[str, Path]]]:
    """Every local file a run of ``experiment`` with ``overrides`` reads, and the keys whose value
    in the document is an absolute path (rewritten on the worker)."""
    from ..yamlio import read_yaml
    from .config import load_experiment
    from .overrides import apply_overrides

    config = load_experiment(experiment, list(overrides))
    files = [Path(experiment), *_robot_files(config.robot)]
    named = {"robot": config.robot, "can.dbc": config.can.get("dbc"), "can.eds": config.can.get("eds")}
    files += [Path(v) for k, v in named.items() if k != "robot" and v]
    doc = apply_overrides(read_yaml(experiment), list(overrides), experiment)
    raw = {"robot": doc.get("robot"), "can.dbc": (doc.get("can") or {}).get("dbc"),
           "can.eds": (doc.get("can") or {}).get("eds")}
    absolute = [(k, Path(named[k])) for k, v in raw.items() if isinstance(v, str) and Path(v).is_absolute()
                and named[k] and Path(named[k]).is_file() and not _installed(Path(named[k]))]
    return [f.resolve() for f in files if f.is_file()], absolute
