"""Position of a point (the paper's reaching task): p(q) - p_t = 0."""

from __future__ import annotations

import numpy as np

from ..exceptions import TaskError
from ..robot import RobotModel
from .base import Task, TaskRows, bounded
from .keys import Key


def as_point(name: str, value, size: int = 3) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise TaskError(f"task {name!r}: target must be {size} finite numbers, got {value!r}")
    return arr


class PositionTask(Task):
    """``J_p qdot = -lambda (p - p_t)``, the feedback bounded in norm by ``max_speed`` [m/s];
    with no target, p_t is where the frame is when the task is built (it holds the start)."""

    type_name = "position"
    summary = "a frame's origin to a point: p(q) - p_t = 0"
    keys = {"frame": Key("string", meaning="a frame of the robot description, or a link"),
            "target": Key("vec3", None, "m", "the point, world frame", absent="held at the start"),
            "gain": Key("gain", unit="1/s", meaning="lambda"),
            "max_speed": Key("positive", None, "m/s", "bound on the feedback's norm")}
    target_key = "target"

    @classmethod
    def from_spec(cls, ctx, params, name):
        return cls(ctx.model, params["frame"], params["target"], params["gain"], params["max_speed"], name=name)

    def __init__(self, model: RobotModel, frame: str, target, gain: float, max_speed: float | None = None,
                 name: str | None = None):
        super().__init__(name or f"position {frame}", gain)
        model.frame_spec(frame)  # unknown frames fail here, listing the valid ones
        self.model, self.frame = model, frame
        self.target = model.frame_position(frame) if target is None else as_point(self.name, target)
        self.max_speed = max_speed

    def error(self) -> np.ndarray:
        return self.model.frame_position(self.frame) - self.target

    def compute(self) -> TaskRows:
        J = self.model.frame_jacobian(self.frame)[:3]
        return TaskRows.equality(J, bounded(-self.gain * self.error(), self.max_speed))
