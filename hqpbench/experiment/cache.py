"""What consecutive runs in one process can share: loaded robots and compiled solvers.

A sweep runs many short variants of one experiment in each worker; loading the robot and
compiling the solver's problems (0.5 s for the cvxpy backend on Scenario 2) would otherwise
dominate them. Sharing changes no number: a robot is put back at the variant's initial posture
with its obstacles removed, and a solver forgets its warm starts before every run
(``HierarchicalSolver.reset``), so a run gives the same bytes with or without a cache.
"""

from __future__ import annotations

import logging

from ..hqp import HierarchicalSolver
from ..robot import RobotModel, load_robot

log = logging.getLogger(__name__)


class RunCache:
    """Robots by robot name or path, solvers by (backend, solver, min_norm)."""

    def __init__(self) -> None:
        self._models: dict[str, RobotModel] = {}
        self._solvers: dict[tuple, HierarchicalSolver] = {}
        self.hits = self.misses = 0

    def model(self, robot: str) -> RobotModel:
        model = self._models.get(robot)
        if model is None:
            self.misses += 1
            model = self._models[robot] = load_robot(robot)
            log.debug("loaded %s into the run cache", robot)
        else:
            self.hits += 1
        return model

    def solver(self, backend: str, solver: str | None, min_norm: bool) -> HierarchicalSolver:
        key = (backend, solver, bool(min_norm))
        hqp = self._solvers.get(key)
        if hqp is None:
            hqp = self._solvers[key] = HierarchicalSolver(backend=backend, solver=solver, min_norm=min_norm)
        hqp.reset()
        return hqp

    def close(self) -> None:
        for model in self._models.values():
            model.close()
        self._models.clear()
        self._solvers.clear()
