"""The run folder's records, by field name: what the manifest says of the run and its joints and
tasks, what scene.json says readers may draw, and one step's rows of the levels and timing
streams.

The writer writes these and the reader reads them; no other package parses the folder's JSON
keys or counts stream columns by position. A record read from a folder is checked here: a
damaged field is one ``RunFolderError`` naming the file and the field.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..exceptions import RunFolderError

# -- one step's rows of the step streams ------------------------------------------------------


@dataclass(frozen=True)
class TimingRow:
    """[s] where one control step's time went (the timing stream; ``total`` is their sum)."""

    kinematics: float
    build: float
    solve: float
    residuals: float
    record: float

    @property
    def total(self) -> float:
        return self.kinematics + self.build + self.solve + self.residuals + self.record

    def as_row(self) -> tuple[float, ...]:
        return (*(getattr(self, f.name) for f in fields(self)), self.total)


TIMING_COLUMNS = (*(f.name for f in fields(TimingRow)), "total")


@dataclass(frozen=True)
class LevelRows:
    """One step of the levels stream: per level its optimal value, the inequality rows active,
    the least room d - C qdot (nan without inequality rows), whether a fallback answered, and
    whether the level was solved in a set without interior (``hqp.interior``)."""

    values: tuple[float, ...]
    saturated: tuple[int, ...]
    worst_margin: tuple[float, ...]
    fallback: tuple[int, ...]
    no_interior: tuple[int, ...] | None = None  # None: zeros

    def as_row(self) -> list[float]:
        flat = self.no_interior if self.no_interior is not None else (0,) * len(self.values)
        return [*self.values, *self.saturated, sum(self.saturated), *self.worst_margin, *self.fallback, *flat]

    @staticmethod
    def columns(levels) -> tuple[str, ...]:
        """The stream's columns for levels of these names, in the order of ``as_row``."""
        return tuple([f"value:{n}" for n in levels] + [f"saturated:{n}" for n in levels] + ["saturated:total"]
                     + [f"worst_margin:{n}" for n in levels] + [f"fallback:{n}" for n in levels]
                     + [f"no_interior:{n}" for n in levels])


# -- the manifest's records -----------------------------------------------------------------


def _finite_or_none(values) -> list[float | None]:
    return [float(v) if np.isfinite(v) else None for v in np.asarray(values, dtype=float)]


@dataclass(frozen=True)
class ActuatedJoints:
    """The joints drives would carry: names, the first of their q columns, limits [rad, rad/s]
    (an infinite limit is stored as null)."""

    names: tuple[str, ...]
    first_column: int
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray

    def as_dict(self) -> dict:
        return {"names": list(self.names), "first_column": int(self.first_column),
                "lower": _finite_or_none(self.lower), "upper": _finite_or_none(self.upper),
                "velocity": _finite_or_none(self.velocity)}

    @classmethod
    def from_dict(cls, data, where: Path) -> ActuatedJoints:
        if not isinstance(data, dict):
            raise RunFolderError(f"{where}: no actuated_joints (made by an older hqpbench); rerun the experiment")
        try:
            k, names = int(data["first_column"]), tuple(str(n) for n in data["names"])
            fill = {"lower": -np.inf, "upper": np.inf, "velocity": np.inf}
            limits = {key: np.array([fill[key] if v is None else float(v) for v in data[key]]) for key in fill}
        except (KeyError, TypeError, ValueError):
            raise RunFolderError(f"{where}: actuated_joints needs first_column, names, lower, upper and velocity "
                                 "lists; the manifest is damaged") from None
        if not names or k < 0 or any(len(v) != len(names) for v in limits.values()):
            raise RunFolderError(f"{where}: actuated_joints lists {len(names)} names and limits of other lengths")
        return cls(names, k, limits["lower"], limits["upper"], limits["velocity"])


@dataclass(frozen=True)
class TaskRecord:
    """One row of the manifest's task table."""

    level: str
    task: str
    type: str  # the task's class
    task_type: str  # its YAML type (a plugin's too)
    kind: str  # "equality" or "inequality"
    equality_rows: int
    inequality_rows: int
    plugin: dict | None = None  # {distribution, version} of a plugin's task

    def as_dict(self) -> dict:
        out = {"level": self.level, "task": self.task, "type": self.type, "task_type": self.task_type,
               "kind": self.kind, "equality_rows": self.equality_rows, "inequality_rows": self.inequality_rows}
        if self.plugin is not None:
            out["plugin"] = dict(self.plugin)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> TaskRecord:
        return cls(str(data.get("level", "")), str(data.get("task", "")), str(data.get("type", "")),
                   str(data.get("task_type", "")), str(data.get("kind", "")), int(data.get("equality_rows", 0)),
                   int(data.get("inequality_rows", 0)), data.get("plugin"))


@dataclass(frozen=True)
class RunFacts:
    """What a run says of itself in its manifest, beside the software and the writer's own
    fields (format_version, status, started, ended, error, pid, host, series, files, store)."""

    name: str
    dt: float  # [s]
    experiment: str = ""  # the experiment file
    steps_planned: int = 0
    solver: dict = field(default_factory=dict)
    joints: tuple[str, ...] = ()
    tasks: tuple[TaskRecord, ...] = ()
    plugins: tuple[dict, ...] = ()
    actuated_joints: ActuatedJoints | None = None  # None: nothing for CAN (a test's folder)
    hil: dict | None = None  # a closed-loop run: profile, max_missing, what the free-flyer is

    def as_dict(self) -> dict:
        out = {"experiment": self.experiment, "name": self.name, "dt": self.dt, "steps_planned": self.steps_planned,
               "steps_completed": 0, "solver": dict(self.solver), "joints": list(self.joints),
               "tasks": [t.as_dict() for t in self.tasks], "plugins": [dict(p) for p in self.plugins]}
        if self.actuated_joints is not None:
            out["actuated_joints"] = self.actuated_joints.as_dict()
        if self.hil is not None:
            out["hil"] = dict(self.hil)
        return out


@dataclass(frozen=True)
class Manifest:
    """The manifest as read: the fields readers use, typed; ``raw`` is the whole document."""

    path: Path
    raw: dict
    format_version: int
    status: str | None
    name: str | None
    error: str | None
    started: str | None
    ended: str | None
    hqpbench_version: str | None
    steps_completed: int | None
    store: str
    tasks: tuple[TaskRecord, ...] = field(default=())
    source_digest: str | None = None
    packages: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, raw: dict, path: Path) -> Manifest:
        rows = raw.get("tasks") or []
        tasks = tuple(TaskRecord.from_dict(row) for row in rows if isinstance(row, dict))
        completed = raw.get("steps_completed")
        return cls(path, raw, int(raw.get("format_version", 1)), raw.get("status"), raw.get("name"), raw.get("error"),
                   raw.get("started"), raw.get("ended"), raw.get("hqpbench_version"),
                   completed if isinstance(completed, int) else None, str(raw.get("store") or "full"), tasks,
                   raw.get("source_digest"), dict(raw.get("packages") or {}))

    @property
    def actuated_joints(self) -> ActuatedJoints:
        return ActuatedJoints.from_dict(self.raw.get("actuated_joints"), self.path)

    def task_rows(self, key: str) -> dict[str, object]:
        """task name -> one field of its row (``inequality_rows``, ``task_type``, ``kind``...)."""
        return {t.task: getattr(t, key) for t in self.tasks}


# -- scene.json -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Scene:
    """scene.json: what readers draw without the robot. Lists of plain mappings (a shape's
    link, type, dimensions and mesh; an obstacle; a target; a marker a plugin's task adds)."""

    robot: str | None = None
    floating: bool = False
    shapes: tuple[dict, ...] = ()
    obstacles: tuple[dict, ...] = ()
    frames: tuple[str, ...] = ()
    targets: tuple[dict, ...] = ()
    gaze: tuple[dict, ...] = ()
    vision_fields: tuple[dict, ...] = ()
    markers: tuple[dict, ...] = ()
    camera: dict | None = None
    pairs: tuple[dict, ...] = ()
    extra: dict = field(default_factory=dict)  # items a plugin's task type added under names of its own

    LISTS = ("shapes", "obstacles", "frames", "targets", "gaze", "vision_fields", "markers", "pairs")

    def as_dict(self) -> dict:
        out = {"robot": self.robot, "floating": self.floating}
        out.update({key: list(getattr(self, key)) for key in self.LISTS if key != "pairs"})
        out.update(camera=self.camera, pairs=list(self.pairs), **self.extra)
        return out

    @classmethod
    def from_dict(cls, data: dict, where: Path) -> Scene:
        values = {}
        for key in cls.LISTS:
            value = data.get(key, [])
            if not isinstance(value, list):
                raise RunFolderError(f"{where}: {key} is {type(value).__name__}, not a list; the scene is damaged")
            values[key] = tuple(value)
        camera = data.get("camera")
        if camera is not None and not isinstance(camera, dict):
            raise RunFolderError(f"{where}: camera is {type(camera).__name__}, not a mapping; the scene is damaged")
        known = {"robot", "floating", "camera", *cls.LISTS}
        return cls(robot=data.get("robot"), floating=bool(data.get("floating", False)), camera=camera,
                   extra={k: v for k, v in data.items() if k not in known}, **values)

    @property
    def d_min(self) -> float:
        """The largest d_min of the collision pairs (0 without pairs)."""
        return max((float(p["d_min"]) for p in self.pairs), default=0.0)
