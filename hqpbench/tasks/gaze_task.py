"""Gaze (eq. 51-52): the optical axis ov points at the target p_t, ov x op_t = 0 with ov . op_t >= 0."""

from __future__ import annotations

import numpy as np

from ..exceptions import TaskError
from ..robot import RobotModel
from .base import Task, TaskRows, bounded
from .keys import Key
from .position_task import as_point


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class GazeTask(Task):
    """``[op_t x (ov x J_w) - ov x J_o] qdot = -lambda (ov x op_t)`` (eq. 52), the feedback
    bounded in norm by ``max_rate`` [m^2/s] (4e-4 in the paper).

    ov is the camera's optical axis scaled to ``axis_length`` [m] (a vector "ahead of o"); the
    error ov x op_t then has units of m^2, as the paper's bound does.
    """

    type_name = "gaze"
    summary = "the camera's axis through a point"
    keys = {"target": Key("vec3", unit="m", meaning="the point looked at, world frame"),
            "gain": Key("gain", unit="1/s", meaning="lambda"),
            "max_rate": Key("positive", None, "m^2/s", "bound on the feedback's norm (the paper's 4e-4)"),
            "axis_length": Key("positive", 1.0, "m", "length of the optical axis ov; the error ov x op_t is in m^2")}

    @classmethod
    def from_spec(cls, ctx, params, name):
        return cls(ctx.model, params["target"], params["gain"], params["max_rate"], params["axis_length"], name=name)

    @classmethod
    def scene_items(cls, params, name, camera):
        if camera is None:
            return {}
        return {"frames": [camera.frame], "gaze": [{"task": name, "target": [float(v) for v in params["target"]],
                                                    "camera": camera.frame, "axis": camera.axis.tolist(),
                                                    "axis_length": params["axis_length"]}]}

    def __init__(self, model: RobotModel, target, gain: float, max_rate: float | None = None,
                 axis_length: float = 1.0, camera: str | None = None, name: str | None = None):
        super().__init__(name or "gaze", gain)
        described = model.description.camera
        if camera is None and described is None:
            raise TaskError(f"task {self.name!r}: the robot description has no camera; add camera: "
                            "{frame: ..., axis: [...]} to it")
        self.model = model
        self.frame = camera or described.frame
        model.frame_spec(self.frame)
        self.axis_local = described.axis if described is not None else np.array([1.0, 0.0, 0.0])
        self.axis_length = float(axis_length)
        self.target = as_point(self.name, target)
        self.max_rate = max_rate

    def _geometry(self):
        o, rot = self.model.frame_pose(self.frame)
        return o, self.axis_length * (rot @ self.axis_local), self.target - o

    def error(self) -> np.ndarray:
        _, ov, op = self._geometry()
        return skew(ov) @ op  # ov x op_t (np.cross costs 15 us on 3-vectors, this 2)

    def residual(self) -> float:
        _, ov, op = self._geometry()
        if ov @ op < 0:  # looking away: ov x op_t can vanish, the task is not met
            return float(np.linalg.norm(ov) * np.linalg.norm(op))
        return float(np.linalg.norm(skew(ov) @ op))

    def measures(self) -> tuple[float, float]:
        # what a run records is the residual above, looking away included (not ||ov x op_t||)
        return self.residual(), float("nan")

    def compute(self) -> TaskRows:
        o, ov, op = self._geometry()
        J = self.model.frame_jacobian(self.frame)
        J_o, J_w = J[:3], J[3:]
        ov_x = skew(ov)
        A = skew(op) @ ov_x @ J_w - ov_x @ J_o
        return TaskRows.equality(A, bounded(-self.gain * (ov_x @ op), self.max_rate))
