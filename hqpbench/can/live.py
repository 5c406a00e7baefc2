"""Streaming while a run computes, and the joint emulator beside a stream in this process.

``LiveStream`` is the control loop's step callback (``run_experiment(on_step=...)``): it sends
the actuated joints of q_k+1 and qdot_k, paced at dt / speed. It knows nothing of the loop but
the ``StepInfo`` fields it reads, so any loop (or script) can drive it. ``emulator_beside``
runs a ``JointSimulator`` in a thread on a bus of its own, for the virtual bus.
"""

from __future__ import annotations

import contextlib
import threading

from .bus import BusConfig, open_bus
from .joint_sim import JointSimulator
from .protocol import CommandProtocol
from .session import CanSettings, bus_budget, open_recorded, open_streamer, protocol_for
from .streamer import Pacer, Streamer


class LiveStream:
    """Sends each step's joint commands as the loop computes it (the loop's ``on_step``)."""

    def __init__(self, streamer: Streamer, pacer: Pacer, first: int, count: int):
        self.streamer, self.pacer, self.cols = streamer, pacer, slice(first, first + count)

    @classmethod
    def open(cls, joints, lower, upper, velocity, first_column: int, settings: CanSettings, dt: float) -> LiveStream:
        """Check the protocol and open the bus before the run starts, so that a refused mapping or a
        missing interface costs no computation. ``first_column``: the first actuated q column.
        The cia402 profile also brings every drive to "operation enabled" first."""
        pacer = Pacer(None if settings.speed is None else dt / settings.speed)
        if settings.profile == "cia402":
            master = open_cia402(joints, settings, dt, rate=None if settings.speed is None else settings.speed / dt)
            return cls(master, pacer, first_column, len(joints))
        protocol = protocol_for(joints, lower, upper, velocity, settings)
        if settings.speed is not None:  # paced: the bus must carry it
            bus_budget(protocol, settings, settings.speed / dt)
        return cls(open_streamer(protocol, settings), pacer, first_column, len(joints))

    def __call__(self, info) -> None:
        self.streamer.send_step(info.step, info.q_next[self.cols], info.qdot[self.cols], self.pacer)

    def close(self) -> None:
        self.streamer.close()


def drives_and_eds(joints, settings: CanSettings, dt: float):
    """The joints' drives (the defaults, then the settings' ``drives:`` per joint) and the EDS file
    both sides load: the settings' own, or one generated into a temporary file."""
    import tempfile
    from dataclasses import replace

    from ..exceptions import CanConfigError
    from .eds import default_drives, eds_text

    unknown = sorted(set(settings.drives) - set(joints))
    if unknown:
        raise CanConfigError(f"can.drives names {', '.join(map(repr, unknown[:5]))}, not a joint of the robot")
    drives = [replace(d, **{("node_id" if k == "node" else k): v for k, v in settings.drives.get(d.joint, {}).items()})
              for d in default_drives(list(joints))]
    ids = [d.node_id for d in drives]
    if len(set(ids)) != len(ids):
        twice = sorted({i for i in ids if ids.count(i) > 1})
        raise CanConfigError(f"node id(s) {twice} given to two joints (the defaults number joint i as node i + 1); "
                             "give every joint of can.drives a free node")
    if settings.eds:
        from .eds import read_eds

        read_eds(settings.eds)  # one clear line for a file that is not an EDS, before any bus opens
        return drives, settings.eds
    handle = tempfile.NamedTemporaryFile("w", suffix=".eds", prefix="hqpbench-", delete=False)
    with handle:
        handle.write(eds_text("robot", drives, dt))
    return drives, handle.name


def open_cia402(joints, settings: CanSettings, dt: float, rate: float | None = None):
    """A started CiA 402 master on a bus of its own (every drive in operation enabled). ``rate``
    [Hz], when paced: a bus with a bit rate must carry it (checked before the bus opens)."""
    from .cia402 import RPDO_BYTES, Cia402Master, bus_budget
    from .eds import maps_velocity_offset

    drives, eds = drives_and_eds(joints, settings, dt)
    if rate is not None:
        bus_budget(len(joints), rate, settings.bus, rpdo_bytes=RPDO_BYTES + 4 * maps_velocity_offset(eds))
    master = Cia402Master(open_recorded(settings), drives, eds, dt)
    try:
        master.start()
    except BaseException:
        master.close()
        raise
    return master


@contextlib.contextmanager
def drives_beside(joints, settings: CanSettings, dt: float, fault: tuple | None = None, log: bool = False):
    """Emulated CiA 402 drives on their own bus until the block ends (``log``: its sent frames
    to ``settings.log``, when the drives are the command's own side, as in joint-sim)."""
    from .drive_sim import DriveEmulator

    drives, eds = drives_and_eds(joints, settings, dt)
    bus = open_recorded(settings) if log else open_bus(settings.bus)
    emulator = DriveEmulator(bus, drives, eds, dt, fault=fault)
    try:
        yield emulator
    finally:
        emulator.close()


@contextlib.contextmanager
def emulator_beside(protocol: CommandProtocol, bus: BusConfig, reply_every: int | None = 1,
                    reply_joints: int | None = None):
    """A JointSimulator serving in a thread on its own bus until the block ends (then stopped,
    joined and its bus shut down)."""
    sim = JointSimulator(open_bus(bus), protocol, reply_every=reply_every, reply_joints=reply_joints)
    stop = threading.Event()
    thread = threading.Thread(target=sim.run, kwargs={"stop": stop}, daemon=True, name="hqpbench-joint-sim")
    thread.start()
    try:
        yield sim
    finally:
        stop.set()
        thread.join(timeout=5)
        sim.bus.shutdown()
