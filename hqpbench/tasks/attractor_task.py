"""Attractor field (eq. 53-54): P_a = K/2 ||p_t - p_h||^2 = 0, one scalar row."""

from __future__ import annotations

import numpy as np

from ..exceptions import TaskError
from ..robot import RobotModel
from .base import Task, TaskRows
from .keys import Key
from .position_task import as_point


class AttractorTask(Task):
    """``K (p_h - p_t)^T J_h qdot = -clip(lambda P_a, lower, upper)``: dP_a/dt = -clip(lambda P_a).

    The paper prints eq. 54 as ``<p_t - p_h | J_h> qdot = -lambda P_a``. Its sign pushes the
    hand away (fixed here), and its row lacks the factor K of the derivative of P_a. With the
    same lambda and bounds, this row therefore moves the hand 1/K times as fast as the printed
    one (50x for K = 2e-2). Equivalently, it is the printed equation with lambda and both bounds
    divided by K. A declared deviation: with the printed row and the paper's bounds, the hand
    would need minutes to arrive, while the paper's Fig. 9 shows it converge. ``lower`` and
    ``upper`` bound the feedback [m^2/s] (2.5e-5 and 1e-3 in the paper). The lower bound keeps a
    minimum attraction near convergence. The point may slide freely in the plane orthogonal to
    p_h p_t, as the paper notes.

    ``normalize``: the same equation divided by K |p_h - p_t| > 0, ``u^T J_h qdot = -s`` with u
    the unit vector from the target to the hand. A single equality row keeps its solution set
    when it is scaled, but the level's regularisation (eq. 49) does not. The exact row vanishes
    at the target, so a rho of the paper's order stalls the hand centimetres short. The
    normalised row keeps the size of a position row. The speed s = clip(lambda P_a) / (K |.|)
    is capped by ``max_speed`` [m/s] and by lambda |p_h - p_t|. Near the target the hand then
    converges as a position task with the same gain. Without the caps the lower bound would ask
    for a speed that grows without limit as the hand arrives, and the command chattered (a
    total variation of qdot of 140 rad/s over Scenario 2 with a cap of 10 |.|, 2.2 with
    lambda |.|). So with ``normalize`` the lower bound acts only while lambda |.| exceeds it.
    """

    type_name = "attractor"
    summary = "the paper's attractor field P_a = K/2 ||p_t - p_h||^2 = 0, its feedback clipped (eq. 53-54)"
    keys = {"frame": Key("string", meaning="a frame of the robot description, or a link"),
            "target": Key("vec3", unit="m", meaning="the object, world frame"),
            "gain": Key("gain", unit="1/s", meaning="lambda"),
            "stiffness": Key("positive", 2e-2, "", "K of the potential"),
            "lower": Key("nonnegative", None, "m^2/s", "least feedback (the paper's 2.5e-5)"),
            "upper": Key("positive", None, "m^2/s", "greatest feedback (the paper's 1e-3)"),
            "normalize": Key("boolean", False, "", "the row divided by K |p_h - p_t|"),
            "max_speed": Key("positive", None, "m/s", "bound on the feedback's norm")}
    target_key = "target"

    @classmethod
    def from_spec(cls, ctx, params, name):
        p = params
        return cls(ctx.model, p["frame"], p["target"], p["gain"], p["stiffness"], p["lower"], p["upper"], name=name,
                   normalize=p["normalize"], max_speed=p["max_speed"])

    @classmethod
    def check(cls, params):
        if params["lower"] is not None and params["upper"] is not None and params["lower"] > params["upper"]:
            return "lower", f"lower ({params['lower']}) must not exceed upper ({params['upper']})"
        return None

    def __init__(self, model: RobotModel, frame: str, target, gain: float, stiffness: float = 2e-2,
                 lower: float | None = None, upper: float | None = None, name: str | None = None,
                 normalize: bool = False, max_speed: float | None = None):
        super().__init__(name or f"attractor {frame}", gain)
        model.frame_spec(frame)
        if not stiffness > 0:
            raise TaskError(f"task {self.name!r}: stiffness K must be > 0, got {stiffness!r}")
        if lower is not None and upper is not None and not 0 <= lower <= upper:
            raise TaskError(f"task {self.name!r}: need 0 <= lower <= upper, got {lower!r}, {upper!r}")
        if max_speed is not None and not max_speed > 0:
            raise TaskError(f"task {self.name!r}: max_speed must be > 0 [m/s], got {max_speed!r}")
        self.model, self.frame, self.K = model, frame, float(stiffness)
        self.target = as_point(self.name, target)
        self.lower, self.upper = lower, upper
        self.normalize, self.max_speed = bool(normalize), max_speed

    def error(self) -> np.ndarray:
        delta = self.model.frame_position(self.frame) - self.target
        return np.array([0.5 * self.K * delta @ delta])

    def feedback(self, potential: float) -> float:
        """clip(lambda P_a, lower, upper) [m^2/s], 0 at the target."""
        feedback = self.gain * potential
        if potential > 0:
            feedback = np.clip(feedback, self.lower or 0.0, self.upper if self.upper is not None else np.inf)
        return float(feedback)

    def compute(self) -> TaskRows:
        delta = self.model.frame_position(self.frame) - self.target
        potential = 0.5 * self.K * delta @ delta
        jacobian = self.model.frame_jacobian(self.frame)[:3]
        if not self.normalize:
            return TaskRows.equality((self.K * delta @ jacobian)[None, :], np.array([-self.feedback(potential)]))
        distance = float(np.linalg.norm(delta))
        if distance < 1e-12:  # at the target: hold it
            return TaskRows.equality(np.zeros((1, jacobian.shape[1])), np.zeros(1))
        speed = self.feedback(potential) / (self.K * distance)
        speed = min(speed, self.gain * distance, self.max_speed if self.max_speed is not None else np.inf)
        return TaskRows.equality((delta / distance @ jacobian)[None, :], np.array([-speed]))
