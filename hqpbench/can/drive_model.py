"""What an emulated joint does with its commands: a drive model applied at every SYNC.

Per joint, in this order each cycle (period dt):
1. dead time: the command used is the one received ``dead_time`` cycles before;
2. backlash: the load follows the motor only once the gap of ``backlash`` [rad] is taken up;
3. first-order lag: y_k+1 = y_k + (1 - exp(-dt / time_constant)) (u - y_k), exact for a
   command held over the period (time_constant 0: the command itself);
4. velocity and acceleration limits [rad/s, rad/s^2] on the step taken;
5. the measurement: seeded Gaussian noise of ``noise`` [rad] standard deviation, then the
   encoder's quantisation to ``quantum`` [rad].

The default is ideal (every value 0 or infinite): the joint takes its command at the SYNC and
reports it, hqpbench's behaviour before drive models. A fault at a given cycle is the CiA 402
emulator's (``--fault``); see docs/can.md.
"""

from __future__ import annotations

import fnmatch
import math
from collections import deque
from dataclasses import dataclass, fields

import numpy as np

from ..exceptions import CanConfigError


@dataclass(frozen=True)
class DriveModel:
    time_constant: float = 0.0  # [s] first-order lag; 0: none
    dead_time: int = 0  # [cycles] before a command acts
    max_velocity: float = math.inf  # [rad/s]
    max_acceleration: float = math.inf  # [rad/s^2]
    quantum: float = 0.0  # [rad] encoder quantisation of the measured position; 0: none
    noise: float = 0.0  # [rad] standard deviation of the measurement noise
    backlash: float = 0.0  # [rad] the gap taken up before the load moves

    @property
    def ideal(self) -> bool:
        return self == DriveModel()

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_dict(cls, data: dict, where: str) -> DriveModel:
        unknown = sorted(set(data) - set(cls.keys()))
        if unknown:
            raise CanConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(cls.keys())}")
        values = {}
        for key, value in data.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
                raise CanConfigError(f"{where}.{key}: expected a number >= 0, got {value!r}")
            values[key] = int(value) if key == "dead_time" else float(value)
        if values.get("dead_time", 0) != data.get("dead_time", 0):
            raise CanConfigError(f"{where}.dead_time: a whole number of cycles, got {data['dead_time']!r}")
        return cls(**values)


def models_for(joints: list[str], default: dict | None, per_joint: dict | None, where: str = "can") -> list[DriveModel]:
    """One model per joint: ``default`` (``can.drive_model``), then the first pattern of
    ``per_joint`` (``can.drive_models``: fnmatch pattern -> keys over the default) a joint matches."""
    base = dict(default or {})
    DriveModel.from_dict(base, f"{where}.drive_model")  # one message for a bad default
    patterns = dict(per_joint or {})
    for pattern in patterns:
        if not any(fnmatch.fnmatchcase(j, pattern) for j in joints):
            raise CanConfigError(f"{where}.drive_models: {pattern!r} matches no joint (joints: "
                                 f"{', '.join(joints[:6])}{' ...' if len(joints) > 6 else ''})")
    out = []
    for joint in joints:
        match = next((p for p in patterns if fnmatch.fnmatchcase(joint, p)), None)
        out.append(DriveModel.from_dict({**base, **(patterns[match] if match else {})},
                                        f"{where}.drive_models[{match!r}]" if match else f"{where}.drive_model"))
    return out


class Drives:
    """The state of every joint's drive model: ``step(commands, dt)`` -> measured positions."""

    def __init__(self, models: list[DriveModel], initial, seed: int = 0):
        self.models = list(models)
        n = len(self.models)
        self.position = np.array(initial, dtype=float).reshape(n)  # the load's true position
        self.motor = self.position.copy()  # the motor side of the backlash
        self.velocity = np.zeros(n)
        self._queues = [deque([float(p)] * m.dead_time) for m, p in zip(self.models, self.position)]
        self._rng = np.random.default_rng(seed)
        self.ideal = all(m.ideal for m in self.models)

    def step(self, commands, dt: float) -> np.ndarray:
        """Apply one cycle's commands [rad]; the measured positions [rad] after it."""
        commands = np.asarray(commands, dtype=float)
        if self.ideal:
            self.velocity = (commands - self.position) / dt
            self.position = commands.copy()
            return self.position.copy()
        measured = np.empty(len(self.models))
        for i, m in enumerate(self.models):
            u = commands[i]
            if m.dead_time:
                self._queues[i].append(u)
                u = self._queues[i].popleft()
            target = u if m.time_constant <= 0 else \
                self.motor[i] + (1.0 - math.exp(-dt / m.time_constant)) * (u - self.motor[i])
            v = (target - self.motor[i]) / dt
            if math.isfinite(m.max_acceleration):
                v = min(max(v, self.velocity[i] - m.max_acceleration * dt), self.velocity[i] + m.max_acceleration * dt)
            if math.isfinite(m.max_velocity):
                v = min(max(v, -m.max_velocity), m.max_velocity)
            self.velocity[i] = v
            self.motor[i] += v * dt
            gap = self.motor[i] - self.position[i]
            if abs(gap) > m.backlash / 2:  # the load is pushed once the gap is taken up
                self.position[i] = self.motor[i] - math.copysign(m.backlash / 2, gap)
            y = self.position[i] + (self._rng.normal(0.0, m.noise) if m.noise > 0 else 0.0)
            measured[i] = round(y / m.quantum) * m.quantum if m.quantum > 0 else y
        return measured
