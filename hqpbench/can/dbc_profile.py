"""The ``dbc`` and ``fd`` profiles: hqpbench's DBC protocol (or the user's DBC), one classic
frame per joint or ten joints per 64-byte CAN FD frame, streamed by ``Streamer`` and answered
by ``JointSimulator``."""

from __future__ import annotations

import threading
from dataclasses import replace

from ..exceptions import CanConfigError
from .bus import open_bus
from .joint_sim import JointSimulator
from .profile import CanProfile, Joints
from .protocol import CommandProtocol
from .session import open_recorded, recorder
from .streamer import Streamer
from .timing import bus_budget


def protocol_for(joints: Joints, settings) -> CommandProtocol:
    """The protocol of the settings, checked against the joints' ranges before anything is sent:
    a user's DBC, else the default classic protocol, or with ``fd`` the packed FD one."""
    if settings.bus.fd and not settings.dbc:
        from .fd import PackedProtocol

        return PackedProtocol.default(joints.names, joints.lower, joints.upper, joints.velocity)
    if settings.dbc:
        protocol = CommandProtocol.from_dbc(settings.dbc, joints.names, settings.mapping)
        protocol.check_commands(joints.lower, joints.upper, settings.allow_coarse)
        return protocol
    return CommandProtocol.default(joints.names, joints.lower, joints.upper, joints.velocity)


def cycle_frames(protocol: CommandProtocol, answers: int) -> list[tuple[int, bool]]:
    """(payload bytes, fd) of one cycle: the commands and the SYNC, then ``answers`` state frames."""
    import numpy as np

    out = [(len(payload), protocol.fd) for _, payload in
           protocol.encode_step(0, protocol.mid_positions(), np.zeros(len(protocol.joints)))]
    return out + [(8, False)] * min(answers, len(protocol.joints))


class DbcProfile(CanProfile):
    name = "dbc"
    summary = "hqpbench's DBC protocol (or your DBC): a command frame per joint, a SYNC, joint-state answers"
    reads = ("dbc", "mapping", "fd", "reply_every", "reply_joints", "allow_coarse", "closed_loop", "drive_model",
             "drive_models", "drop_rate", "answer_delay")

    def __init__(self, joints: Joints, settings, dt: float):
        if settings.closed_loop:  # the joints answer every cycle with all their states
            if settings.reply_every not in (None, 1) or settings.reply_joints is not None:
                raise CanConfigError("closed loop: every joint answers every cycle; drop --reply-every / "
                                     "can.reply_every and --reply-joints")
            settings = replace(settings, reply_every=1, reply_joints=None)
        super().__init__(joints, settings, dt)
        self.protocol = protocol_for(joints, self.settings)  # refused here, before any bus opens

    def part(self, indices, settings) -> DbcProfile:
        """Some joints on a bus of their own keep their frames of the whole robot's DBC (ids and
        names): one DBC describes every bus. The FD profile packs anew, ten joints a frame."""
        part = super().part(indices, settings)
        if not part.settings.bus.fd:
            part.protocol = self.protocol.subset(part.joints.names)
        return part

    def budget(self, rate: float, check: bool = True) -> dict:
        """Commands and SYNC, and the answers when the joint side answers every cycle
        (``reply_joints`` of them, default all)."""
        s = self.settings
        answers = (len(self.joints.names) if s.reply_joints is None else s.reply_joints) if s.reply_every == 1 else 0
        advice = "use --profile fd, fewer answers per cycle (reply_joints), a lower rate or a second bus"
        return bus_budget(cycle_frames(self.protocol, answers), rate, self.settings.bus, check,
                          what=f"{self.name}: {len(self.joints.names)} joints", advice=advice)

    def open(self, rate: float | None = None) -> Streamer:
        if rate is not None:  # paced: the bus must carry it
            self.budget(rate)
        recorders = recorder(self.settings.log)  # a bad file name is refused before the bus opens
        bus = open_bus(self.settings.bus)
        try:
            return Streamer(bus, self.protocol, channel=self.settings.bus.channel, recorders=recorders,
                            reply_every=self.settings.reply_every, reply_joints=self.settings.reply_joints,
                            owns_bus=True, keep_states=self.settings.closed_loop)
        except BaseException:
            bus.shutdown()
            raise

    def emulator(self, log: bool = False, fault: tuple | None = None) -> ServingSimulator:
        """Answers every ``reply_every``-th SYNC (0 or None: never) with ``reply_joints`` states."""
        models = self.drive_models()  # refused before the bus opens
        bus = open_recorded(self.settings) if log else open_bus(self.settings.bus)
        s = self.settings
        return ServingSimulator(JointSimulator(bus, self.protocol, reply_every=s.reply_every or None,
                                               reply_joints=s.reply_joints, models=models, dt=self.dt,
                                               seed=s.seed, drop_rate=s.drop_rate, answer_delay=s.answer_delay))


class FdProfile(DbcProfile):
    name = "fd"
    summary = "the DBC protocol on CAN FD: ten joints' commands per 64-byte frame (28 joints: 3 frames and a SYNC)"

    def __init__(self, joints: Joints, settings, dt: float):
        super().__init__(joints, replace(settings, bus=replace(settings.bus, fd=True)), dt)


class ServingSimulator:
    """A JointSimulator serving in a thread on its own bus until ``close`` (then stopped,
    joined and its bus shut down)."""

    def __init__(self, sim: JointSimulator):
        self.sim, self.stats = sim, sim.stats
        self._stop = threading.Event()
        self._thread = threading.Thread(target=sim.run, kwargs={"stop": self._stop}, daemon=True,
                                        name="hqpbench-joint-sim")
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.sim.bus.shutdown()

    def __getattr__(self, name):  # the simulator's state (position, velocity, protocol)
        return getattr(self.sim, name)

    def __enter__(self) -> ServingSimulator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
