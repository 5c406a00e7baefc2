"""A run closed through emulated joints: the experiment's ``can:`` profile and drive models, the
profile's emulator answering in this process on a virtual bus of its own.

What ``hqpbench run --can --closed-loop --with-joint-sim`` does on the virtual bus, as one call
that a study's worker can make for each variant (``loop: closed`` in a sweep or tuning file).
Each run gets a fresh virtual channel: variants running side by side in one process (threads
of a Dask worker) never hear each other's frames.
"""

from __future__ import annotations

import uuid
from dataclasses import replace

from .config import ExperimentConfig


def hil_facts(live) -> dict | None:
    """What a closed-loop run's manifest says of its loop (``hil``), None in open loop."""
    if not live.closed_loop:
        return None
    s = live.settings
    return {"closed_loop": True, "profile": s.profile, "max_missing": s.max_missing,
            "answer_timeout": s.answer_timeout, "drive_model": dict(s.drive_model),
            "drive_models": dict(s.drive_models),
            "free_flyer": "integrated by the controller: no drive measures it",
            "buses": [{"channel": b.channel, "joints": list(b.joints)} for b in s.buses]}


def robot_joints(robot: str):
    """The actuated joints of a robot as a CAN profile carries them (``can.Joints``), and the
    first actuated column of q."""
    from ..can import Joints
    from ..robot import actuated_joints

    names, lower, upper, velocity, first = actuated_joints(robot)
    return Joints(list(names), lower, upper, velocity), first


def open_emulated(config: ExperimentConfig):
    """The LiveStream of a closed loop through the profile's emulator, on a private virtual bus
    (the file's interface and channels are replaced: nothing leaves this process), unpaced."""
    from ..can import CanSettings, LiveStream
    from ..can.buses import BusGroup

    joints, first = robot_joints(config.robot)
    private = f"hqpbench-loop-{uuid.uuid4().hex[:12]}"
    settings = CanSettings.from_section(config.can, interface="virtual", channel=private, closed_loop=True)
    settings = replace(settings, speed=None,  # None is "not given" to overridden(): set here
                       buses=tuple(BusGroup(f"{private}-{b.channel}", b.joints) for b in settings.buses))
    return LiveStream.open(joints, first, settings, config.dt, with_emulator=True)


def run_closed(config: ExperimentConfig, out_dir=None, on_step=None, **kwargs):
    """``run_experiment`` closed through emulated joints (``open_emulated``); the same result."""
    from .runner import run_experiment

    live = open_emulated(config)
    try:
        def step(info):
            live(info)
            if on_step is not None:
                on_step(info)

        return run_experiment(config, out_dir=out_dir, on_step=step, feedback=live.feedback, hil=hil_facts(live),
                              **kwargs)
    finally:
        live.close()
