"""The ``hqpbench`` command line: parses, calls one library function, prints."""

from __future__ import annotations

import contextlib
import json
import logging
import sys
from pathlib import Path

import click

from . import __version__
from ._blas import single_threaded_unless_set
from .exceptions import (
    CanBusError,
    CanConfigError,
    CanProtocolError,
    HQPBenchError,
    InputFileError,
    InvalidStackError,
    LevelSolveError,
    MissingDependencyError,
    RobotModelError,
    RunFolderError,
    RunPruned,
    SolverNotAvailableError,
    TaskError,
)

log = logging.getLogger(__name__)

#: exit codes: 2 bad input (also click's usage errors), 3 a solve or run failed, 4 missing
#: dependency, 5 CAN interface or bus error, 128 + N stopped by signal N (130 Ctrl-C, 143 SIGTERM,
#: 129 SIGHUP)
EXIT_BAD_INPUT, EXIT_SOLVE_FAILED, EXIT_UNAVAILABLE, EXIT_CAN = 2, 3, 4, 5


def _interrupted_code(exc: BaseException) -> int:
    return 128 + getattr(exc, "signum", 2)


def exit_codes() -> dict[type, int]:
    """Every error class of hqpbench and its exit code (docs/exit-codes.md); a class missing
    here is a bug (tests/test_exit_codes.py), never a silent 'missing dependency'."""
    from .exceptions import DiskFullError, DriveError, PaperRunError, StudyEngineError

    return {InputFileError: EXIT_BAD_INPUT, InvalidStackError: EXIT_BAD_INPUT, RobotModelError: EXIT_BAD_INPUT,
            TaskError: EXIT_BAD_INPUT, RunFolderError: EXIT_BAD_INPUT, CanConfigError: EXIT_BAD_INPUT,
            LevelSolveError: EXIT_SOLVE_FAILED, PaperRunError: EXIT_SOLVE_FAILED,
            StudyEngineError: EXIT_SOLVE_FAILED, CanProtocolError: EXIT_SOLVE_FAILED,
            SolverNotAvailableError: EXIT_UNAVAILABLE, MissingDependencyError: EXIT_UNAVAILABLE,
            CanBusError: EXIT_CAN, DriveError: EXIT_CAN,
            DiskFullError: EXIT_SOLVE_FAILED, RunPruned: EXIT_SOLVE_FAILED}


def _exit_code(exc: HQPBenchError) -> int:
    for cls in type(exc).__mro__:  # the most specific class listed
        code = exit_codes().get(cls)
        if code is not None:
            return code
    log.error("no exit code for %s; exiting 3", type(exc).__name__)
    return EXIT_SOLVE_FAILED


@click.group()
@click.version_option(__version__, prog_name="hqpbench")
@click.option("-v", "--verbose", count=True, help="Log more (-v info, -vv debug).")
def cli(verbose: int) -> None:
    """Reproducible experiments for prioritized whole-body control."""
    level = logging.WARNING - 10 * min(verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")


def _solution_table(sol) -> str:
    lines = [f"backend {sol.backend}, solver {sol.solver}", "x = [" + ", ".join(f"{v:.6g}" for v in sol.x) + "]", ""]
    header = (f"{'level':<16}{'value':>14}{'|A x - b|':>12}{'viol/ineq':>11}{'status':>20}{'solver':>10}"
              f"{'build ms':>10}{'solve ms':>10}")
    lines += [header, "-" * len(header)]
    for r in sol.levels:
        res = float((r.equality_residual @ r.equality_residual) ** 0.5)
        n_in = len(r.satisfied) + len(r.violated)
        solver = r.solver + ("*" if r.fallback else "")
        lines.append(f"{r.name[:15]:<16}{r.value:>14.6g}{res:>12.3g}{f'{len(r.violated)}/{n_in}':>11}"
                     f"{r.status:>20}{solver:>10}{1e3 * r.build_time:>10.3f}{1e3 * r.solve_time:>10.3f}")
        if len(r.violated):
            lines.append(f"{'':<16}violated rows: {r.violated.tolist()}")
    lines.append(f"total {1e3 * sol.total_time:.3f} ms: build (the level's numbers into its QP) + solve (the QP "
                 f"solver), every level and the min-norm step ({1e3 * sol.min_norm_time:.3f} ms)"
                 + (f"; * {sol.fallbacks} level(s) answered by a fallback solver" if sol.fallbacks else ""))
    return "\n".join(lines)


@cli.command()
@click.argument("stack", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
@click.option("--backend", type=click.Choice(["cvxpy", "direct"]), default="cvxpy", show_default=True)
@click.option("--solver", default=None, help="QP solver (cvxpy: DAQP, CLARABEL, OSQP, ...; direct: daqp, osqp).")
@click.option("--no-min-norm", is_flag=True, help="Skip the final minimal-norm step.")
def solve(stack: str, as_json: bool, backend: str, solver: str | None, no_min_norm: bool) -> None:
    """Solve the stack of levels in STACK (JSON or YAML) and report every level."""
    from .hqp import HierarchicalSolver
    from .stackfile import load_stack

    spec = load_stack(stack)
    min_norm = spec.min_norm and not no_min_norm
    sol = HierarchicalSolver(backend=backend, solver=solver, min_norm=min_norm).solve(spec.levels, spec.n)
    if as_json:
        click.echo(json.dumps({"stack": spec.path, "min_norm": min_norm, **sol.as_dict()}, indent=2))
    else:
        click.echo(_solution_table(sol))


def _can_options(func):
    """--interface, --channel, --bitrate, --fd, --dbc, --log: over the experiment's can: section."""
    options = [
        click.option("--profile", type=click.Choice(["dbc", "cia402"]), default=None,
                     help="dbc: hqpbench's DBC protocol (--fd packs joints into FD frames); cia402: CANopen drives in "
                          "cyclic synchronous position mode."),
        click.option("--eds", type=click.Path(dir_okay=False), default=None,
                     help="cia402: the drives' EDS (default: generated, as hqpbench eds writes it)."),
        click.option("--interface", default=None, help="python-can interface: virtual, socketcan, pcan, ..."),
        click.option("--channel", default=None, help="Channel, e.g. vcan0 or can0 (virtual: any name)."),
        click.option("--bitrate", type=int, default=None, help="Bit rate [bit/s], where the interface needs it."),
        click.option("--fd/--no-fd", default=None, help="CAN FD."),
        click.option("--dbc", type=click.Path(dir_okay=False), default=None,
                     help="Your DBC instead of the default protocol (mapping in the can: section)."),
        click.option("--log", "log_file", type=click.Path(dir_okay=False), default=None,
                     help="Record every frame sent: .log (candump), .asc or .blf."),
    ]
    for option in reversed(options):
        func = option(func)
    return func


def _budget_text(load: dict) -> str:
    return (f"bus budget: {load['frames_per_cycle']} frames a cycle, {load['bits_nominal']} bits at "
            f"{load['nominal_bitrate'] / 1e6:g} Mbit/s + {load['bits_data']} at {load['data_bitrate'] / 1e6:g} Mbit/s "
            f"(worst-case stuffing) = {load['cycle_us']:.0f} us; load {100 * load['load']:.0f} % at "
            f"{load['rate']:g} Hz (bound {100 * load['max_load']:.0f} %)")


def _refuse_given(where: str, *names: str) -> None:
    """A usage error (exit 2) for options the user gave that ``where`` does not read."""
    ctx = click.get_current_context()
    given = [name for name in names if ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE]
    if given:
        flags = ", ".join("--" + name.replace("_", "-") for name in given)
        raise CanConfigError(f"{flags}: not read by {where}; drop it")


def _can_settings(section: dict, **cli):
    from .can import CanSettings

    return CanSettings.from_section(section, **cli)


def _print_stream_stats(title: str, summary: dict) -> None:
    click.echo(title)
    for key, value in summary.items():
        if isinstance(value, dict):
            value = ", ".join(f"{k} {v:.3f}" for k, v in value.items())
        click.echo(f"  {key:<20} {value}")


def _overrides(values: tuple[str, ...]):
    from .experiment.overrides import parse_override

    return [parse_override(v) for v in values]


_SET_HELP = "Override a key of the experiment, e.g. --set dt=0.005 --set levels[1].tasks[0].gain=0.3."


@cli.command()
@click.argument("experiment", type=click.Path(dir_okay=False))
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help=_SET_HELP)
def validate(experiment: str, sets: tuple[str, ...]) -> None:
    """Check an experiment file (or a shipped one by name) without running it."""
    from .experiment import build_experiment, load_experiment
    from .experiment.shipped import experiment_path

    config = load_experiment(experiment_path(experiment), _overrides(sets))
    exp = build_experiment(config)
    try:
        rows = [(lv.name, t.name, t.kind) for lv in exp.levels for t in lv.tasks]
        world = exp.world
        carriers = [n for n in world.geometry_names() if n not in world.aliases]
        aliases = ", ".join(f"{a} = {b}" for a, b in world.aliases.items())
        obstacles = world.obstacle_names
    finally:
        exp.close()
    click.echo(f"{experiment}: valid; {config.steps} steps of {config.dt} s, {len(exp.levels)} levels, "
               f"{len(rows)} tasks, robot {config.robot}")
    for level, task, kind in rows:
        click.echo(f"  {level:<20} {task:<24} {kind}")
    # the names a collision pair may use (docs/robots.md, "Collision pairs")
    click.echo(f"collision names: links with geometry: {', '.join(carriers) or 'none'}")
    if aliases:
        click.echo(f"  and links standing for the one shape fixed to them: {aliases}")
    if obstacles:
        click.echo(f"  obstacles: {', '.join(obstacles)}")


@cli.command()
@click.argument("urdf")
@click.option("--floating", is_flag=True, help="A free-flyer base (six virtual joints) instead of a fixed one.")
@click.option("-o", "--output", default=None, type=click.Path(dir_okay=False),
              help="Write the description here (default: print it).")
@click.option("--samples", default=1000, show_default=True, type=click.IntRange(1, 10**6),
              help="Configurations sampled within the limits to find pairs that can come near.")
@click.option("--d-min", default=0.01, show_default=True, type=click.FloatRange(0, min_open=True),
              help="[m] A pair is kept if it comes this close in some sample.")
@click.option("--seed", default=0, show_default=True, type=int)
def describe(urdf: str, floating: bool, output: str | None, samples: int, d_min: float, seed: int) -> None:
    """Write a starter robot description (frames, self-collision pairs) for URDF (a path, or
    pybullet_data:REL for a file inside pybullet_data)."""
    from .robot.describe import describe as describe_urdf

    text, reports = describe_urdf(urdf, floating=floating, out=output, samples=samples, d_min=d_min, seed=seed)
    if output is None:
        click.echo(text, nl=False)
        return
    Path(output).write_text(text)
    kept = sum(r.reason == "kept" for r in reports)
    click.echo(f"{output}: {kept} of {len(reports)} self-collision pairs kept; check them, then add soles and camera")


@cli.command()
@click.argument("experiment", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "out_dir", type=click.Path(file_okay=False), default=None,
              help="Parent folder of the run folder (default: the experiment's output.dir, runs/).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help=_SET_HELP)
@click.option("--backend", type=click.Choice(["direct", "cvxpy"]), default=None,
              help="Override the experiment's solver backend.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--can", "stream_can", is_flag=True, help="Stream every step's joint commands on CAN, live.")
@click.option("--record-stacks", is_flag=True, help="Also store every step's levels (A, b, C, d) in the run folder.")
@_can_options
def run(experiment: str, out_dir: str | None, sets: tuple[str, ...], backend: str | None, quiet: bool,
        stream_can: bool, record_stacks: bool, profile, eds, interface, channel, bitrate, fd, dbc, log_file) -> None:
    """Run EXPERIMENT (a YAML file, or a shipped experiment by name) and write a new run folder."""
    from .experiment import load_experiment, run_experiment
    from .experiment.interrupts import exit_guard
    from .experiment.shipped import experiment_path

    config = load_experiment(experiment_path(experiment), _overrides(sets))
    live = _live_stream(config, profile=profile, eds=eds, interface=interface, channel=channel, bitrate=bitrate,
                        fd=fd, dbc=dbc, log=log_file) if stream_can else None
    try:
        from .progress import Progress

        with Progress(config.steps, config.name, _residual_text, hidden=quiet) as bar:
            def on_step(info):
                if live is not None:
                    live(info)
                bar.update(1, info)

            try:
                with exit_guard():
                    result = run_experiment(config, out_dir=out_dir, command=sys.argv, on_step=on_step,
                                            backend=backend, record_stacks=record_stacks)
            except KeyboardInterrupt as exc:
                what = getattr(exc, "signal_name", "SIGINT")
                folder = getattr(exc, "folder", None)
                where = f" {folder}" if folder else ""
                click.echo(f"\ninterrupted ({what}); the run folder{where} keeps every step computed so far", err=True)
                sys.exit(_interrupted_code(exc))
    finally:
        if live is not None:
            live.close()
            _print_stream_stats("CAN stream", live.streamer.stats.summary())
    click.echo(f"run folder: {result.path}")
    click.echo(f"status: {result.status} after {result.steps} of {config.steps} steps")
    for name, res in result.summary.get("tasks", {}).items():
        click.echo(f"  {name:<24} residual {res['initial']:.4g} -> {res['final']:.4g} (max {res['max']:.4g})")
    fallbacks = {name: n for name, n in result.summary.get("fallbacks", {}).items() if n}
    if fallbacks:
        click.echo("  steps answered by a fallback solver: " + ", ".join(f"{k} {v}" for k, v in fallbacks.items()))
    timing = result.summary.get("timing_ms", {})
    if timing:
        click.echo("  per step [ms], median (p95): " + ", ".join(
            f"{k} {v['median']:.3f} ({v['p95']:.3f})" for k, v in timing.items()))
    if result.status != "completed":
        click.echo(f"error: {result.error.splitlines()[0] if result.error else result.status}", err=True)
        sys.exit(EXIT_SOLVE_FAILED)


def _live_stream(config, **cli):
    """Open the bus before the run starts, so that a missing interface costs no computation."""
    from .can import LiveStream
    from .robot import actuated_joints

    joints, lower, upper, velocity, first = actuated_joints(config.robot)
    return LiveStream.open(joints, lower, upper, velocity, first, _can_settings(config.can, **cli), config.dt)


def _residual_text(info) -> str:
    if info is None:
        return ""
    return "  ".join(f"{name} {value:.3g}" for name, value in list(info.residuals.items())[-3:])


def _finite_option(value, name: str):
    if value is not None and value != value:  # FloatRange lets nan through
        raise click.BadParameter(f"{value!r} is not a number > 0", param_hint=name)
    return value


def _formats(text: str) -> tuple[str, ...]:
    formats = tuple(f.strip().lower() for f in text.split(",") if f.strip())
    bad = [f for f in formats if f not in ("pdf", "png", "svg")]
    if bad or not formats:
        raise click.BadParameter(f"{text!r}: give a comma-separated list of pdf, png, svg", param_hint="--format")
    return formats


@cli.command()
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", "out_dir", default=None, type=click.Path(file_okay=False),
              help="Folder of the figures [default: figures/ inside the first RUN_DIR].")
@click.option("--format", "fmt", default="pdf,png", show_default=True, help="Comma-separated: pdf, png, svg.")
@click.option("--illustrations", is_flag=True, help="Also draw Fig. 1, 3 and 4 from solved 2-D stacks.")
def plot(run_dirs: tuple[str, ...], out_dir: str | None, fmt: str, illustrations: bool) -> None:
    """Regenerate the figures of stored RUN_DIRS (never re-simulates), beside the first run
    by default (hqpbench paper writes the repository's plots/). A sweep or tuning folder:
    each completed variant's figures in a subfolder named after the variant."""
    from .plots.figures import plot_illustrations, plot_runs
    from .run_folder import expand_studies, study_kind

    formats = _formats(fmt)
    if out_dir is None:  # never ./plots: in a checkout that is the paper's committed figures
        out_dir = str(Path(run_dirs[0]) / "figures")
    report = lambda text: click.echo(text, err=True)  # noqa: E731
    written = []
    if any(study_kind(Path(p)) for p in run_dirs):  # variants share their run's name: one folder each
        for run in expand_studies(run_dirs):
            written += plot_runs([str(run)], str(Path(out_dir) / run.parent.name), formats, report=report)
    else:
        written = plot_runs(run_dirs, out_dir, formats, report=report)
    if illustrations:
        from .illustration_sets import compute

        written += plot_illustrations(compute(), out_dir, formats)
    for path in written:
        click.echo(str(path))


@cli.command()
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", default=None, type=click.Path(dir_okay=False),
              help="The page to write [default: view.html in the first RUN_DIR].")
@click.option("--max-frames", default=4000, show_default=True, type=click.IntRange(2, 10**6),
              help="States kept per run; longer runs are thinned evenly.")
def view(run_dirs: tuple[str, ...], output: str | None, max_frames: int) -> None:
    """Write one self-contained HTML page of RUN_DIRS (side by side, in sync), or of a sweep or
    tuning folder (its table; a row opens its run). Opens from disk, offline."""
    from .view import write_view

    path = write_view(run_dirs, output, max_frames=max_frames)
    click.echo(f"{path} ({path.stat().st_size / 1e6:.1f} MB)")


@cli.command()
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", default=None, type=click.Path(dir_okay=False),
              help="The file to write [default: run.mp4 or run.gif in the first RUN_DIR].")
@click.option("--fps", default=30.0, show_default=True, type=click.FloatRange(0, 120, min_open=True),
              help="Frames per second of run time (a GIF keeps at most 10).")
@click.option("--gif", is_flag=True, help="A small looping GIF (half size, 10 fps) instead of an MP4.")
@click.option("--quiet", is_flag=True, help="No progress line.")
def video(run_dirs: tuple[str, ...], output: str | None, fps: float, gif: bool, quiet: bool) -> None:
    """Render RUN_DIRS side by side to a video from their stored poses (never re-simulates); a
    sweep or tuning folder stands for its completed variants (at most 4 side by side)."""
    import time

    from .run_folder import expand_studies, study_kind
    from .view.video import write_video

    expanded = expand_studies(run_dirs)
    if len(expanded) > 4 and any(study_kind(Path(p)) for p in run_dirs):
        raise InputFileError(run_dirs[0], None, f"{len(expanded)} completed variants; a video shows at most 4 side "
                             "by side: pass the variants' run folders (`hqpbench runs FOLDER` lists them) or use "
                             "`hqpbench view FOLDER`")
    run_dirs = tuple(map(str, expanded))
    tty = sys.stderr.isatty()
    shown = {"at": time.monotonic()}

    def progress(done: int, total: int) -> None:  # a live line on a terminal, a line every 5 s in a log
        if quiet:
            return
        if tty:
            if done == total or done % 25 == 0:
                click.echo(f"\rframe {done}/{total}", err=True, nl=done == total)
        elif done == total or time.monotonic() - shown["at"] >= 5.0:
            shown["at"] = time.monotonic()
            click.echo(f"frame {done}/{total}", err=True)

    path = write_video(run_dirs, output, fps=fps, gif=gif, progress=progress)
    click.echo(f"{path} ({path.stat().st_size / 1e6:.2f} MB)")


@cli.command()
def schema() -> None:
    """Print every key of an experiment file with its valid forms and default (Markdown);
    task types that plugins add are marked with their package."""
    from .experiment.schema import schema_table
    from .tasks.registry import problems

    click.echo(schema_table(), nl=False)
    for line in problems():
        click.echo(f"warning: {line}", err=True)


@cli.command()
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def solvers(as_json: bool) -> None:
    """List the cascade backends (hqpbench's and plugins'), the QP solvers each can use with
    their versions, and what is missing."""
    from .hqp.backends import PROTOCOLS, available_backends, backend_problems, backend_source, get_backend_class

    rows = []
    for name in available_backends():
        source, version = backend_source(name)
        try:
            cls = get_backend_class(name)
            found, problem = cls.qp_solvers(), None
            protocol = cls.PROTOCOL
        except HQPBenchError as exc:
            found, problem, protocol = {}, str(exc), None
        rows.append({"backend": name, "from": source if version is None else f"{source} {version}",
                     "protocol": protocol, "solvers": {k: v for k, v in found.items() if v is not None},
                     "missing": sorted(k for k, v in found.items() if v is None), "problem": problem})
    left_out = backend_problems()
    if as_json:
        click.echo(json.dumps({"protocols": list(PROTOCOLS), "backends": rows, "left_out": left_out}, indent=2))
        return
    from .bench.table import render

    table = [[r["backend"], r["from"], str(r["protocol"] or ""),
              ", ".join(f"{k} {v}" for k, v in r["solvers"].items()) or (r["problem"] or "none"),
              ", ".join(r["missing"])] for r in rows]
    click.echo(render(["backend", "from", "protocol", "QP solvers (version)", "not installed"], table, ["s"] * 5,
                      indent=""))
    for line in left_out:
        click.echo(f"warning: {line}", err=True)


@cli.command()
@click.option("--all", "everything", is_flag=True,
              help="Also the studies (sweep, tune), the ablations and the paper's own values.")
def experiments(everything: bool) -> None:
    """List the shipped experiments (run one by name: hqpbench run NAME)."""
    from .experiment.shipped import describe, shipped_experiments, shipped_extras, shipped_studies

    for name, path in shipped_experiments().items():
        click.echo(f"{name:<34} {describe(path)}")
    if not everything:
        click.echo("(--all also lists the studies for sweep and tune, the ablations and the paper's own values)")
        return
    for title, entries in (("studies (hqpbench sweep NAME / tune NAME)", shipped_studies()),
                           ("ablations and the paper's values (hqpbench run NAME)", shipped_extras())):
        click.echo(f"\n{title}:")
        for name, path in entries.items():
            click.echo(f"{name:<34} {describe(path)}")


@cli.command()
@click.option("-o", "--output", "out_dir", default="plots", show_default=True, type=click.Path(file_okay=False))
@click.option("--runs", "runs_dir", default="runs", show_default=True, type=click.Path(file_okay=False))
@click.option("--experiments", "experiments_dir", default=None, type=click.Path(file_okay=False),
              help="Folder of the paper's experiment files (default: the shipped ones).")
@click.option("--format", "fmt", default="pdf,png", show_default=True)
@click.option("--rerun", is_flag=True, help="Run every experiment again instead of reusing matching runs.")
@click.option("--no-videos", is_flag=True, help="Figures only: no viewer pages, videos or GIF.")
def paper(out_dir: str, runs_dir: str, experiments_dir: str, fmt: str, rerun: bool, no_videos: bool) -> None:
    """Run (or reuse) the paper's experiments and regenerate every figure into plots/, with the
    scenarios' viewer pages, videos and the README's GIF."""
    from .experiment.shipped import experiments_dir as shipped
    from .paper import make_paper

    written = make_paper(experiments_dir or shipped(), runs_dir, out_dir, _formats(fmt), rerun=rerun,
                         report=lambda text: click.echo(text, err=True), videos=not no_videos)
    click.echo(f"{len(written)} files in {out_dir}")


@cli.command()
@click.argument("run_dir", type=click.Path())
@_can_options
@click.option("--speed", type=click.FloatRange(min=0.0, min_open=True, max=1e6), default=1.0, show_default=True,
              callback=lambda ctx, param, value: _finite_option(value, "--speed"), help="Real time x SPEED (> 0).")
@click.option("--fast", is_flag=True, help="As fast as possible, no pacing.")
@click.option("--with-joint-sim", is_flag=True, help="Answer on the same bus with the joint emulator "
              "(in this process; for the virtual bus).")
@click.option("--reply-every", type=int, default=1, show_default=True,
              help="With --with-joint-sim: joint states every N steps.")
def stream(run_dir, profile, eds, interface, channel, bitrate, fd, dbc, log_file, speed, fast, with_joint_sim,
           reply_every):
    """Replay the joint commands of a stored run on CAN at the recorded control rate."""

    from .can import JointTrajectory, emulator_beside, open_streamer, protocol_for
    from .can.session import bus_budget

    if not with_joint_sim:
        _refuse_given("a stream without --with-joint-sim (nothing answers)", "reply_every")
    if fast:
        _refuse_given("--fast (no pacing)", "speed")
    traj = JointTrajectory.from_run(run_dir, report=lambda text: click.echo(text, err=True))
    settings = _can_settings(_run_can_section(run_dir), profile=profile, eds=eds, interface=interface,
                             channel=channel, bitrate=bitrate, fd=fd, dbc=dbc, log=log_file,
                             reply_every=reply_every if with_joint_sim else None)
    if settings.profile == "cia402":
        _stream_cia402(traj, settings, None if fast else speed, with_joint_sim, run_dir)
        return
    protocol = protocol_for(traj.joints, traj.lower, traj.upper, traj.velocity_limit, settings)
    load = bus_budget(protocol, settings, speed / traj.dt) if not fast else None  # refused before the bus opens
    beside = emulator_beside(protocol, settings.bus, reply_every) if with_joint_sim else contextlib.nullcontext()
    with open_streamer(protocol, settings) as streamer, beside as sim:
        if load is not None:
            click.echo(_budget_text(load), err=True)
        streamer.replay(traj, speed=None if fast else speed)
        streamer.wait_for_replies()
    _print_stream_stats(f"streamed {traj.steps} steps of {len(traj.joints)} joints from {run_dir}",
                        streamer.stats.summary())
    if sim is not None:
        _print_stream_stats("joint emulator", sim.stats.summary())


def _stream_cia402(traj, settings, speed, with_joint_sim: bool, run_dir: str) -> None:

    from .can import drives_beside, open_cia402

    beside = drives_beside(traj.joints, settings, traj.dt) if with_joint_sim else contextlib.nullcontext()
    with beside as drives:
        master = open_cia402(traj.joints, settings, traj.dt, rate=None if speed is None else speed / traj.dt)
        with master:
            master.replay(traj, speed=speed)
            master.wait_for_answers()
    _print_stream_stats(f"streamed {traj.steps} steps to {len(traj.joints)} CiA 402 drives from {run_dir}",
                        master.stats.summary())
    if drives is not None:
        _print_stream_stats("emulated drives", drives.stats.summary())


def _run_can_section(run_dir: str) -> dict:
    """The can: section of the run's own experiment (its config.yaml), validated again."""
    from .experiment.config import can_section
    from .run_folder import RunFolder
    from .yamlio import Node

    section = RunFolder.open(run_dir, verify=False).config.get("can")
    return can_section(Node(section, str(Path(run_dir) / "config.yaml"), "can")) if section else {}


@cli.command()
@click.option("--robot", default="hrp2_standin", show_default=True)
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None, help="Write here (default: stdout).")
@click.option("--fd", is_flag=True, help="The CAN FD profile: ten joints' commands per 64-byte frame.")
def dbc(robot: str, output: str | None, fd: bool) -> None:
    """Write the default joint-command DBC of a robot (its joint limits as signal ranges)."""
    from .can.fd import fd_database
    from .can.protocol import default_database
    from .robot import actuated_joints

    text = (fd_database if fd else default_database)(*actuated_joints(robot)[:4]).as_dbc_string()
    if output is None:
        click.echo(text, nl=False)
    else:
        Path(output).write_bytes(text.encode())  # cantools writes CRLF line ends, kept as they are
        click.echo(f"wrote {output}", err=True)


@cli.command("joint-sim")
@click.option("--run", "run_dir", type=click.Path(), default=None,
              help="Take the joints and limits from this run folder (default: the robot's).")
@click.option("--robot", default="hrp2_standin", show_default=True, help="Robot whose joints are emulated.")
@_can_options
@click.option("--duration", type=float, default=None, help="Stop after this many seconds.")
@click.option("--cycles", type=int, default=None, help="Stop after this many SYNC frames.")
@click.option("--idle-timeout", type=float, default=None, help="Stop this many seconds after the last frame.")
@click.option("--reply-every", type=int, default=1, show_default=True, help="Answer every N-th step (0: never).")
@click.option("--dt", type=click.FloatRange(min=1e-6, max=1.0), default=0.01, show_default=True,
              help="cia402: the control period the drives expect [s] (the run's dt with --run).")
@click.option("--fault", default=None, metavar="NODE:SYNC[:heartbeat]",
              help="cia402: node NODE faults (or falls silent) at its SYNC-th cycle, to test the error path.")
def joint_sim(run_dir, robot, profile, eds, interface, channel, bitrate, fd, dbc, log_file, duration, cycles,
              idle_timeout, reply_every, dt, fault):
    """Emulate the joints: receive commands, apply them on SYNC, answer with joint states."""
    from .can import JointSimulator, JointTrajectory, protocol_for
    from .can.session import open_recorded
    from .robot import actuated_joints

    if run_dir is not None:
        traj = JointTrajectory.from_run(run_dir, report=lambda text: click.echo(text, err=True))
        joints, lower, upper, velocity, dt = traj.joints, traj.lower, traj.upper, traj.velocity_limit, traj.dt
    else:
        joints, lower, upper, velocity, _ = actuated_joints(robot)
    settings = _can_settings({}, profile=profile, eds=eds, interface=interface, channel=channel, bitrate=bitrate,
                             fd=fd, dbc=dbc, log=log_file)
    if settings.profile == "cia402":
        _refuse_given("the cia402 profile (its drives answer every SYNC)", "reply_every")
        _emulate_drives(joints, settings, dt, fault, duration, cycles, idle_timeout)
        return
    _refuse_given("the dbc profile (--profile cia402 reads it)", "dt", "fault")
    protocol = protocol_for(joints, lower, upper, velocity, settings)
    if settings.bus.interface == "virtual":
        # python-can's virtual bus joins only the buses of this process: nothing else can reach it
        click.echo("note: python-can's virtual bus reaches only its own process, so no other command can talk to "
                   "this emulator; use 'hqpbench stream RUN --with-joint-sim' (both in one process), "
                   "--interface udp_multicast (between processes) or socketcan on vcan0", err=True)
    bus = open_recorded(settings)
    sim = JointSimulator(bus, protocol, reply_every=reply_every or None)
    click.echo(f"joint emulator for {len(joints)} joints on {settings.bus.describe()}", err=True)
    try:
        sim.run(duration=duration, cycles=cycles, idle_timeout=idle_timeout)
    except KeyboardInterrupt:
        pass
    finally:
        bus.shutdown()
    _print_stream_stats("joint emulator", sim.stats.summary())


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


def _emulate_drives(joints, settings, dt, fault, duration, cycles, idle_timeout) -> None:
    import time

    from .can import drives_beside

    injected = _fault(fault)
    with drives_beside(joints, settings, dt, injected, log=True) as drives:
        click.echo(f"CiA 402 drive emulator for {len(joints)} joints (nodes 1 to {len(joints)}) on "
                   f"{settings.bus.describe()}", err=True)
        start = last_change = time.monotonic()
        seen = -1
        try:
            while True:
                time.sleep(0.05)
                now = time.monotonic()
                if drives.stats.cycles != seen:
                    seen, last_change = drives.stats.cycles, now
                if duration is not None and now - start >= duration:
                    break
                if cycles is not None and drives.stats.cycles >= cycles:
                    break
                if idle_timeout is not None and seen > 0 and now - last_change >= idle_timeout:
                    break
        except KeyboardInterrupt:
            pass
    _print_stream_stats("emulated drives", drives.stats.summary())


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
    from .can.eds import default_drives, eds_text
    from .robot import actuated_joints

    text = eds_text(robot, default_drives(actuated_joints(robot)[0]), dt, velocity_offset=velocity_offset,
                    heartbeat_ms=heartbeat_ms, file_name=Path(output).name if output else None)
    if output is None:
        click.echo(text, nl=False)
    else:
        Path(output).write_text(text)
        click.echo(f"wrote {output}", err=True)


@cli.command()
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path(file_okay=False))
@click.option("--csv", "as_csv", is_flag=True, default=True, help="The CSV copies of the streams (the only form yet).")
def export(run_dirs: tuple[str, ...], as_csv: bool) -> None:
    """Write the CSV copies of RUN_DIRS' streams (a sweep's variants keep the streams only, store:
    series); a sweep or tuning folder stands for its completed variants."""
    from .run_folder import expand_studies, export_csv

    for run in expand_studies(run_dirs):
        for path in export_csv(run):
            click.echo(str(path))


@cli.command()
@click.argument("directory", type=click.Path(file_okay=False), default="runs")
@click.option("--variants", is_flag=True, help="Also list the variants' run folders of every sweep and tuning.")
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def runs(directory: str, variants: bool, as_json: bool) -> None:
    """List the run folders in DIRECTORY: name, status (crashed: its writer died), steps, duration;
    sweep and tuning folders as such (given one, its variants)."""
    from .bench.table import render
    from .run_folder import list_runs, study_kind

    entries = list_runs(directory, variants=variants)
    if as_json:
        click.echo(json.dumps([e.as_dict() for e in entries], indent=2))
        return
    if not entries:
        click.echo(f"no run folders in {directory}")
        return
    rows = []
    for e in entries:
        path = Path(e.path)
        variant = e.kind == "run" and study_kind(path.parent.parent.parent) is not None  # STUDY/runs/VARIANT/RUN
        name = f"  {path.parent.name}/{path.name}" if variant else path.name
        size = f"{e.variants} variants" if e.kind != "run" else ("" if e.steps is None else str(e.steps))
        duration = "" if e.duration is None else f"{e.duration:.2f} s"
        version = "" if e.hqpbench_version is None else f"{e.hqpbench_version}/{e.format_version}"
        rows.append([name, e.kind, e.status, size, duration, version, e.started or ""])
        if e.status == "unreadable" and e.problem:
            rows.append([f"  {e.problem}", "", "", "", "", "", ""])
    click.echo(render(["folder", "kind", "status", "steps", "duration", "version", "started"], rows,
                      ["s"] * 7, indent=""))
    if study_kind(Path(directory)) is not None:  # given a sweep or tuning: its best variants per metric
        lines = _sweep_extremes(Path(directory))
        if lines:
            click.echo("per metric, over the completed variants:")
            for line in lines:
                click.echo(line)


_STUDY_OPTIONS = [
    click.option("-o", "--output", "parent", type=click.Path(file_okay=False), default=None,
                 help="Parent folder of the new sweep/tuning folder (default: the file's output.dir)."),
    click.option("--resume", type=click.Path(file_okay=False, exists=True), default=None,
                 help="Continue in this folder: completed variants (same configuration and source) are kept."),
    click.option("--workers", type=click.IntRange(1, 1024), default=None,
                 help="Local worker processes (default: the file's engine.workers, else every core; 1: in this "
                      "process)."),
    click.option("--scheduler", default=None, metavar="tcp://HOST:8786",
                 help="Run on this Dask scheduler instead of the local pool."),
    click.option("--tls-ca", type=click.Path(dir_okay=False, exists=True), default=None,
                 help="With --scheduler tls://...: the cluster's CA certificate (PEM)."),
    click.option("--tls-cert", type=click.Path(dir_okay=False, exists=True), default=None,
                 help="With --scheduler tls://...: this client's certificate (PEM), signed by that CA."),
    click.option("--tls-key", type=click.Path(dir_okay=False, exists=True), default=None,
                 help="With --scheduler tls://...: this client's private key (PEM)."),
    click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
                 help="Override a key of the base experiment for every variant (added to the file's set:)."),
    click.option("--store", type=click.Choice(["full", "series", "metrics"]), default=None,
                 help="What to keep of each variant (default: the file's store:, else series): full run folders, "
                      "their streams without CSV copies, or the results row and summary only."),
    click.option("--quiet", is_flag=True, help="No progress bar."),
    click.option("--json", "as_json", is_flag=True, help="Print the result as JSON."),
]


def _study_options(f):
    for option in reversed(_STUDY_OPTIONS):
        f = option(f)
    return f


def _tls_files(ca, cert, key):
    given = [v for v in (ca, cert, key) if v is not None]
    if not given:
        return None
    if len(given) != 3:
        raise click.UsageError("TLS needs all three of --tls-ca, --tls-cert and --tls-key")
    from .study.engine import TLSFiles

    return TLSFiles(*(str(Path(v).resolve()) for v in (ca, cert, key)))


def _progress_text(item) -> str:
    if item is None:
        return ""
    left = item["total"] - item["done"]
    return f"done {item['done']}, failed {item['failed']}, left {left}"


def _run_study(kind: str, file: str, parent, resume, workers, scheduler, quiet: bool, sets=(), count=None,
               store=None, pruner=None, tls=None):
    from .experiment.interrupts import exit_guard
    from .experiment.shipped import experiment_path
    from .study import load_sweep, load_tune, run_sweep
    from .study.tune import run_tune

    overrides = _overrides(sets)
    if kind == "sweep":
        spec = load_sweep(experiment_path(file), overrides, samples=count, store=store)
    else:
        spec = load_tune(experiment_path(file), overrides, trials=count, store=store, pruner=pruner)
    total = len(spec.variants) if kind == "sweep" else spec.trials
    from .progress import Progress

    unit = "variants" if kind == "sweep" else "trials"
    with Progress(total, f"{kind} {spec.name}", _progress_text, hidden=quiet, unit=unit) as bar:
        state = {"shown": 0}

        def on_progress(item):
            bar.update(item["done"] - state["shown"], item)
            state["shown"] = item["done"]

        run = run_sweep if kind == "sweep" else run_tune
        try:
            with exit_guard():
                return spec, run(spec, parent=parent, resume=resume, workers=workers, scheduler=scheduler,
                                 command=sys.argv, on_progress=on_progress, tls=tls)
        except KeyboardInterrupt as exc:
            folder = getattr(exc, "folder", None)
            how = f"hqpbench {kind} {file} --resume {folder}" if folder else "--resume FOLDER"
            click.echo(f"\ninterrupted ({getattr(exc, 'signal_name', 'SIGINT')}); the {kind} folder "
                       f"{folder or ''} keeps every finished variant; continue it with: {how}", err=True)
            sys.exit(_interrupted_code(exc))


@cli.command()
@click.argument("sweep_file", metavar="SWEEP.yaml", type=click.Path(dir_okay=False))
@_study_options
@click.option("--samples", type=click.IntRange(1, 100_000), default=None,
              help="At most this many variants (a grid's first N; random and lhs draw N).")
def sweep(sweep_file: str, parent, resume, workers, scheduler, tls_ca, tls_cert, tls_key, sets, store, quiet: bool,
          as_json: bool, samples: int | None) -> None:
    """Run every variant of a sweep file: one run folder each, a results table, figures."""
    spec, result = _run_study("sweep", sweep_file, parent, resume, workers, scheduler, quiet, sets, samples, store,
                              tls=_tls_files(tls_ca, tls_cert, tls_key))
    if as_json:
        click.echo(json.dumps({"folder": str(result.path), "status": result.status, "counts": result.counts,
                               "skipped": result.skipped, "figures": [str(p) for p in result.figures]}, indent=2))
        return
    click.echo(f"sweep folder: {result.path}")
    counts = ", ".join(f"{v} {k}" for k, v in sorted(result.counts.items()))
    click.echo(f"{len(spec.variants)} variants: {counts}" + (f" ({result.skipped} kept from before)"
                                                               if result.skipped else ""))
    click.echo(f"results: {result.path / 'results.csv'}")
    for line in _sweep_extremes(result.path, [m.name for m in spec.metrics]):
        click.echo(line)
    if result.counts.get("failed"):
        sys.exit(EXIT_SOLVE_FAILED)


def _sweep_extremes(folder: Path, names: list[str] | None = None) -> list[str]:
    """Per metric, the completed variants with its least and greatest value (a sweep has no
    objective: both ends, for the reader to pick)."""
    from .study.tables import extremes, finished_rows

    return [f"  {name}: least {lo:.6g} ({lo_id}), greatest {hi:.6g} ({hi_id})"
            for name, lo, lo_id, hi, hi_id in extremes(finished_rows(folder), names)]


@cli.command()
@click.argument("tune_file", metavar="TUNE.yaml", type=click.Path(dir_okay=False))
@_study_options
@click.option("--trials", type=click.IntRange(1, 100_000), default=None, help="The trial budget (default: the file's).")
@click.option("--pruner", type=click.Choice(["none", "median", "successive_halving", "hyperband"]), default=None,
              help="Stop trials early that cannot win (default: the file's pruner:, else none).")
def tune(tune_file: str, parent, resume, workers, scheduler, tls_ca, tls_cert, tls_key, sets, store, quiet: bool,
         as_json: bool, trials: int | None, pruner: str | None) -> None:
    """Tune an experiment's parameters with Optuna: every trial a run folder; the best as experiment files."""
    spec, result = _run_study("tune", tune_file, parent, resume, workers, scheduler, quiet, sets, trials, store,
                              pruner, _tls_files(tls_ca, tls_cert, tls_key))
    if as_json:
        click.echo(json.dumps({"folder": str(result.path), "status": result.status, "trials": result.trials,
                               "pruned": result.pruned, "best": result.best,
                               "figures": [str(p) for p in result.figures]}, indent=2))
        return
    click.echo(f"tuning folder: {result.path} ({result.trials} trials; study {spec.name} in study.db)")
    click.echo(f"{result.trials} trials: {result.feasible} met every constraint"
               + (f", {result.pruned} pruned" if spec.pruner.kind != "none" or result.pruned else "")
               + (f", {result.kept} kept from before" if result.kept else ""))
    if not result.best:
        click.echo("no trial met every constraint", err=True)
        sys.exit(EXIT_SOLVE_FAILED)
    for best in result.best:
        values = ", ".join(f"{o.metric} {v:.6g}" for o, v in zip(spec.objectives, best["values"]))
        click.echo(f"trial {best['number']}: {values}")
        for key, value in best["params"].items():
            click.echo(f"  {key} = {value:.6g}" if isinstance(value, float) else f"  {key} = {value!r}")
        click.echo(f"  experiment file: {result.path / best['file']}")


@cli.group()
def bench() -> None:
    """Benchmarks that print numbers (medians and ratios)."""


def _counts(ctx, param, value: str) -> tuple[int, ...]:
    try:
        counts = tuple(int(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter(f"{value!r}: a count or counts separated by commas, e.g. 100,300,1000") from None
    if not counts or not all(1 <= c <= 100_000 for c in counts):
        raise click.BadParameter(f"{value!r}: every count is in [1, 100000]")
    return counts


@bench.command("sweep")
@click.option("--variants", default="32", show_default=True, callback=_counts, metavar="N[,N...]",
              help="Variants per sweep; several counts (100,300,1000) measure the sweep at scale.")
@click.option("--steps", default=50, show_default=True, type=click.IntRange(1, 100_000), help="Steps per variant.")
@click.option("--workers", default=2, show_default=True, type=click.IntRange(2, 1024), help="Processes of the pool.")
@click.option("--backend", type=click.Choice(["direct", "cvxpy"]), default="direct", show_default=True)
@click.option("--store", type=click.Choice(["full", "series", "metrics"]), default=None,
              help="At scale: what each variant keeps (given, or several counts: the scale report).")
@click.option("--scheduler", default=None, metavar="local|tcp://HOST:8786",
              help="At scale, on Dask: 'local' starts a cluster of --workers processes here; the table is "
                   "compared with the local pool's.")
@click.option("--experiment", default="scenario1_prioritized", show_default=True,
              help="At scale: the shipped experiment (or file) whose variants run.")
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_sweep(variants: tuple[int, ...], steps: int, workers: int, backend: str, store: str | None,
                scheduler: str | None, experiment: str, as_json: bool) -> None:
    """Sweep throughput: sequential (with and without the run cache) against the local pool; at
    scale (--store, several --variants or --scheduler): variants per second, the client's
    memory, the folder's size and the tasks in flight at each count."""
    from .bench import sweep_bench

    if store is None and scheduler is None and len(variants) == 1:
        result = sweep_bench.run_sweep_benchmark(variants[0], steps, workers, backend)
        click.echo(json.dumps(result, indent=2) if as_json else sweep_bench.format_report(result))
        return
    if scheduler is not None and scheduler != "local" and not scheduler.startswith(("tcp://", "tls://")):
        raise click.BadParameter(f"{scheduler!r}: local, or a scheduler address such as tcp://HOST:8786",
                                 param_hint="--scheduler")

    def shown(row):
        if not as_json:
            click.echo(f"  {row['variants']} variants: {row['wall_s']:.1f} s", err=True)

    result = sweep_bench.run_scale_benchmark(variants, steps, workers, store or "series", backend, scheduler,
                                             experiment, on_sweep=shown)
    click.echo(json.dumps(result, indent=2) if as_json else sweep_bench.format_scale_report(result))


@bench.command("prune")
@click.option("--tuning", default="tune_scenario2", show_default=True, help="A shipped tuning's name or a file.")
@click.option("--pruner", type=click.Choice(["median", "successive_halving", "hyperband"]), default="median",
              show_default=True)
@click.option("--trials", type=click.IntRange(1, 100_000), default=None, help="The budget (default: the file's).")
@click.option("--workers", default=2, show_default=True, type=click.IntRange(1, 1024))
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override a key of the base experiment.")
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_prune(tuning: str, pruner: str, trials: int | None, workers: int, sets, as_json: bool) -> None:
    """Pruning's saving: a tuning without and with a pruner (same seed, same budget): time, steps, best."""
    from .bench.prune_bench import format_prune_report, run_prune_benchmark

    result = run_prune_benchmark(tuning, pruner, trials, workers, _overrides(sets))
    click.echo(json.dumps(result, indent=2) if as_json else format_prune_report(result))


@bench.command("solver")
@click.option("--repeats", default=200, show_default=True, help="Timed solves per method.")
@click.option("--seed", default=0, show_default=True)
@click.option("--solver", "cvxpy_solver", default=None, help="cvxpy solver for the cvxpy and naive rows.")
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_solver(repeats: int, seed: int, cvxpy_solver: str | None, as_json: bool) -> None:
    """Time both backends on an HRP-2-sized stack against a naive cascade and DAQP's own."""
    from .bench import solver_bench

    results = solver_bench.run_solver_benchmark(repeats=repeats, seed=seed, cvxpy_solver=cvxpy_solver)
    click.echo(json.dumps(solver_bench.as_json(results), indent=2) if as_json else solver_bench.format_report(results))


@bench.command("corpus")
@click.option("--steps", default=40, show_default=True, help="Steps recorded per run of the grid.")
@click.option("--every", default=1, show_default=True, help="Keep every N-th recorded stack.")
@click.option("--random", "random_count", default=1000, show_default=True, help="Random hard stacks.")
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_corpus(steps: int, every: int, random_count: int, as_json: bool) -> None:
    """Every solver configuration on real stacks (3 robots, a grid of rho, gains, d_min) and
    random hard ones: failures, fallback share, worst error against the reference."""
    from .bench.corpus import format_report, run_corpus

    result = run_corpus(steps, every, random_count)
    click.echo(json.dumps(result, indent=2) if as_json else format_report(result))


@bench.command("warm")
@click.option("--steps", default=40, show_default=True, help="Steps recorded per run of the corpus grid.")
@click.option("--every", default=1, show_default=True, help="Keep every N-th recorded stack.")
@click.option("--random", "random_count", default=200, show_default=True, help="Random hard stacks.")
@click.option("-o", "--output", default=None, type=click.Path(dir_okay=False),
              help="Also write the JSON result here (with date and machine).")
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_warm(steps: int, every: int, random_count: int, output: str | None, as_json: bool) -> None:
    """Warm-started solves against reset ones on the stack corpus: worst difference in x and
    in level values, and rows reported violated by one and not the other."""
    from .bench.warm_start import format_report, run

    result = run(steps, every, random_count)
    if output:
        Path(output).write_text(json.dumps(result, indent=2) + "\n")
    click.echo(json.dumps(result, indent=2) if as_json else format_report(result))


@bench.command("scaling")
@click.option("--repeats", default=30, show_default=True, help="Timed control steps per size.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None, help="Also draw the figure here.")
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_scaling(repeats: int, plot_path: str | None, as_json: bool) -> None:
    """How the solve cost grows with variables, collision rows and levels (both backends, DAQP's own)."""
    from .bench import scaling

    result = scaling.run_scaling(repeats)
    if plot_path:
        scaling.plot(result, plot_path)
    click.echo(json.dumps(result, indent=2) if as_json else scaling.format_report(result))


@bench.command("kinematics")
@click.option("--repeats", default=2000, show_default=True, help="Timed updates.")
@click.option("--seed", default=0, show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_kinematics(repeats: int, seed: int, as_json: bool) -> None:
    """Time one full kinematics update of the humanoid (FK, Jacobians, CoM, 33 pairs)."""
    from .bench.kinematics_bench import format_report, run_kinematics_benchmark

    result = run_kinematics_benchmark(repeats=repeats, seed=seed)
    click.echo(json.dumps(result, indent=2, default=float) if as_json else format_report(result))


@bench.command("run")
@click.argument("experiment", type=click.Path(dir_okay=False), default="scenario1_prioritized")
@click.option("--steps", default=300, show_default=True, help="Control steps per backend.")
@click.option("--backend", "backends", multiple=True, type=click.Choice(["direct", "cvxpy"]),
              help="Backends to time (default: both).")
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_run(experiment: str, steps: int, backends: tuple[str, ...], as_json: bool) -> None:
    """Per-step cost of EXPERIMENT (default Scenario 1) with both solver backends."""
    from .bench import run_bench
    from .experiment.shipped import experiment_path

    results = run_bench.run_step_benchmark(experiment_path(experiment), steps, backends or ("direct", "cvxpy"))
    click.echo(json.dumps(run_bench.as_json(experiment, results), indent=2) if as_json
               else run_bench.format_report(experiment, results))


@bench.command("can")
@click.argument("run_dir", type=click.Path(), required=False)
@click.option("--rate", type=float, default=1000.0, show_default=True, help="Cycles per second [Hz].")
@click.option("--duration", type=float, default=10.0, show_default=True, help="Seconds of streaming.")
@click.option("--reply-every", type=int, default=1, show_default=True,
              help="The emulator answers every N-th step (0: never).")
@click.option("--reply-joints", type=int, default=1, show_default=True,
              help="Joint states per answer, taken in turn (0: all 28).")
@click.option("--profile", type=click.Choice(["dbc", "fd", "cia402"]), default="dbc", show_default=True,
              help="dbc: one classic frame per joint; fd: joints packed into 64-byte CAN FD frames; cia402: "
                   "CANopen drives, emulated in a second process.")
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_can(run_dir, rate, duration, reply_every, reply_joints, profile, as_json):
    """Stream a run's joints on the virtual bus at RATE to the emulator: losses, jitter, latency."""
    from .bench import can_bench

    if profile == "cia402":
        result = can_bench.run_cia402_benchmark(run_dir, rate, duration)
        report = can_bench.format_cia402_report
    else:
        result = can_bench.run_can_benchmark(run_dir, rate, duration, reply_every or None, reply_joints or None,
                                             profile)
        report = can_bench.format_report
    click.echo(json.dumps(result, indent=2, default=float) if as_json else report(result))


def main(argv: list[str] | None = None) -> None:
    """Entry point: one clear line and a non-zero exit for every expected error."""
    single_threaded_unless_set()  # before numpy loads: this module imports it only inside commands
    try:
        cli.main(args=argv, prog_name="hqpbench", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("interrupted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except HQPBenchError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(_exit_code(exc))
    except KeyboardInterrupt as exc:
        click.echo("interrupted", err=True)
        sys.exit(_interrupted_code(exc))


if __name__ == "__main__":  # pragma: no cover
    main()
