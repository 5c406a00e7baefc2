"""Benchmarks that print numbers (medians and ratios side by side), each with --json."""

from __future__ import annotations

import json
from pathlib import Path

import click

from .app import cli
from .common import BACKEND, overrides
from .hil import PROFILE_HELP, ProfileChoice, refuse_unread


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


OUTPUT = click.option("-o", "--output", default=None, type=click.Path(dir_okay=False),
                      help="Also write the JSON result here, with the machine, the date and this command.")


def _write(output: str | None, name: str, result: dict) -> None:
    if output:
        import sys

        from ..bench.machine import benchmark_file

        Path(output).write_text(json.dumps(benchmark_file(name, sys.argv[1:], result), indent=2, default=float)
                                + "\n")


@bench.command("sweep")
@click.option("--variants", default="32", show_default=True, callback=_counts, metavar="N[,N...]",
              help="Variants per sweep; several counts (100,300,1000) measure the sweep at scale.")
@click.option("--steps", default=50, show_default=True, type=click.IntRange(1, 100_000), help="Steps per variant.")
@click.option("--workers", default=2, show_default=True, type=click.IntRange(2, 1024), help="Processes of the pool.")
@click.option("--backend", type=BACKEND, default="direct",
              show_default=True)
@click.option("--store", type=click.Choice(["full", "series", "metrics"]), default=None,
              help="At scale: what each variant keeps (given, or several counts: the scale report).")
@click.option("--scheduler", default=None, metavar="local|tcp://HOST:8786",
              help="At scale, on Dask: 'local' starts a cluster of --workers processes here; the table is "
                   "compared with the local pool's.")
@click.option("--experiment", default="scenario1_prioritized", show_default=True,
              help="At scale: the shipped experiment (or file) whose variants run.")
@OUTPUT
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_sweep(variants: tuple[int, ...], steps: int, workers: int, backend: str, store: str | None,
                scheduler: str | None, experiment: str, output: str | None, as_json: bool) -> None:
    """Sweep throughput: sequential (with and without the run cache) against the local pool; at
    scale (--store, several --variants or --scheduler): variants per second, the client's
    memory, the folder's size and the tasks in flight at each count."""
    from ..bench import sweep_bench

    if store is None and scheduler is None and len(variants) == 1:
        result = sweep_bench.run_sweep_benchmark(variants[0], steps, workers, backend)
        _write(output, "sweep", result)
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
    _write(output, "sweep at scale", result)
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
    from ..bench.prune_bench import format_prune_report, run_prune_benchmark

    result = run_prune_benchmark(tuning, pruner, trials, workers, overrides(sets))
    click.echo(json.dumps(result, indent=2) if as_json else format_prune_report(result))


@bench.command("solver")
@click.option("--repeats", default=200, show_default=True, help="Timed solves per method.")
@click.option("--seed", default=0, show_default=True)
@click.option("--solver", "cvxpy_solver", default=None, help="cvxpy solver for the cvxpy and naive rows.")
@OUTPUT
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_solver(repeats: int, seed: int, cvxpy_solver: str | None, output: str | None, as_json: bool) -> None:
    """Time both backends on an HRP-2-sized stack against a naive cascade and DAQP's own."""
    from ..bench import solver_bench

    results = solver_bench.run_solver_benchmark(repeats=repeats, seed=seed, cvxpy_solver=cvxpy_solver)
    _write(output, "solver", solver_bench.as_json(results))
    click.echo(json.dumps(solver_bench.as_json(results), indent=2) if as_json else solver_bench.format_report(results))


@bench.command("corpus")
@click.option("--steps", default=40, show_default=True, help="Steps recorded per run of the grid.")
@click.option("--every", default=1, show_default=True, help="Keep every N-th recorded stack.")
@click.option("--random", "random_count", default=1000, show_default=True, help="Random hard stacks.")
@OUTPUT
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_corpus(steps: int, every: int, random_count: int, output, as_json: bool) -> None:
    """Every solver configuration on real stacks (3 robots, a grid of rho, gains, d_min) and
    random hard ones: failures, fallback share, worst error against the reference."""
    from ..bench.corpus import format_report, run_corpus

    result = run_corpus(steps, every, random_count)
    _write(output, "corpus", result)
    click.echo(json.dumps(result, indent=2) if as_json else format_report(result))


@bench.command("accuracy")
@click.option("--stacks", type=click.IntRange(1, 100_000), default=200, show_default=True,
              help="Seeded random stacks (conflicting levels, dependent rows, infeasible pairs; rho = 0).")
@OUTPUT
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_accuracy(stacks: int, output, as_json: bool) -> None:
    """Each backend and QP solver alone (no fallback) against the reference: failures, worst
    relative error of a level value, time of a level QP."""
    from ..bench.accuracy import format_report, run_accuracy

    result = run_accuracy(stacks)
    _write(output, "accuracy", result)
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
    from ..bench.warm_start import format_report, run

    result = run(steps, every, random_count)
    if output:
        Path(output).write_text(json.dumps(result, indent=2) + "\n")
    click.echo(json.dumps(result, indent=2) if as_json else format_report(result))


@bench.command("scaling")
@click.option("--repeats", default=30, show_default=True, help="Timed control steps per size.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None, help="Also draw the figure here.")
@OUTPUT
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_scaling(repeats: int, plot_path: str | None, output: str | None, as_json: bool) -> None:
    """How the solve cost grows with variables, collision rows and levels (both backends, DAQP's own)."""
    from ..bench import scaling

    result = scaling.run_scaling(repeats)
    _write(output, "scaling", result)
    if plot_path:
        scaling.plot(result, plot_path)
    click.echo(json.dumps(result, indent=2) if as_json else scaling.format_report(result))


@bench.command("kinematics")
@click.option("--repeats", default=2000, show_default=True, help="Timed updates.")
@click.option("--seed", default=0, show_default=True)
@OUTPUT
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_kinematics(repeats: int, seed: int, output, as_json: bool) -> None:
    """Time one full kinematics update of the humanoid (FK, Jacobians, CoM, 33 pairs)."""
    from ..bench import kinematics_bench

    timing = kinematics_bench.run_kinematics_benchmark(repeats=repeats, seed=seed)
    result = kinematics_bench.as_json(timing)
    _write(output, "kinematics", result)
    click.echo(json.dumps(result, indent=2) if as_json else kinematics_bench.format_report(timing))


@bench.command("run")
@click.argument("experiment", type=click.Path(dir_okay=False), default="scenario1_prioritized")
@click.option("--steps", default=300, show_default=True, help="Control steps per backend.")
@click.option("--backend", "backends", multiple=True, type=BACKEND,
              help="Backends to time (default: compiled, direct, cvxpy).")
@OUTPUT
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_run(experiment: str, steps: int, backends: tuple[str, ...], output: str | None, as_json: bool) -> None:
    """Per-step cost of EXPERIMENT (default Scenario 1) with each solver backend."""
    from ..bench import run_bench
    from ..experiment.shipped import experiment_path

    results = run_bench.run_step_benchmark(experiment_path(experiment), steps, backends or run_bench.DEFAULT_BACKENDS)
    _write(output, "control step", run_bench.as_json(experiment, results))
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
@click.option("--profile", type=ProfileChoice(), default="dbc", show_default=True,
              help=PROFILE_HELP + " A CANopen profile's emulator runs in a second process.")
@click.option("--buses", type=click.IntRange(1, 28), default=1, show_default=True,
              help="Split the joints over this many buses (each its own frames, SYNC and emulator).")
@OUTPUT
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def bench_can(run_dir, rate, duration, reply_every, reply_joints, profile, buses, output, as_json):
    """Stream a run's joints on the virtual bus at RATE to the emulator: losses, jitter, latency."""
    from ..bench import can_bench

    refuse_unread(profile, "reply_every", "reply_joints")
    result = can_bench.run_benchmark(run_dir, rate, duration, reply_every or None, reply_joints or None, profile,
                                     buses)
    _write(output, "can", result)
    click.echo(json.dumps(result, indent=2, default=float) if as_json else can_bench.format_any(result))
