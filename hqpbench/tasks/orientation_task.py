"""Orientation and full pose of a frame; with no target, the pose at the start is held
(the paper's feet constraints)."""

from __future__ import annotations

import numpy as np

from ..exceptions import TaskError
from ..robot import RobotModel
from ..robot.description import rpy_matrix
from ..robot.rotations import rotation_vector
from .base import Task, TaskRows, bounded
from .keys import Key
from .position_task import as_point


def rotation_error(rotation: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World-frame rotation vector of R R_t^T (zero at the target)."""
    return rotation_vector(rotation @ target.T)


def as_rotation(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape == (3,):
        return rpy_matrix(arr)
    if arr.shape != (3, 3) or not np.allclose(arr @ arr.T, np.eye(3), atol=1e-6):
        raise TaskError(f"task {name!r}: orientation target must be roll-pitch-yaw (3 numbers) or a rotation matrix")
    return arr


class OrientationTask(Task):
    """``J_w qdot = -lambda log(R R_t^T)``, feedback bounded by ``max_rate`` [rad/s]."""

    type_name = "orientation"
    summary = "a frame's orientation: log(R R_t^T) = 0"
    keys = {"frame": Key("string", meaning="a frame of the robot description, or a link"),
            "target": Key("vec3", None, "rad", "roll, pitch, yaw (R = Rz Ry Rx), world frame",
                          absent="held at the start"),
            "gain": Key("gain", unit="1/s", meaning="lambda"),
            "max_rate": Key("positive", None, "rad/s", "bound on the feedback's norm")}

    @classmethod
    def from_spec(cls, ctx, params, name):
        return cls(ctx.model, params["frame"], params["target"], params["gain"], params["max_rate"], name=name)

    def __init__(self, model: RobotModel, frame: str, target=None, gain: float = 1.0, max_rate: float | None = None,
                 name: str | None = None):
        super().__init__(name or f"orientation {frame}", gain)
        model.frame_spec(frame)
        self.model, self.frame, self.max_rate = model, frame, max_rate
        self.target = model.frame_pose(frame)[1] if target is None else as_rotation(self.name, target)

    def error(self) -> np.ndarray:
        return rotation_error(self.model.frame_pose(self.frame)[1], self.target)

    def compute(self) -> TaskRows:
        J = self.model.frame_jacobian(self.frame)[3:]
        return TaskRows.equality(J, bounded(-self.gain * self.error(), self.max_rate))


class PoseTask(Task):
    """Position and orientation of a frame (six rows); no target holds the starting pose."""

    type_name = "pose"
    summary = "a frame's position and orientation (six rows)"
    keys = {"frame": Key("string", meaning="a frame of the robot description, or a link"),
            "position": Key("vec3", None, "m", "world frame", absent="held at the start"),
            "orientation": Key("vec3", None, "rad", "roll, pitch, yaw (R = Rz Ry Rx)", absent="held at the start"),
            "gain": Key("gain", unit="1/s", meaning="lambda")}
    target_key = "position"

    @classmethod
    def from_spec(cls, ctx, params, name):
        return cls(ctx.model, params["frame"], params["position"], params["orientation"], params["gain"], name=name)

    def __init__(self, model: RobotModel, frame: str, position=None, orientation=None, gain: float = 1.0,
                 name: str | None = None):
        super().__init__(name or f"pose {frame}", gain)
        model.frame_spec(frame)
        self.model, self.frame = model, frame
        pos, rot = model.frame_pose(frame)
        self.position = pos if position is None else as_point(self.name, position)
        self.rotation = rot if orientation is None else as_rotation(self.name, orientation)

    def error(self) -> np.ndarray:
        pos, rot = self.model.frame_pose(self.frame)
        return np.concatenate([pos - self.position, rotation_error(rot, self.rotation)])

    def compute(self) -> TaskRows:
        return TaskRows.equality(self.model.frame_jacobian(self.frame), -self.gain * self.error())
