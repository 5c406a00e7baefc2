"""What a task type declares about its parameters: each key's kind of value, default, unit and
meaning. The experiment loader validates a file against these declarations (one line naming
the key and the valid forms), ``hqpbench schema`` and the docs' table print them, and a
plugin's task type declares its keys the same way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()  # the default of a key the file must give

POSTURE_FORMS = "half_sitting, neutral, or {base: half_sitting or neutral, joints: {JOINT: value [rad or m]}}"
#: every kind of value a key can take, and its valid forms (for the table and the messages)
KIND_FORMS = {
    "string": "text", "vec3": "[x, y, z], each within +-1000", "vec2": "[x, y], each within +-1000",
    "gain": "number in (0, 1/dt] [1/s]", "positive": "number > 0", "nonnegative": "number >= 0",
    "number": "a finite number", "boolean": "true or false", "strings": "list of names",
    "com_mode": "polygon or point", "pairs": "list of [link, link or obstacle]", "posture": POSTURE_FORMS,
}


@dataclass(frozen=True)
class Key:
    """One parameter of a task type in an experiment file."""

    kind: str  # one of KIND_FORMS
    default: Any = REQUIRED
    unit: str = ""  # e.g. "m", "1/s"
    meaning: str = ""
    absent: str | None = None  # what leaving the key out means, where the default does not say it

    @property
    def required(self) -> bool:
        return self.default is REQUIRED


@dataclass(frozen=True)
class BuildContext:
    """What a task type is built from, besides its validated parameters: the robot model at the
    initial posture, the collision world with the obstacles, the control period, and the
    experiment's postures by name (``posture(spec)`` -> q)."""

    model: Any  # robot.RobotModel
    world: Any  # robot.CollisionWorld
    dt: float
    posture: Any = None  # callable(spec) -> np.ndarray
