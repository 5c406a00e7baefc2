"""Attractor field (eq. 53-54): P_a = K/2 ||p_t - p_h||^2 = 0, one scalar row."""

from __future__ import annotations

import numpy as np

from ..exceptions import TaskError
from ..robot import RobotModel
from .base import Task, TaskRows
from .position_task import as_point


class AttractorTask(Task):
    """``K (p_h - p_t)^T J_h qdot = -clip(lambda P_a, lower, upper)``.

    This is dP_a/dt = -lambda P_a. The paper prints the row as <p_t - p_h | J_h>, which is the
    same equation up to the sign and the factor K that its right-hand side absorbs; hqpbench
    uses the exact derivative. ``lower`` and ``upper`` bound the feedback [m^2/s] (2.5e-5 and
    1e-3 in the paper): the lower bound keeps a minimum attraction near convergence. The point
    may slide freely in the plane orthogonal to p_h p_t, as the paper notes.
    """

    def __init__(self, model: RobotModel, frame: str, target, gain: float, stiffness: float = 2e-2,
                 lower: float | None = None, upper: float | None = None, name: str | None = None):
        super().__init__(name or f"attractor {frame}", gain)
        model.frame_spec(frame)
        if not stiffness > 0:
            raise TaskError(f"task {self.name!r}: stiffness K must be > 0, got {stiffness!r}")
        if lower is not None and upper is not None and not 0 <= lower <= upper:
            raise TaskError(f"task {self.name!r}: need 0 <= lower <= upper, got {lower!r}, {upper!r}")
        self.model, self.frame, self.K = model, frame, float(stiffness)
        self.target = as_point(self.name, target)
        self.lower, self.upper = lower, upper

    def error(self) -> np.ndarray:
        delta = self.model.frame_position(self.frame) - self.target
        return np.array([0.5 * self.K * delta @ delta])

    def compute(self) -> TaskRows:
        delta = self.model.frame_position(self.frame) - self.target
        potential = 0.5 * self.K * delta @ delta
        feedback = self.gain * potential
        if potential > 0:
            feedback = np.clip(feedback, self.lower or 0.0, self.upper if self.upper is not None else np.inf)
        row = self.K * delta @ self.model.frame_jacobian(self.frame)[:3]
        return TaskRows.equality(row[None, :], np.array([-feedback]))
