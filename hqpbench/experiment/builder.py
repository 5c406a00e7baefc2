"""An experiment configuration -> the robot, its obstacles and the levels of tasks.

Names that only the robot knows (frames, links, joints, obstacles) are checked here; every
problem is re-raised as an InputFileError naming the file and the task's key path.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np

from ..exceptions import HQPBenchError, InputFileError
from ..robot import CollisionWorld, Obstacle, RobotModel, load_robot
from ..tasks import CollisionTask, Task, TaskLevel
from ..tasks.keys import BuildContext
from ..tasks.registry import task_types
from .config import ExperimentConfig, TaskSpec


@dataclass
class Experiment:
    config: ExperimentConfig
    model: RobotModel
    world: CollisionWorld
    q0: np.ndarray
    levels: list[TaskLevel]
    owns_model: bool = True  # False: the model belongs to a RunCache and outlives the run

    @property
    def tasks(self) -> list[tuple[str, Task]]:
        return [(level.name, task) for level in self.levels for task in level.tasks]

    def close(self) -> None:
        self.world.close()
        if self.owns_model:
            self.model.close()


def posture(model: RobotModel, spec) -> np.ndarray:
    if isinstance(spec, str):
        return model.half_sitting() if spec == "half_sitting" else model.neutral()
    base = model.half_sitting() if spec["base"] == "half_sitting" else model.neutral()
    return model.configuration(spec["joints"], base=base)


def make_task(spec: TaskSpec, model: RobotModel, world: CollisionWorld, dt: float = 0.01) -> Task:
    """The task of a validated spec, by its type's own ``from_spec`` (hqpbench.tasks.registry)."""
    cls = task_types()[spec.type].cls
    return cls.from_spec(BuildContext(model, world, dt, lambda reference: posture(model, reference)), spec.params,
                         spec.name)


def _holding(params: dict, name) -> str:
    """The key path inside a task's parameters that holds ``name`` ('' if none does)."""
    for key, value in params.items():
        if value == name:
            return f".{key}"
        if isinstance(value, (list, tuple)):
            for i, item in enumerate(value):
                if item == name:
                    return f".{key}[{i}]"
                if isinstance(item, (list, tuple)) and name in item:
                    return f".{key}[{i}][{list(item).index(name)}]"
    return ""


@contextlib.contextmanager
def _at_key(path: str, key: str, params: dict | None = None):
    """A robot or task error becomes an InputFileError naming the file and the key path (down to
    the task's key that holds an unknown name); an InputFileError (e.g. from the robot's own
    description file) passes unchanged."""
    try:
        yield
    except InputFileError:
        raise
    except HQPBenchError as exc:
        unknown = getattr(exc, "unknown", None)
        where = key + (_holding(params, unknown) if params and unknown is not None else "")
        raise InputFileError(path, where, str(exc)) from None


def _check_initial_distances(task: CollisionTask, path: str, key: str) -> None:
    """A pair already closer than d_min at t = 0 means the scene is placed wrong: refuse it
    rather than run an experiment whose first steps only push the shapes apart."""
    distances = task.distances()
    worst = int(distances.argmin())
    if distances[worst] < task.d_min:
        a, b = task.pairs[worst]
        how = f"overlaps by {-distances[worst]:.3g} m" if distances[worst] < 0 else \
            f"is {distances[worst]:.3g} m apart, closer than d_min {task.d_min:g} m"
        raise InputFileError(path, key, f"at the initial posture, pair ({a}, {b}) {how}; move the obstacle or "
                                        "change initial_posture")


def build_experiment(config: ExperimentConfig, cache=None) -> Experiment:
    """Load the robot at the initial posture, place the obstacles, build every task.

    ``cache``: a ``RunCache`` whose loaded model of the robot is reused (its obstacles are
    removed when the experiment closes; the model stays open).
    """
    path = config.path
    owns_model = cache is None
    with _at_key(path, "robot"):
        model = load_robot(config.robot) if owns_model else cache.model(config.robot)
    world = None
    try:
        with _at_key(path, "initial_posture"):
            q0 = posture(model, config.posture)
            model.update(q0)
        world = CollisionWorld(model)
        for i, obstacle in enumerate(config.obstacles):
            with _at_key(path, f"obstacles[{i}]"):
                world.add_obstacle(Obstacle(**obstacle))
        levels = []
        for level in config.levels:
            tasks = []
            for spec in level.tasks:
                with _at_key(path, spec.key, spec.params):
                    tasks.append(make_task(spec, model, world, config.dt))
            levels.append(TaskLevel(level.name, tasks, level.rho))
        for level in config.levels:
            for spec, task in zip(level.tasks, next(lv.tasks for lv in levels if lv.name == level.name)):
                if isinstance(task, CollisionTask):
                    _check_initial_distances(task, path, spec.key)
    except BaseException:
        if world is not None:
            world.close()
        if owns_model:
            model.close()
        raise
    return Experiment(config, model, world, q0, levels, owns_model)
