"""What a CAN profile is: one way of carrying a robot's joint commands on a bus, and its emulator.

A profile is a class (hqpbench's ``dbc``, ``fd`` and ``cia402``, or a plugin's, entry-point
group ``hqpbench.can_profiles``). Made for a robot's joints, its settings and the control
period, it answers five questions, the same in every command (``run --can``, ``stream``,
``joint-sim``, ``bench can``):

- ``budget(rate)``: the worst-case bus load of one cycle at ``rate`` (``timing.bus_budget``),
  refused above the bound before any bus opens;
- ``open(rate)``: a started ``Link`` on a bus of its own (the streaming side: a DBC streamer,
  a CANopen master), which sends a step, replays a trajectory, waits for the answers, keeps
  ``StreamStats`` and closes;
- ``emulator(...)``: the joints' side, serving on a bus of its own until closed (a thread or
  a notifier), with ``stats.summary()`` and ``stats.cycles``;
- ``reads``: the settings it reads beyond the bus; any other given is refused, one line;
- ``emulator_options``: the emulator options (``fault``, ``dt``) it takes beyond the settings.

The version of this interface is ``PROTOCOL``; a plugin declaring another is left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from ..exceptions import CanConfigError

PROTOCOLS = (1,)

#: the settings a profile may read beyond the bus, each with the options that set it
SETTING_NAMES = {"dbc": "--dbc / can.dbc", "mapping": "can.mapping", "fd": "--fd / can.fd",
                 "reply_every": "--reply-every / can.reply_every", "eds": "--eds / can.eds",
                 "drives": "can.drives", "allow_coarse": "can.allow_coarse", "reply_joints": "--reply-joints",
                 "closed_loop": "--closed-loop / can.closed_loop", "drive_model": "can.drive_model",
                 "drive_models": "can.drive_models", "drop_rate": "can.drop_rate", "answer_delay": "can.answer_delay",
                 "fault": "can.fault"}


@dataclass(frozen=True)
class Joints:
    """The joints a profile carries: names and limits [rad, rad/s], in the run's order."""

    names: list[str]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray

    @classmethod
    def of_trajectory(cls, traj) -> Joints:
        return cls(list(traj.joints), np.asarray(traj.lower, float), np.asarray(traj.upper, float),
                   np.asarray(traj.velocity_limit, float))


class Link(Protocol):
    """The streaming side of a profile (what ``CanProfile.open`` returns)."""

    stats: object  # StreamStats

    def send_step(self, step: int, positions, velocities, pacer=None) -> None: ...
    def replay(self, trajectory, speed: float | None = 1.0, cycles: int | None = None,
               period: float | None = None): ...
    def wait_for_answers(self, timeout: float = 2.0) -> None: ...
    def close(self) -> None: ...


class Emulator(Protocol):
    """The joints' side of a profile (what ``CanProfile.emulator`` returns), already serving."""

    stats: object  # .cycles, .summary()

    def close(self) -> None: ...


class CanProfile:
    """Base of every CAN profile; subclasses set the class attributes and the three methods."""

    PROTOCOL: ClassVar[int] = 1
    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""  # one line for --help and docs
    reads: ClassVar[tuple[str, ...]] = ()  # keys of SETTING_NAMES this profile reads
    emulator_options: ClassVar[tuple[str, ...]] = ()  # of "fault", "dt"
    emulator_name: ClassVar[str] = "joint emulator"  # its first line says "<emulator_name> for N joints on ..."
    #: bench can runs the emulator in a second process (CANopen stacks share one GIL badly)
    emulator_in_process: ClassVar[bool] = True

    def __init__(self, joints: Joints, settings, dt: float):
        self.joints, self.settings, self.dt = joints, settings, dt

    @classmethod
    def check_settings(cls, settings) -> None:
        """Refuse the settings this profile does not read (one CanConfigError, exit 2)."""
        unread = [key for key in SETTING_NAMES if key not in cls.reads and _given(key, _value(settings, key))]
        if unread:
            from .profiles import readers_of

            others = readers_of(unread[0])
            unread = [SETTING_NAMES[key] for key in unread]
            raise CanConfigError(f"{', '.join(unread)}: not read by the {cls.name} profile; drop it"
                                 + (f" or use --profile {' / '.join(others)}" if others else ""))

    def drive_models(self):
        """The emulator's drive model of every joint (``can.drive_model`` and ``drive_models``)."""
        from .drive_model import models_for

        return models_for(list(self.joints.names), self.settings.drive_model, self.settings.drive_models)

    def part(self, indices, settings) -> CanProfile:
        """This profile for some of its joints (``indices``) on a bus of their own (``can.buses``,
        ``settings`` naming that bus); by default made anew for those joints."""
        j = self.joints
        sub = Joints([j.names[i] for i in indices], j.lower[indices], j.upper[indices], j.velocity[indices])
        return type(self)(sub, settings, self.dt)

    def budget(self, rate: float, check: bool = True) -> dict:
        raise NotImplementedError

    def open(self, rate: float | None = None) -> Link:
        raise NotImplementedError

    def emulator(self, log: bool = False, fault: tuple | None = None) -> Emulator:
        """Serving until closed; ``log``: its own frames to ``settings.log`` (when it is the
        command's own side, as in joint-sim); ``fault``: (node, cycle, kind) where supported."""
        raise NotImplementedError


def _value(settings, key: str):
    return settings.bus.fd if key == "fd" else getattr(settings, key, None)


def _given(key: str, value) -> bool:
    if key == "reply_every":
        return value not in (None, 1)
    return bool(value)
