"""The task abstraction: robot state -> rows of a level (Section III of the paper).

An equality task f(q) = 0 gives the ODE rows ``J qdot = -lambda f`` (eq. 2); an inequality task
g(q) <= 0 gives the ODI rows ``J qdot <= -lambda g`` (eq. 17). Each task reads the robot model
at its current configuration (the control loop updates it first) and reports its residual:
``||f(q)||`` for equalities, ``||max(0, g(q))||`` for inequalities (Section III-A).
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import ClassVar, NamedTuple

import numpy as np

from ..exceptions import TaskError
from .keys import BuildContext, Key


class TaskRows(NamedTuple):
    A: np.ndarray  # (m_eq, nq) equality rows, A qdot = b
    b: np.ndarray  # (m_eq,)
    C: np.ndarray  # (m_in, nq) inequality rows, C qdot <= d
    d: np.ndarray  # (m_in,)

    @classmethod
    def equality(cls, A: np.ndarray, b: np.ndarray) -> TaskRows:
        n = A.shape[1]
        return cls(A, b, np.zeros((0, n)), np.zeros(0))

    @classmethod
    def inequality(cls, C: np.ndarray, d: np.ndarray) -> TaskRows:
        n = C.shape[1]
        return cls(np.zeros((0, n)), np.zeros(0), C, d)


def bounded(v: np.ndarray, max_norm: float | None) -> np.ndarray:
    """v scaled down to norm ``max_norm`` if it is longer (the paper's bounded feedback)."""
    if max_norm is None:
        return v
    norm = float(np.linalg.norm(v))
    return v if norm <= max_norm else v * (max_norm / norm)


def check_gain(name: str, gain: float) -> float:
    gain = float(gain)
    if not np.isfinite(gain) or gain <= 0:
        raise TaskError(f"task {name!r}: gain must be a finite number > 0 [1/s], got {gain!r}")
    return gain


_PENDING = object()  # inside one_configuration, before the task's error() is first asked for


def _once_per_configuration(error):
    """error() evaluated once inside ``one_configuration`` (read-only, shared), as before outside it."""

    @functools.wraps(error)
    def wrapped(self):
        held = self.__dict__.get("_held_error")
        if held is None:
            return error(self)
        if held is _PENDING:
            held = error(self)
            if isinstance(held, np.ndarray):
                held = held.view()
                held.flags.writeable = False
            self._held_error = held
        return held

    return wrapped


@contextmanager
def one_configuration(tasks: Iterable[Task]) -> Iterator[None]:
    """Within it, every task's f(q) or g(q) is evaluated once: a control step's residuals and
    its rows are taken at one configuration, and share that evaluation. The caller promises
    that neither the configuration nor a task's target changes inside."""
    tasks = list(tasks)
    for task in tasks:
        task._held_error = _PENDING
    try:
        yield
    finally:
        for task in tasks:
            task._held_error = None


class Task(ABC):
    """One task of a level.

    Attributes:
        name: Label in reports and run series.
        gain: lambda of the ODE/ODI [1/s].

    A class usable from experiment files also declares (hqpbench.tasks.registry reads it):
    ``type_name`` (its ``type:`` in YAML), ``keys`` (name -> ``Key``), ``from_spec`` (built from
    validated parameters), and optionally ``default_name``, ``check`` (relations between keys)
    and ``scene_items`` (what it adds to the run folder's scene.json, for the viewer).
    """

    kind: str = "equality"  # or "inequality": which measure residual() uses
    type_name: ClassVar[str | None] = None  # None: not an experiment-file task type
    keys: ClassVar[dict[str, Key]] = {}
    summary: ClassVar[str] = ""  # one line for hqpbench schema
    target_key: ClassVar[str | None] = None  # the key holding a point the viewer draws as the target

    @classmethod
    def from_spec(cls, ctx: BuildContext, params: dict, name: str) -> Task:
        """The task from an experiment file's validated ``params`` (every declared key present,
        defaults applied)."""
        raise NotImplementedError(f"{cls.__name__} declares no from_spec")

    @classmethod
    def default_name(cls, params: dict) -> str:
        """The name a task gets when the file gives none: its type, then its frame if any."""
        return f"{cls.type_name} {params.get('frame') or ''}".strip()

    @classmethod
    def check(cls, params: dict) -> tuple[str, str] | None:
        """(key, message) when the parameters contradict each other; None when they agree."""
        return None

    @classmethod
    def scene_items(cls, params: dict, name: str, camera) -> dict[str, list]:
        """What the task adds to scene.json (merged over the tasks): ``frames`` (names whose
        poses are recorded), ``targets``, ``gaze``, ``vision_fields``, ``markers``. ``camera``:
        the robot description's camera, or None. By default: its ``frame`` key, and the point
        under ``target_key`` as a target."""
        items: dict[str, list] = {"frames": [params["frame"]]} if isinstance(params.get("frame"), str) else {}
        point = params.get(cls.target_key) if cls.target_key is not None else None
        if point is not None:
            items["targets"] = [{"task": name, "type": cls.type_name, "frame": params.get("frame"),
                                 "position": [float(v) for v in point]}]
        return items

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "error" in cls.__dict__:  # every task's error(), plugins' too
            cls.error = _once_per_configuration(cls.__dict__["error"])  # type: ignore[method-assign]

    def __init__(self, name: str, gain: float):
        self.name = name
        self.gain = check_gain(name, gain)

    @abstractmethod
    def compute(self) -> TaskRows:
        """Rows at the model's current configuration."""

    @abstractmethod
    def error(self) -> np.ndarray:
        """f(q) for an equality task, g(q) for an inequality task."""

    def residual(self) -> float:
        return self.measures()[0]

    def margin(self) -> float:
        """-max g(q) for an inequality task: the room left before its most active row binds
        (negative when violated; nan when it has no rows); nan for an equality task."""
        return self.measures()[1]

    def measures(self) -> tuple[float, float]:
        """(residual, margin) from one evaluation of f or g: what a run records at every state."""
        e = self.error()
        if self.kind == "equality":
            return float(np.linalg.norm(e)), float("nan")
        return float(np.linalg.norm(np.maximum(e, 0.0))), (float(-np.max(e)) if e.size else float("nan"))
