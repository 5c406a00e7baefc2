"""Collision avoidance as velocity dampers (eq. 19-20): d >= d_min for every pair."""

from __future__ import annotations

import numpy as np

from ..exceptions import TaskError
from ..robot import CollisionWorld
from .base import Task, TaskRows


class CollisionTask(Task):
    """``-grad_d qdot <= lambda (d - d_min)`` per pair, grad_d = n^T (J_A - J_B) (eq. 20).

    Pairs are (robot link, robot link or obstacle); robot-obstacle and self pairs mix freely.
    """

    kind = "inequality"

    def __init__(self, world: CollisionWorld, pairs, gain: float, d_min: float = 0.02, name: str | None = None):
        super().__init__(name or "collision", gain)
        pairs = [tuple(p) for p in pairs]
        if not pairs:
            raise TaskError(f"task {self.name!r}: no collision pairs")
        if not np.isfinite(d_min) or d_min < 0:
            raise TaskError(f"task {self.name!r}: d_min must be >= 0 [m], got {d_min!r}")
        self.world, self.pairs, self.d_min = world, pairs, float(d_min)
        self._compiled = world.compile_pairs(pairs)
        self._cache = (-1, None)  # (model revision, Proximities): one query per configuration

    def proximities(self):
        revision = self.world.model.revision
        if self._cache[0] != revision:
            self._cache = (revision, self.world.closest_points(self._compiled))
        return self._cache[1]

    def distances(self) -> np.ndarray:
        return self.proximities().distance

    def error(self) -> np.ndarray:
        return self.d_min - self.distances()

    def compute(self) -> TaskRows:
        prox = self.proximities()
        return TaskRows.inequality(-prox.gradient, self.gain * (prox.distance - self.d_min))
