"""Collision avoidance as velocity dampers (eq. 19-20): d >= d_min for every pair."""

from __future__ import annotations

import numpy as np

from ..exceptions import TaskError
from ..robot import CollisionWorld
from .base import Task, TaskRows
from .keys import Key

#: which pairs a collision-like task watches (collision, repulsion)
PAIR_KEYS = {"self_pairs": Key("boolean", True, "", "the description's collision pairs"),
             "pairs": Key("pairs", [], "", "more pairs"),
             "obstacle_links": Key("strings", [], "", "links paired with every obstacle")}


class CollisionTask(Task):
    """``-grad_d qdot <= lambda (d - d_min)`` per pair, grad_d = n^T (J_A - J_B) (eq. 20).

    Pairs are (robot link, robot link or obstacle); robot-obstacle and self pairs mix freely.
    """

    type_name = "collision"
    summary = "distance dampers between pairs of links and obstacles: d >= d_min"
    keys = {"gain": Key("gain", unit="1/s", meaning="lambda"),
            "d_min": Key("nonnegative", 0.02, "m", "the distance kept"),
            **PAIR_KEYS}

    @classmethod
    def from_spec(cls, ctx, params, name):
        return cls(ctx.world, cls._pairs(ctx, params), params["gain"], params["d_min"], name=name)

    @staticmethod
    def _pairs(ctx, params) -> list[tuple[str, str]]:
        pairs = [tuple(pair) for pair in params["pairs"]]
        if params["self_pairs"]:
            pairs = list(ctx.model.description.collision_pairs) + pairs
        pairs += [(link, name) for name in ctx.world.obstacle_names for link in params["obstacle_links"]]
        return pairs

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
