"""Joint limits as ODIs (eq. 17): q_min <= q <= q_max for every joint that has limits."""

from __future__ import annotations

import numpy as np

from ..robot import RobotModel
from .base import Task, TaskRows
from .keys import Key


class JointLimitTask(Task):
    """``qdot_i <= lambda (q_max - q)_i`` and ``-qdot_i <= lambda (q - q_min)_i``: two rows per
    limited joint (56 for the humanoid), upper bounds first. ``margin`` [rad] shrinks the range."""

    type_name = "joint_limits"
    summary = "every joint within its limits, less a margin"
    keys = {"gain": Key("gain", unit="1/s", meaning="lambda"),
            "margin": Key("nonnegative", 0.0, "rad or m", "kept from each limit")}

    @classmethod
    def from_spec(cls, ctx, params, name):
        return cls(ctx.model, params["gain"], params["margin"], name=name)

    kind = "inequality"

    def __init__(self, model: RobotModel, gain: float, margin: float = 0.0, name: str | None = None):
        super().__init__(name or "joint_limits", gain)
        self.model = model
        self.index = np.flatnonzero(np.isfinite(model.lower) & np.isfinite(model.upper))
        self.lower = model.lower[self.index] + margin
        self.upper = model.upper[self.index] - margin
        k = len(self.index)
        self._C = np.zeros((2 * k, model.nq))
        self._C[np.arange(k), self.index] = 1.0
        self._C[k + np.arange(k), self.index] = -1.0

    def error(self) -> np.ndarray:
        q = self.model.q[self.index]
        return np.concatenate([q - self.upper, self.lower - q])

    def compute(self) -> TaskRows:
        return TaskRows.inequality(self._C, -self.gain * self.error())
