"""The CoM ground projection: inside the support polygon (inequality) or at a point (equality)."""

from __future__ import annotations

import numpy as np

from ..exceptions import TaskError
from ..robot import RobotModel
from .base import Task, TaskRows
from .keys import Key
from .position_task import as_point


def _turn(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise hull of 2-D points (Andrew's monotone chain)."""
    pts = sorted(map(tuple, np.asarray(points, dtype=float)))

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and _turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def support_polygon(model: RobotModel, soles=None) -> np.ndarray:
    """World (x, y) hull of the sole polygons at the model's current configuration."""
    soles = soles or list(model.description.soles)
    if not soles:
        raise TaskError("the robot description has no soles: the support polygon is unknown")
    vertices = []
    for sole in soles:
        if sole not in model.description.soles:
            raise TaskError(f"unknown sole {sole!r}; valid soles: {', '.join(model.description.soles)}")
        pos, rot = model.frame_pose(sole)
        local = model.description.soles[sole]
        vertices.append((pos + (np.c_[local, np.zeros(len(local))] @ rot.T))[:, :2])
    return convex_hull(np.vstack(vertices))


class ComPolygonTask(Task):
    """``a_i^T J_xy qdot <= lambda (beta_i - margin - a_i^T c_xy)`` for each hull edge
    a_i^T x <= beta_i of the support polygon, taken at the start (the feet are held)."""

    type_name = "com"
    summary = "the centre of mass over the support polygon (polygon) or at a point (point)"
    keys = {"gain": Key("gain", unit="1/s", meaning="lambda"),
            "mode": Key("com_mode", "polygon", "", "polygon: an inequality; point: an equality"),
            "margin": Key("nonnegative", 0.0, "m", "kept inside the polygon"),
            "target": Key("vec2", None, "m", "point mode: x, y", absent="held at the start (point mode)"),
            "soles": Key("strings", None, "", "the soles of the polygon", absent="every sole of the robot")}

    @classmethod
    def from_spec(cls, ctx, params, name):
        if params["mode"] == "polygon":
            return cls(ctx.model, params["gain"], params["margin"], soles=params["soles"], name=name)
        return ComPointTask(ctx.model, params["gain"], params["target"], name=name)

    kind = "inequality"

    def __init__(self, model: RobotModel, gain: float, margin: float = 0.0, soles=None, name: str | None = None):
        super().__init__(name or "com in support polygon", gain)
        self.model = model
        hull = support_polygon(model, soles)
        edges = np.roll(hull, -1, axis=0) - hull
        normals = np.c_[edges[:, 1], -edges[:, 0]]  # outward for a counter-clockwise hull
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        self.polygon, self.normals = hull, normals
        self.offsets = np.einsum("ij,ij->i", normals, hull) - margin
        if np.any(self.normals @ model.com()[:2] > self.offsets + 1e-9):
            raise TaskError(f"task {self.name!r}: the initial CoM projection is outside the support polygon "
                            f"shrunk by margin {margin} m")

    def error(self) -> np.ndarray:
        return self.normals @ self.model.com()[:2] - self.offsets

    def compute(self) -> TaskRows:
        J = self.model.com_jacobian()[:2]
        return TaskRows.inequality(self.normals @ J, -self.gain * self.error())


class ComPointTask(Task):
    """``J_xy qdot = -lambda (c_xy - target)``; no target holds the starting projection."""

    def __init__(self, model: RobotModel, gain: float, target=None, name: str | None = None):
        super().__init__(name or "com at point", gain)
        self.model = model
        self.target = model.com()[:2].copy() if target is None else as_point(self.name, target, size=2)

    def error(self) -> np.ndarray:
        return self.model.com()[:2] - self.target

    def compute(self) -> TaskRows:
        return TaskRows.equality(self.model.com_jacobian()[:2], -self.gain * self.error())
