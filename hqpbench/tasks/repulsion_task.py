"""The alternative the paper argues against (Sec. I): collision avoidance as a repulsive
potential field written as an equality task, instead of an inequality.

Every pair closer than the activation distance d_act gets the row ``grad_d qdot = lambda (d_act -
d)``: the gradient flow of U = lambda/2 (d_act - d)^2, a prescribed separation speed. A pair
farther than d_act gets an empty row (0 = 0). Unlike the velocity damper of ``CollisionTask``,
the field pushes whenever a pair is inside d_act, needed or not, and it switches on and off as
pairs cross d_act. At the top of a hierarchy it over-constrains the levels below it.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import TaskError
from ..robot import CollisionWorld
from .base import TaskRows
from .collision_task import PAIR_KEYS, CollisionTask
from .keys import Key


class RepulsionTask(CollisionTask):
    """Equality rows ``-w_i grad_d_i qdot = -w_i lambda (d_act - d_i)`` (A = df/dq, b = -lambda f with
    f = max(0, d_act - d), as every equality task), w_i = 1 inside d_act, else 0."""

    type_name = "repulsion"
    summary = "the potential-field baseline: repulsion inside d_act"
    keys = {"gain": Key("gain", unit="1/s", meaning="lambda"),
            "d_act": Key("positive", 0.1, "m", "distance where the repulsion starts"),
            **PAIR_KEYS}

    @classmethod
    def from_spec(cls, ctx, params, name):
        return cls(ctx.world, cls._pairs(ctx, params), params["gain"], params["d_act"], name=name)

    kind = "equality"

    def __init__(self, world: CollisionWorld, pairs, gain: float, d_act: float = 0.1, name: str | None = None):
        super().__init__(world, pairs, gain, d_min=0.0, name=name or "repulsion")
        if not np.isfinite(d_act) or d_act <= 0:
            raise TaskError(f"task {self.name!r}: d_act must be > 0 [m], got {d_act!r}")
        self.d_act = float(d_act)

    def error(self) -> np.ndarray:
        """How deep each pair is inside the activation distance: max(0, d_act - d)."""
        return np.maximum(0.0, self.d_act - self.distances())

    def compute(self) -> TaskRows:
        prox = self.proximities()
        active = (prox.distance < self.d_act).astype(float)
        return TaskRows.equality(-active[:, None] * prox.gradient, -active * self.gain * (self.d_act - prox.distance))
