"""Joint limits as ODIs (eq. 17), and the joints' speed bounds.

``qdot_i <= lambda (q_max - q)_i`` and ``-qdot_i <= lambda (q - q_min)_i`` keep each joint in
its range; velocity dampers are first order, so a step of hundreds of rad/s (a rank-deficient
level at rho = 0 on a user's humanoid: 590 rad/s over 10 ms) jumps over them whatever the solver
does. With ``velocity`` (the default) every row is also capped by the joint's speed bound,
``|qdot_i| <= v_i`` (``RobotModel.max_velocity``: the description's, the URDF's, or a stated
default), and joints without a position limit get the two speed rows alone; the free-flyer's
rates are bounded by ``base_speed`` and ``base_rate`` when given.
"""

from __future__ import annotations

import numpy as np

from ..robot import RobotModel
from .base import Task, TaskRows
from .keys import Key


class JointLimitTask(Task):
    """Two rows per limited joint (upper bounds first), each ``min(damper, speed bound)``; then
    two speed rows per joint without position limits; then the free-flyer's rate rows."""

    type_name = "joint_limits"
    summary = "every joint within its limits, less a margin, at most at its speed bound"
    keys = {"gain": Key("gain", unit="1/s", meaning="lambda"),
            "margin": Key("nonnegative", 0.0, "rad or m", "kept from each limit"),
            "velocity": Key("boolean", True, "", "also each joint at most at its speed bound: the description's "
                            "max_velocity, else the URDF's velocity limit, else 3 rad/s (1 m/s prismatic)"),
            "base_speed": Key("positive", None, "m/s", "bound on each of the free-flyer's linear rates",
                              absent="none"),
            "base_rate": Key("positive", None, "rad/s", "bound on each of the free-flyer's angular rates",
                             absent="none")}

    @classmethod
    def from_spec(cls, ctx, params, name):
        return cls(ctx.model, params["gain"], params["margin"], name=name, velocity=params.get("velocity", True),
                   base_speed=params.get("base_speed"), base_rate=params.get("base_rate"))

    kind = "inequality"

    def __init__(self, model: RobotModel, gain: float, margin: float = 0.0, name: str | None = None,
                 velocity: bool = False, base_speed: float | None = None, base_rate: float | None = None):
        super().__init__(name or "joint_limits", gain)
        self.model = model
        limited = np.isfinite(model.lower) & np.isfinite(model.upper)
        self.index = np.flatnonzero(limited)
        self.lower = model.lower[self.index] + margin
        self.upper = model.upper[self.index] - margin
        speed = np.array(model.max_velocity, dtype=float) if velocity else np.full(model.nq, np.inf)
        speed[:model.n_virtual] = np.inf
        if model.n_virtual:
            for first, bound in ((0, base_speed), (3, base_rate)):
                if bound is not None:
                    speed[first:first + 3] = bound
        self.speed_only = np.flatnonzero(~limited & np.isfinite(speed))
        self._cap = np.concatenate([speed[self.index], speed[self.index], speed[self.speed_only],
                                    speed[self.speed_only]])
        k, s = len(self.index), len(self.speed_only)
        self._C = np.zeros((2 * k + 2 * s, model.nq))
        self._C[np.arange(k), self.index] = 1.0
        self._C[k + np.arange(k), self.index] = -1.0
        self._C[2 * k + np.arange(s), self.speed_only] = 1.0
        self._C[2 * k + s + np.arange(s), self.speed_only] = -1.0
        self._C.flags.writeable = False

    def error(self) -> np.ndarray:
        q = self.model.q[self.index]
        return np.concatenate([q - self.upper, self.lower - q])

    def compute(self) -> TaskRows:
        # the dampers clipped to the speed bound both ways (a joint outside its range comes back
        # at most at its speed bound, so the pair of rows stays consistent); then the speed rows
        k2 = 2 * len(self.index)
        d = np.empty(self._cap.shape[0])
        d[:k2] = np.clip(-self.gain * self.error(), -self._cap[:k2], self._cap[:k2])
        d[k2:] = self._cap[k2:]
        return TaskRows.inequality(self._C, d)
