"""Task types by their ``type:`` name: hqpbench's own, then those plugins add.

A plugin is a package installed beside hqpbench that names its task classes in the entry-point
group ``hqpbench.tasks`` (``name = "package.module:Class"``; the entry point's name is the
type name). Each class declares ``type_name``, ``keys`` and ``from_spec`` (see ``Task``). The
registry is read once, when first asked: a plugin that does not import, or whose declaration
is wrong, is left out with one line naming it (``problems()``), and every other type works.
"""

from __future__ import annotations

import importlib
import logging
import re
from dataclasses import dataclass

from ..entry_points import load_group
from .base import Task
from .keys import KIND_FORMS, Key

log = logging.getLogger(__name__)
GROUP = "hqpbench.tasks"
NAME = re.compile(r"[a-z][a-z0-9_]{0,39}$")

#: hqpbench's own types: type name -> "module:Class" in this package (imported when first asked)
BUILTIN = {
    "position": "position_task:PositionTask", "orientation": "orientation_task:OrientationTask",
    "pose": "orientation_task:PoseTask", "gaze": "gaze_task:GazeTask", "attractor": "attractor_task:AttractorTask",
    "vision_field": "vision_field_task:VisionFieldTask", "collision": "collision_task:CollisionTask",
    "repulsion": "repulsion_task:RepulsionTask", "joint_limits": "joint_limit_task:JointLimitTask",
    "com": "com_task:ComPolygonTask", "posture": "posture_task:PostureTask",
}


@dataclass(frozen=True)
class TaskType:
    name: str
    cls: type[Task]
    source: str  # "hqpbench", or the plugin's distribution
    version: str | None  # the plugin distribution's version (None for hqpbench's own)

    @property
    def keys(self) -> dict[str, Key]:
        return self.cls.keys


_types: dict[str, TaskType] | None = None
_problems: list[str] = []


def declaration_problem(cls, name: str) -> str | None:
    """What is wrong with a task class's declaration, or None."""
    if not (isinstance(cls, type) and issubclass(cls, Task)):
        return f"is {cls!r}, not a subclass of hqpbench.tasks.Task"
    if cls.type_name != name:
        return f"declares type_name {cls.type_name!r}, but its entry point is named {name!r}"
    if not NAME.match(name):
        return f"type name {name!r}: lower-case letters, digits and _, starting with a letter"
    if not isinstance(cls.keys, dict) or not all(isinstance(k, str) and isinstance(v, Key)
                                                 for k, v in cls.keys.items()):
        return "keys must map names to hqpbench.tasks.keys.Key"
    for key, spec in cls.keys.items():
        if key in ("type", "name"):
            return f"key {key!r} is the loader's own"
        if spec.kind not in KIND_FORMS:
            return f"key {key!r}: kind {spec.kind!r} is not one of {', '.join(KIND_FORMS)}"
    if cls.from_spec.__func__ is Task.from_spec.__func__:
        return "declares no from_spec(ctx, params, name)"
    return None


def _load() -> dict[str, TaskType]:
    types: dict[str, TaskType] = {}
    for name, target in BUILTIN.items():
        module, attr = target.split(":")
        cls = getattr(importlib.import_module(f"{__package__}.{module}"), attr)
        types[name] = TaskType(name, cls, "hqpbench", None)
    found, problems = load_group(GROUP, "task type", types, declaration_problem)
    _problems.extend(problems)
    for name, (cls, dist, version) in found.items():
        types[name] = TaskType(name, cls, dist, version)
    for problem in _problems:
        log.info("%s", problem)  # shown by hqpbench schema / solvers, and where the type is asked for
    return types


def task_types() -> dict[str, TaskType]:
    """Every task type, hqpbench's first, by name."""
    global _types
    if _types is None:
        _types = _load()
    return _types


def problems() -> list[str]:
    """One line per plugin left out (empty when every plugin loaded)."""
    task_types()
    return list(_problems)


def reset() -> None:
    """Read the entry points again at the next call (tests that install a plugin)."""
    global _types
    _types = None
    _problems.clear()
