"""Posture: selected joints toward reference values, J = selection, qdot_i = -lambda (q - q_ref)_i."""

from __future__ import annotations

import numpy as np

from ..robot import RobotModel
from .base import Task, TaskRows
from .keys import Key


class PostureTask(Task):
    """``qdot_i = -lambda (q - q_ref)_i`` on the selected joints (every actuated one by default)."""

    type_name = "posture"
    summary = "joints to a reference posture"
    keys = {"gain": Key("gain", unit="1/s", meaning="lambda"),
            "reference": Key("posture", "half_sitting", "", "the posture"),
            "joints": Key("strings", None, "", "the joints it acts on", absent="every joint")}

    @classmethod
    def from_spec(cls, ctx, params, name):
        return cls(ctx.model, ctx.posture(params["reference"]), params["gain"], params["joints"], name=name)

    def __init__(self, model: RobotModel, reference: np.ndarray, gain: float, joints=None, name: str | None = None):
        super().__init__(name or "posture", gain)
        self.model = model
        self.reference = np.array(model.check_configuration(reference, check_limits=False))
        if joints is None:
            joints = model.joint_names[model.n_virtual:]
        self.index = np.array([model.joint_index(j) for j in joints], dtype=int)
        self._A = np.zeros((len(self.index), model.nq))
        self._A[np.arange(len(self.index)), self.index] = 1.0

    def error(self) -> np.ndarray:
        return self.model.q[self.index] - self.reference[self.index]

    def compute(self) -> TaskRows:
        return TaskRows.equality(self._A, -self.gain * self.error())
