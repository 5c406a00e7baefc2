"""Hardware-in-the-loop sessions: what ``run --can``, ``stream``, ``joint-sim``, ``dbc`` and
``eds`` do, between the command line (which parses and prints) and the CAN profiles.

The one place that joins a robot or a run folder to a profile: the joints and limits come
from the robot (``run --can``, ``joint-sim --robot``) or from the run folder (``stream``,
``joint-sim --run``), the settings from the experiment's ``can:`` section and the command line.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .can import CanSettings, Joints, JointTrajectory, LiveStream, get_profile, serve
from .can.buses import make_profile
from .can.timing import budget_text

log = logging.getLogger(__name__)
Report = Callable[[str], None]

#: python-can's virtual bus joins only the buses of this process: nothing else can reach it
VIRTUAL_NOTE = ("note: python-can's virtual bus reaches only its own process, so no other command can talk to this "
                "emulator; use 'hqpbench stream RUN --with-joint-sim' (both in one process), --interface "
                "udp_multicast (between processes) or socketcan on vcan0")


@dataclass
class StreamReport:
    """What a stream measured: the sending side's and, when one served beside it, the emulator's."""

    title: str
    sent: dict
    emulator_title: str | None = None
    emulated: dict | None = None
    sent_per_bus: dict | None = None  # with several buses: channel -> that bus's statistics
    emulated_per_bus: dict | None = None


def per_bus(stats) -> dict | None:
    """Each bus's statistics when there are several (``can.buses``), else None."""
    return stats.per_bus() if hasattr(stats, "per_bus") else None


def robot_joints(robot: str) -> tuple[Joints, int]:
    """The actuated joints of a robot, and the first actuated column of q (imported when asked:
    the experiment package costs ``stream`` and ``joint-sim --run`` a third of a second)."""
    from .experiment.emulated import robot_joints as of_robot

    return of_robot(robot)


def profile_reads(profile: str) -> tuple[str, ...]:
    """What a profile reads: its settings beyond the bus, then its emulator's options (fault, dt)."""
    cls = get_profile(profile)
    return cls.reads + cls.emulator_options


def open_live_stream(config, with_emulator: bool = False, **cli) -> LiveStream:
    """The live stream of ``run --can``, open before the run starts so that a missing interface
    or a refused budget costs no computation; ``with_emulator``: the profile's emulator serves
    beside it in this process (python-can's virtual bus)."""
    joints, first = robot_joints(config.robot)
    return LiveStream.open(joints, first, CanSettings.from_section(config.can, **cli), config.dt,
                           with_emulator=with_emulator)


def run_can_section(run_dir: str) -> dict:
    """The can: section of the run's own experiment (its config.yaml), validated again."""
    from .experiment.config import can_section
    from .run_folder import RunFolder
    from .yamlio import Node

    section = RunFolder.open(run_dir, verify=False).config.get("can")
    return can_section(Node(section, str(Path(run_dir) / "config.yaml"), "can")) if section else {}


def stream_run(run_dir: str, cli: dict, speed: float | None, with_emulator: bool, reply_every: int = 1,
               report: Report = log.info) -> StreamReport:
    """Replay a run's joint commands with any profile (``speed`` None: unpaced), the profile's
    emulator serving beside on its own bus when ``with_emulator``."""
    traj = JointTrajectory.from_run(run_dir, report=report)
    settings = CanSettings.from_section(run_can_section(run_dir), **cli,
                                        reply_every=reply_every if with_emulator else None)
    profile = make_profile(Joints.of_trajectory(traj), settings, traj.dt)
    load = None if speed is None else profile.budget(speed / traj.dt)  # refused before any bus opens
    emulator = profile.emulator() if with_emulator else None
    try:
        with profile.open() as link:
            if load is not None:
                report(budget_text(load))
            link.replay(traj, speed=speed)
            link.wait_for_answers()
    finally:
        if emulator is not None:
            emulator.close()
    return StreamReport(f"streamed {traj.steps} steps of {len(traj.joints)} joints from {run_dir} "
                        f"(profile {profile.name})", link.stats.summary(),
                        None if emulator is None else profile.emulator_name,
                        None if emulator is None else emulator.stats.summary(), per_bus(link.stats),
                        None if emulator is None else per_bus(emulator.stats))


def serve_joints(joints: Joints, dt: float, cli: dict, fault: tuple | None = None, duration: float | None = None,
                 cycles: int | None = None, idle_timeout: float | None = None,
                 report: Report = log.info) -> tuple[str, dict, dict | None]:
    """The profile's emulator in the foreground (``joint-sim``), its own frames recorded to
    ``--log``; returns (its name, its statistics, each bus's when there are several)."""
    settings = CanSettings.from_section({}, **cli)
    profile = make_profile(joints, settings, dt)
    if settings.bus.interface == "virtual":
        report(VIRTUAL_NOTE)
    emulator = profile.emulator(log=True, fault=fault)
    try:
        where = settings.bus.describe() if not settings.buses else \
            f"interface {settings.bus.interface!r}, buses {', '.join(b.channel for b in settings.buses)}"
        report(f"{profile.emulator_name} for {len(joints.names)} joints on {where}")
        serve(emulator, duration, cycles, idle_timeout)
    finally:
        emulator.close()
    return profile.emulator_name, emulator.stats.summary(), per_bus(emulator.stats)


def run_joints(run_dir: str, report: Report = log.info) -> tuple[Joints, float]:
    """The joints and control period of a run folder (``joint-sim --run``)."""
    traj = JointTrajectory.from_run(run_dir, report=report)
    return Joints.of_trajectory(traj), traj.dt


def robot_dbc(robot: str, fd: bool = False) -> str:
    """The default joint-command DBC of a robot (its joint limits as signal ranges)."""
    from .can.fd import fd_database
    from .can.protocol import default_database

    joints, _ = robot_joints(robot)
    return (fd_database if fd else default_database)(joints.names, joints.lower, joints.upper,
                                                     joints.velocity).as_dbc_string()


def robot_eds(robot: str, dt: float, velocity_offset: bool = False, heartbeat_ms: int = 100,
              file_name: str | None = None) -> str:
    """The EDS of a robot's CiA 402 drives (CSP), with its joint table and default units."""
    from .can.eds import default_drives, eds_text

    joints, _ = robot_joints(robot)
    return eds_text(robot, default_drives(joints.names), dt, velocity_offset=velocity_offset,
                    heartbeat_ms=heartbeat_ms, file_name=file_name)
