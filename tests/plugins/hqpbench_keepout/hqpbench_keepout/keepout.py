"""A frame kept out of a half-space: n . p(q) <= offset, an inequality task (ODI, eq. 17)."""

import numpy as np

from hqpbench.tasks import Task, TaskRows
from hqpbench.tasks.keys import Key


class KeepOutTask(Task):
    """``n' J_p qdot <= -lambda (n' p - offset)``: the frame's origin stays where n' p <= offset."""

    kind = "inequality"
    type_name = "keep_out"
    summary = "a frame's origin kept on one side of a plane: n . p <= offset"
    keys = {"frame": Key("string", meaning="a frame of the robot description, or a link"),
            "normal": Key("vec3", unit="", meaning="the plane's normal, pointing into the forbidden side"),
            "offset": Key("number", unit="m", meaning="n . p on the plane"),
            "gain": Key("gain", unit="1/s", meaning="lambda")}

    def __init__(self, model, frame, normal, offset, gain, name=None):
        super().__init__(name or f"keep_out {frame}", gain)
        model.frame_spec(frame)  # an unknown frame is refused here, with the valid ones
        n = np.asarray(normal, dtype=float)
        self.model, self.frame, self.normal, self.offset = model, frame, n / np.linalg.norm(n), float(offset)

    @classmethod
    def from_spec(cls, ctx, params, name):
        return cls(ctx.model, params["frame"], params["normal"], params["offset"], params["gain"], name=name)

    @classmethod
    def check(cls, params):
        if not np.linalg.norm(params["normal"]) > 0:
            return "normal", "the normal must not be zero"
        return None

    @classmethod
    def scene_items(cls, params, name, camera):
        return {"frames": [params["frame"]],
                "markers": [{"task": name, "kind": "plane", "normal": [float(v) for v in params["normal"]],
                             "offset": float(params["offset"])}]}

    def error(self):
        return np.array([self.normal @ self.model.frame_position(self.frame) - self.offset])

    def compute(self):
        J = self.model.frame_jacobian(self.frame)[:3]
        return TaskRows.inequality((self.normal @ J)[None, :], -self.gain * self.error())
