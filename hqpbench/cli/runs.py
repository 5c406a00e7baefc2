"""Commands that make and read run folders: run, plot, view, video, paper, export, runs."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from ..exceptions import InputFileError
from .app import EXIT_SOLVE_FAILED, cli, interrupted_code
from .common import (
    BACKEND,
    SET_HELP,
    overrides,
    parse_formats,
    print_stats,
    refuse_given,
    residual_text,
    sweep_extremes,
)
from .hil import can_cli, can_options


@cli.command()
@click.argument("experiment", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "out_dir", type=click.Path(file_okay=False), default=None,
              help="Parent folder of the run folder (default: the experiment's output.dir, runs/).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help=SET_HELP)
@click.option("--backend", type=BACKEND, default=None,
              help="Override the experiment's solver backend.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--can", "stream_can", is_flag=True, help="Stream every step's joint commands on CAN, live.")
@click.option("--record-stacks", is_flag=True, help="Also store every step's levels (A, b, C, d) in the run folder.")
@click.option("--strict", is_flag=True, help="Exit 3 when a hard level (the constraints, or one marked hard: true) "
              "was violated, though the run completed.")
@click.option("--closed-loop", is_flag=True, default=None,
              help="With --can: each step starts from the joints' measured positions (can.closed_loop).")
@click.option("--with-joint-sim", is_flag=True, help="With --can: the profile's joint emulator answers in this "
              "process (for the virtual bus), with the experiment's can.drive_model.")
@can_options
def run(experiment: str, out_dir: str | None, sets: tuple[str, ...], backend: str | None, quiet: bool,
        stream_can: bool, record_stacks: bool, strict: bool, closed_loop, with_joint_sim: bool, profile, eds,
        interface, channel, bitrate, fd, dbc, log_file, buses) -> None:
    """Run EXPERIMENT (a YAML file, or a shipped experiment by name) and write a new run folder."""
    from ..experiment import load_experiment, run_experiment
    from ..experiment.emulated import hil_facts
    from ..experiment.interrupts import exit_guard
    from ..experiment.shipped import experiment_path
    from ..hil import open_live_stream, per_bus

    if not stream_can:
        refuse_given("a run without --can (nothing is streamed)", "profile", "eds", "interface", "channel", "bitrate",
                     "fd", "dbc", "log_file", "buses", "closed_loop", "with_joint_sim")
    config = load_experiment(experiment_path(experiment), overrides(sets))
    live = open_live_stream(config, with_emulator=with_joint_sim, closed_loop=closed_loop,
                            **can_cli(profile, eds, interface, channel, bitrate, fd, dbc, log_file, buses)) \
        if stream_can else None
    closed = live is not None and live.closed_loop
    try:
        from ..progress import Progress

        with Progress(config.steps, config.name, residual_text, hidden=quiet) as bar:
            def on_step(info):
                if live is not None:
                    live(info)
                bar.update(1, info)

            try:
                with exit_guard():
                    result = run_experiment(config, out_dir=out_dir, command=sys.argv, on_step=on_step,
                                            backend=backend, record_stacks=record_stacks,
                                            feedback=live.feedback if closed else None,
                                            hil=hil_facts(live) if closed else None)
            except KeyboardInterrupt as exc:
                what = getattr(exc, "signal_name", "SIGINT")
                folder = getattr(exc, "folder", None)
                where = f" {folder}" if folder else ""
                click.echo(f"\ninterrupted ({what}); the run folder{where} keeps every step computed so far", err=True)
                sys.exit(interrupted_code(exc))
    finally:
        if live is not None:
            live.close()
            print_stats("CAN stream", live.stats.summary(), per_bus(live.stats))
            if closed:
                late = dict(zip(live.names, live.late))
                missing = {n: int(m) for n, m in zip(live.names, live.missing) if m}
                click.echo("  answers missing per joint: " + (", ".join(
                    f"{n} {m}" + (f" ({late[n]} came late)" if late.get(n) else "") for n, m in missing.items())
                    or "none"))
            if live.emulator is not None:
                print_stats("joint emulator", live.emulator.stats.summary(), per_bus(live.emulator.stats))
    click.echo(f"run folder: {result.path}")
    click.echo(f"status: {result.status} after {result.steps} of {config.steps} steps")
    gaze = result.summary.get("gaze_deg", {})
    for name, res in result.summary.get("tasks", {}).items():
        angle = (f"; angle {gaze[name]['initial']:.3g} -> {gaze[name]['final']:.3g} deg (min {gaze[name]['min']:.3g})"
                 if name in gaze else "")
        click.echo(f"  {name:<24} residual {res['initial']:.4g} -> {res['final']:.4g} (max {res['max']:.4g}){angle}")
    fallbacks = {name: n for name, n in result.summary.get("fallbacks", {}).items() if n}
    if fallbacks:
        click.echo("  steps answered by a fallback solver: " + ", ".join(f"{k} {v}" for k, v in fallbacks.items()))
    flat = {name: v for name, v in (result.summary.get("no_interior") or {}).items() if v["steps"]}
    if flat:
        where = ", ".join(f"{k} at {v['steps']} of {result.steps} steps (first {v['first_step']})"
                          for k, v in flat.items())
        click.echo("  levels in a set without interior (their values move with round-off; rho > 0 on the task "
                   f"levels above avoids it, docs/cascade.md): {where}")
    tracking = {k: v for k, v in result.summary.get("tracking_error_max", {}).items() if v is not None}
    if tracking:
        worst = max(tracking, key=tracking.get)
        click.echo(f"  tracking error |measured - commanded|: worst {tracking[worst]:.3g} ({worst}); every joint's "
                   "in summary.json")
    timing = result.summary.get("timing_ms", {})
    if timing:
        click.echo("  per step [ms], median (p95): " + ", ".join(
            f"{k} {v['median']:.3f} ({v['p95']:.3f})" for k, v in timing.items()))
    violations = result.summary.get("violations") or []
    if violations:
        more = f" (and {len(violations) - 1} more in summary.json)" if len(violations) > 1 else ""
        click.echo(f"  hard levels violated: {violations[0]}{more}")
    if result.status != "completed":
        click.echo(f"error: {result.error.splitlines()[0] if result.error else result.status}", err=True)
        sys.exit(EXIT_SOLVE_FAILED)
    if violations and (strict or config.strict):
        said = "--strict" if strict else f"strict: true in {config.path}"
        click.echo(f"error: {said}: {len(violations)} violation(s) of a hard level", err=True)
        sys.exit(EXIT_SOLVE_FAILED)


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
    from ..plots.figures import plot_illustrations, plot_runs
    from ..run_folder import expand_studies, study_kind

    formats = parse_formats(fmt)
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
        from ..illustration_sets import compute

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
    from ..view import write_view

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

    from ..run_folder import expand_studies, study_kind
    from ..view.video import write_video

    expanded = expand_studies(run_dirs)
    if len(expanded) > 4 and any(study_kind(Path(p)) for p in run_dirs):
        raise InputFileError(run_dirs[0], None, f"{len(expanded)} completed variants; a video shows at most 4 side "
                             "by side: pass the variants' run folders (`hqpbench runs FOLDER` lists them) or use "
                             "`hqpbench view FOLDER`")
    run_dirs = tuple(map(str, expanded))
    tty = sys.stderr.isatty()
    shown = {"at": time.monotonic(), "frames": 0}
    started = time.monotonic()

    def progress(done: int, total: int) -> None:  # a live line on a terminal, a line every 5 s in a log
        shown["frames"] = total
        if quiet:
            return
        if tty:
            if done == total or done % 25 == 0:
                click.echo(f"\rframe {done}/{total}", err=True, nl=done == total)
        elif done == total or time.monotonic() - shown["at"] >= 5.0:
            shown["at"] = time.monotonic()
            click.echo(f"frame {done}/{total}", err=True)

    path = write_video(run_dirs, output, fps=fps, gif=gif, progress=progress)
    seconds, frames = time.monotonic() - started, shown["frames"]
    speed = f", {frames} frames in {seconds:.1f} s, {1e3 * seconds / frames:.0f} ms a frame" if frames else ""
    click.echo(f"{path} ({path.stat().st_size / 1e6:.2f} MB{speed})")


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
    from ..experiment.shipped import experiments_dir as shipped
    from ..paper import make_paper

    written = make_paper(experiments_dir or shipped(), runs_dir, out_dir, parse_formats(fmt), rerun=rerun,
                         report=lambda text: click.echo(text, err=True), videos=not no_videos)
    click.echo(f"{len(written)} files in {out_dir}")


@cli.command()
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path(file_okay=False))
@click.option("--csv", "as_csv", is_flag=True, default=True, help="The CSV copies of the streams (the only form yet).")
@click.option("--summary", "summary", type=click.Path(dir_okay=False), default=None,
              help="Instead, write one sweep or tuning folder's command, times and finished rows as JSON "
                   "(what docs/data keeps of a study).")
def export(run_dirs: tuple[str, ...], as_csv: bool, summary: str | None) -> None:
    """Write the CSV copies of RUN_DIRS' streams (a sweep's variants keep the streams only, store:
    series); a sweep or tuning folder stands for its completed variants."""
    from ..run_folder import expand_studies, export_csv, study_kind

    if summary is not None:
        from ..study.tables import docs_file

        if len(run_dirs) != 1 or study_kind(Path(run_dirs[0])) is None:
            raise click.UsageError(f"--summary takes one sweep or tuning folder, got {' '.join(run_dirs)}")
        Path(summary).write_text(json.dumps(docs_file(run_dirs[0]), indent=1) + "\n")
        click.echo(summary)
        return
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
    from ..bench.table import render
    from ..run_folder import list_runs, study_kind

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
        broken = "" if not e.violations else f"{e.violations} hard"
        rows.append([name, e.kind, e.status, size, duration, e.backend or "", broken, version, e.started or ""])
        if e.status == "unreadable" and e.problem:
            rows.append([f"  {e.problem}", "", "", "", "", "", "", "", ""])
    click.echo(render(["folder", "kind", "status", "steps", "duration", "backend", "violations", "version", "started"],
                      rows, ["s"] * 9, indent=""))
    if study_kind(Path(directory)) is not None:  # given a sweep or tuning: its best variants per metric
        lines = sweep_extremes(Path(directory))
        if lines:
            click.echo("per metric, over the completed variants:")
            for line in lines:
                click.echo(line)
