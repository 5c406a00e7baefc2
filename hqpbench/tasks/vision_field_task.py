"""Vision field (eq. 55-56): keep a point out of a finite cylinder around the optical axis."""

from __future__ import annotations

import numpy as np

from ..exceptions import TaskError
from ..robot import RobotModel
from .base import Task, TaskRows
from .gaze_task import skew
from .keys import Key


class VisionFieldTask(Task):
    """``-n^T (J_h - J_c) qdot <= max(-eps, lambda (d - r))`` (eq. 56), one row.

    d is the distance of the point p_h to the optical axis, n the unit radial vector toward
    p_h, c the foot of the perpendicular on the axis. The paper writes the row with J_h alone
    (a field that does not move); here c moves with the head, so its Jacobian J_c (a point
    fixed on the head) enters too. When the hand is beyond the cylinder's ends (axial
    coordinate outside [0, length]) the row is kept, with a right-hand side that never binds,
    so that the level keeps its shape.
    """

    type_name = "vision_field"
    summary = "a frame kept out of a cylinder around the camera's optical axis (Section VI-C)"
    keys = {"frame": Key("string", meaning="the frame kept out"),
            "radius": Key("positive", unit="m", meaning="of the cylinder around the optical axis"),
            "gain": Key("gain", unit="1/s", meaning="lambda"),
            "epsilon": Key("nonnegative", 5e-5, "m/s", "inside the field, the least speed it is pushed out at"),
            "length": Key("positive", 2.0, "m", "of the cylinder along the axis")}

    @classmethod
    def from_spec(cls, ctx, params, name):
        p = params
        return cls(ctx.model, p["frame"], p["radius"], p["gain"], p["epsilon"], p["length"], name=name)

    @classmethod
    def scene_items(cls, params, name, camera):
        items = super().scene_items(params, name, camera)
        if camera is not None:
            items["frames"].append(camera.frame)
            items["vision_fields"] = [{"task": name, "frame": params["frame"], "camera": camera.frame,
                                       "axis": camera.axis.tolist(), "radius": params["radius"],
                                       "length": params["length"]}]
        return items

    kind = "inequality"
    INACTIVE = 1.0  # [m/s] right-hand side of the row outside the cylinder: never binding

    def __init__(self, model: RobotModel, frame: str, radius: float, gain: float, epsilon: float = 5e-5,
                 length: float = 2.0, name: str | None = None):
        super().__init__(name or f"vision field {frame}", gain)
        model.frame_spec(frame)
        camera = model.description.camera
        if camera is None:
            raise TaskError(f"task {self.name!r}: the robot description has no camera")
        if not radius > 0 or not length > 0 or not epsilon >= 0:
            raise TaskError(f"task {self.name!r}: need radius > 0, length > 0, epsilon >= 0")
        self.model, self.frame, self.camera = model, frame, camera
        self.radius, self.length, self.epsilon = float(radius), float(length), float(epsilon)

    def _geometry(self):
        o, rot = self.model.frame_pose(self.camera.frame)
        u = rot @ self.camera.axis
        p = self.model.frame_position(self.frame)
        s = float((p - o) @ u)
        radial = p - o - s * u
        d = float(np.linalg.norm(radial))
        n = radial / d if d > 1e-12 else np.cross(u, [0.0, 0.0, 1.0])
        return o, u, p, s, d, n

    def error(self) -> np.ndarray:
        """r - d: positive when the point is closer to the axis than the radius."""
        *_, d, _ = self._geometry()
        return np.array([self.radius - d])

    def measures(self) -> tuple[float, float]:
        """Residual max(0, r - d) and margin d - r inside the cylinder's extent; beyond its ends
        the field does not apply: residual 0, margin nan."""
        *_, s, d, _ = self._geometry()
        if not 0.0 <= s <= self.length:
            return 0.0, float("nan")
        return float(max(self.radius - d, 0.0)), float(d - self.radius)

    def compute(self) -> TaskRows:
        o, u, p, s, d, n = self._geometry()
        J_h = self.model.frame_jacobian(self.frame)[:3]
        J_cam = self.model.frame_jacobian(self.camera.frame)
        J_c = J_cam[:3] - skew(s * u) @ J_cam[3:]  # the axis point c = o + s u, fixed on the head
        row = -n @ (J_h - J_c)
        if 0.0 <= s <= self.length:
            rhs = max(-self.epsilon, self.gain * (d - self.radius))
        else:
            rhs = self.INACTIVE
        return TaskRows.inequality(row[None, :], np.array([rhs]))
