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
from .session import CanSettings, bus_budget, open_streamer, protocol_for
from .streamer import Pacer, Streamer


class LiveStream:
    """Sends each step's joint commands as the loop computes it (the loop's ``on_step``)."""

    def __init__(self, streamer: Streamer, pacer: Pacer, first: int, count: int):
        self.streamer, self.pacer, self.cols = streamer, pacer, slice(first, first + count)

    @classmethod
    def open(cls, joints, lower, upper, velocity, first_column: int, settings: CanSettings, dt: float) -> LiveStream:
        """Check the protocol and open the bus before the run starts, so that a refused mapping or a
        missing interface costs no computation. ``first_column``: the first actuated q column."""
        protocol = protocol_for(joints, lower, upper, velocity, settings)
        if settings.speed is not None:  # paced: the bus must carry it
            bus_budget(protocol, settings, settings.speed / dt)
        streamer = open_streamer(protocol, settings)
        return cls(streamer, Pacer(None if settings.speed is None else dt / settings.speed), first_column,
                   len(joints))

    def __call__(self, info) -> None:
        self.streamer.send_step(info.step, info.q_next[self.cols], info.qdot[self.cols], self.pacer)

    def close(self) -> None:
        self.streamer.close()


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
