"""Hardware-in-the-loop commands: stream, joint-sim, dbc, eds (the sessions live in hqpbench.hil)."""

from __future__ import annotations

from pathlib import Path

import click

from ..exceptions import CanConfigError
from .app import cli
from .common import finite_option, print_stats, refuse_given


class ProfileChoice(click.ParamType):
    """A CAN profile's name, from the registry (hqpbench's and plugins'), read only when asked."""

    name = "profile"

    def get_metavar(self, *args, **kwargs) -> str:
        from ..can.profiles import profile_names

        return "[" + "|".join(profile_names()) + "]"

    def convert(self, value, param, ctx):
        from ..can.profiles import profile_names

        names = profile_names()
        if value not in names:
            self.fail(f"{value!r}: the CAN profiles are {', '.join(names)}", param, ctx)
        return value


PROFILE_HELP = ("dbc: hqpbench's DBC protocol, a frame per joint; fd: ten joints per CAN FD frame; cia402: CANopen "
                "drives in cyclic synchronous position mode; or a plugin's (hqpbench profiles lists them).")


def can_options(func):
    """--profile, --eds, --interface, --channel, --bitrate, --fd, --dbc, --log: over the
    experiment's can: section."""
    options = [
        click.option("--profile", type=ProfileChoice(), default=None, help=PROFILE_HELP),
        click.option("--eds", type=click.Path(dir_okay=False), default=None,
                     help="cia402: the drives' EDS (default: generated, as hqpbench eds writes it)."),
        click.option("--interface", default=None, help="python-can interface: virtual, socketcan, pcan, ..."),
        click.option("--channel", default=None, help="Channel, e.g. vcan0 or can0 (virtual: any name)."),
        click.option("--bitrate", type=int, default=None, help="Bit rate [bit/s], where the interface needs it."),
        click.option("--fd/--no-fd", default=None, help="CAN FD (dbc: your DBC's frames, or the fd profile's)."),
        click.option("--dbc", type=click.Path(dir_okay=False), default=None,
                     help="Your DBC instead of the default protocol (mapping in the can: section)."),
        click.option("--log", "log_file", type=click.Path(dir_okay=False), default=None,
                     help="Record every frame this side sends: .log (candump), .asc or .blf."),
        click.option("--bus", "buses", multiple=True, metavar="CHANNEL=PATTERNS",
                     help="Several buses (repeat it; can.buses): the joints matching PATTERNS (fnmatch, comma "
                          "separated) on CHANNEL, e.g. --bus vcan0='RLEG_*,LLEG_*' --bus vcan1='*'."),
    ]
    for option in reversed(options):
        func = option(func)
    return func


def can_cli(profile, eds, interface, channel, bitrate, fd, dbc, log_file, buses=()) -> dict:
    """The CAN options as CanSettings overrides (None: not given)."""
    from ..can.buses import BusGroup

    return {"profile": profile, "eds": eds, "interface": interface, "channel": channel, "bitrate": bitrate, "fd": fd,
            "dbc": dbc, "log": log_file, "buses": tuple(BusGroup.parse(b) for b in buses) or None}


def refuse_unread(profile: str | None, *names: str) -> None:
    """Refuse the options given that the profile (or its emulator) does not read."""
    from ..hil import profile_reads

    chosen = profile or "dbc"
    unread = [name for name in names if name not in profile_reads(chosen)]
    refuse_given(f"the {chosen} profile", *unread)


def _err(text: str) -> None:
    click.echo(text, err=True)


@cli.command()
@click.argument("run_dir", type=click.Path())
@can_options
@click.option("--speed", type=click.FloatRange(min=0.0, min_open=True, max=1e6), default=1.0, show_default=True,
              callback=lambda ctx, param, value: finite_option(value, "--speed"), help="Real time x SPEED (> 0).")
@click.option("--fast", is_flag=True, help="As fast as possible, no pacing.")
@click.option("--with-joint-sim", is_flag=True, help="Answer on the same bus with the joint emulator "
              "(in this process; for the virtual bus).")
@click.option("--reply-every", type=int, default=1, show_default=True,
              help="With --with-joint-sim: joint states every N steps.")
def stream(run_dir, profile, eds, interface, channel, bitrate, fd, dbc, log_file, buses, speed, fast, with_joint_sim,
           reply_every):
    """Replay the joint commands of a stored run on CAN at the recorded control rate."""
    from ..hil import stream_run

    if not with_joint_sim:
        refuse_given("a stream without --with-joint-sim (nothing answers)", "reply_every")
    if fast:
        refuse_given("--fast (no pacing)", "speed")
    result = stream_run(run_dir, can_cli(profile, eds, interface, channel, bitrate, fd, dbc, log_file, buses),
                        None if fast else speed, with_joint_sim, reply_every, report=_err)
    print_stats(result.title, result.sent, result.sent_per_bus)
    if result.emulated is not None:
        print_stats(result.emulator_title, result.emulated, result.emulated_per_bus)


@cli.command()
@click.option("--robot", default="hrp2_standin", show_default=True)
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None, help="Write here (default: stdout).")
@click.option("--fd", is_flag=True, help="The CAN FD profile: ten joints' commands per 64-byte frame.")
def dbc(robot: str, output: str | None, fd: bool) -> None:
    """Write the default joint-command DBC of a robot (its joint limits as signal ranges)."""
    from ..hil import robot_dbc

    text = robot_dbc(robot, fd)
    if output is None:
        click.echo(text, nl=False)
    else:
        Path(output).write_bytes(text.encode())  # cantools writes CRLF line ends, kept as they are
        click.echo(f"wrote {output}", err=True)


@cli.command("joint-sim")
@click.option("--run", "run_dir", type=click.Path(), default=None,
              help="Take the joints and limits from this run folder (default: the robot's).")
@click.option("--robot", default="hrp2_standin", show_default=True, help="Robot whose joints are emulated.")
@can_options
@click.option("--duration", type=float, default=None, help="Stop after this many seconds.")
@click.option("--cycles", type=int, default=None, help="Stop after this many SYNC frames.")
@click.option("--idle-timeout", type=float, default=None, help="Stop this many seconds after the last frame.")
@click.option("--reply-every", type=int, default=1, show_default=True, help="Answer every N-th step (0: never).")
@click.option("--dt", type=click.FloatRange(min=1e-6, max=1.0), default=0.01, show_default=True,
              help="cia402: the control period the drives expect [s] (the run's dt with --run).")
@click.option("--fault", default=None, metavar="NODE:SYNC[:heartbeat]",
              help="cia402: node NODE faults (or falls silent) at its SYNC-th cycle, to test the error path.")
@click.option("--drive-model", default=None, metavar="KEY=VALUE[,KEY=VALUE]",
              help="Every joint's drive model (as can.drive_model), e.g. time_constant=0.05,dead_time=2.")
def joint_sim(run_dir, robot, profile, eds, interface, channel, bitrate, fd, dbc, log_file, buses, duration, cycles,
              idle_timeout, reply_every, dt, fault, drive_model):
    """Emulate the joints: receive commands, apply them on SYNC, answer with joint states."""
    from ..hil import robot_joints, run_joints, serve_joints

    refuse_unread(profile, "dt", "fault")
    if run_dir is not None:
        joints, dt = run_joints(run_dir, report=_err)
    else:
        joints = robot_joints(robot)[0]
    cli_settings = {**can_cli(profile, eds, interface, channel, bitrate, fd, dbc, log_file, buses),
                    "reply_every": reply_every, "drive_model": _drive_model(drive_model)}
    title, stats, buses_stats = serve_joints(joints, dt, cli_settings, fault=_fault(fault), duration=duration,
                                             cycles=cycles, idle_timeout=idle_timeout, report=_err)
    print_stats(title, stats, buses_stats)


def _drive_model(text: str | None) -> dict | None:
    """``time_constant=0.05,dead_time=2`` -> a drive model's keys (checked by the profile)."""
    if text is None:
        return None
    out = {}
    for part in text.split(","):
        key, sep, value = part.partition("=")
        try:
            out[key.strip()] = float(value) if any(c in value for c in ".eE") else int(value)
        except ValueError:
            sep = ""
        if not sep or not key.strip():
            raise CanConfigError(f"--drive-model {text!r}: give KEY=NUMBER pairs separated by commas, "
                                 "e.g. time_constant=0.05,dead_time=2")
    return out


def _fault(text: str | None):
    if text is None:
        return None
    parts = text.split(":")
    try:
        node, sync = int(parts[0]), int(parts[1])
        kind = parts[2] if len(parts) > 2 else "fault"
    except (ValueError, IndexError):
        raise click.BadParameter(f"{text!r}: write NODE:SYNC or NODE:SYNC:heartbeat, e.g. 3:100",
                                 param_hint="--fault") from None
    if kind not in ("fault", "heartbeat") or len(parts) > 3:
        raise click.BadParameter(f"{text!r}: the kind is fault or heartbeat", param_hint="--fault")
    return node, sync, kind


@cli.command()
@click.option("--robot", default="hrp2_standin", show_default=True)
@click.option("--dt", type=click.FloatRange(min=1e-6, max=1.0), default=0.005, show_default=True,
              help="The default interpolation period (0x60C2) [s].")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None, help="Write here (default: stdout).")
@click.option("--velocity-offset", is_flag=True,
              help="Map the velocity offset 0x60B1 into RPDO1 after the target: the master then sends qdot too.")
@click.option("--heartbeat-ms", type=click.IntRange(1, 65535), default=100, show_default=True,
              help="Producer heartbeat time 0x1017 [ms]; the master stops the stream after 3 silent periods.")
def eds(robot: str, dt: float, output: str | None, velocity_offset: bool, heartbeat_ms: int) -> None:
    """Write the EDS of a robot's CiA 402 drives (CSP), with its joint table and default units."""
    from ..hil import robot_eds

    text = robot_eds(robot, dt, velocity_offset=velocity_offset, heartbeat_ms=heartbeat_ms,
                     file_name=Path(output).name if output else None)
    if output is None:
        click.echo(text, nl=False)
    else:
        Path(output).write_text(text)
        click.echo(f"wrote {output}", err=True)


@cli.command()
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def profiles(as_json: bool) -> None:
    """List the CAN profiles (hqpbench's and plugins'): what each carries, the settings it
    reads and its emulator's options."""
    import json

    from ..can.profiles import describe_profiles

    rows, left_out = describe_profiles()
    if as_json:
        click.echo(json.dumps({"profiles": rows, "left_out": left_out}, indent=2))
        return
    for row in rows:
        click.echo(f"{row['profile']:<8} {row['summary']}")
        click.echo(f"{'':<8} from {row['from']}; reads {', '.join(row['reads']) or 'the bus only'}; emulator "
                   f"options {', '.join(row['emulator_options']) or 'none'}")
    for line in left_out:
        click.echo(f"warning: {line}", err=True)
