"""The ``hqpbench`` command line: parses, calls one library function, prints."""

from __future__ import annotations

import json
import logging
import sys

import click

from . import __version__
from .exceptions import (
    HQPBenchError,
    InputFileError,
    InvalidStackError,
    LevelSolveError,
    RobotModelError,
    RunFolderError,
    TaskError,
)

#: exit codes: 2 bad input (also click's usage errors), 3 a solve or run failed, 4 missing
#: dependency, 130 interrupted
EXIT_BAD_INPUT, EXIT_SOLVE_FAILED, EXIT_UNAVAILABLE, EXIT_INTERRUPTED = 2, 3, 4, 130


def _exit_code(exc: HQPBenchError) -> int:
    if isinstance(exc, (InputFileError, InvalidStackError, RobotModelError, TaskError, RunFolderError)):
        return EXIT_BAD_INPUT
    if isinstance(exc, LevelSolveError):
        return EXIT_SOLVE_FAILED
    return EXIT_UNAVAILABLE


@click.group()
@click.version_option(__version__, prog_name="hqpbench")
@click.option("-v", "--verbose", count=True, help="Log more (-v info, -vv debug).")
def cli(verbose: int) -> None:
    """Reproducible experiments for prioritized whole-body control."""
    level = logging.WARNING - 10 * min(verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")


def _solution_table(sol) -> str:
    lines = [f"backend {sol.backend}, solver {sol.solver}", "x = [" + ", ".join(f"{v:.6g}" for v in sol.x) + "]", ""]
    header = f"{'level':<16}{'value':>14}{'|A x - b|':>12}{'viol/ineq':>11}{'status':>20}{'solve ms':>10}"
    lines += [header, "-" * len(header)]
    for r in sol.levels:
        res = float((r.equality_residual @ r.equality_residual) ** 0.5)
        n_in = len(r.satisfied) + len(r.violated)
        lines.append(f"{r.name[:15]:<16}{r.value:>14.6g}{res:>12.3g}{f'{len(r.violated)}/{n_in}':>11}"
                     f"{r.status:>20}{1e3 * (r.build_time + r.solve_time):>10.3f}")
        if len(r.violated):
            lines.append(f"{'':<16}violated rows: {r.violated.tolist()}")
    lines.append(f"total {1e3 * sol.total_time:.3f} ms (min-norm step {1e3 * sol.min_norm_time:.3f} ms)")
    return "\n".join(lines)


@cli.command()
@click.argument("stack", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
@click.option("--backend", type=click.Choice(["cvxpy", "direct"]), default="cvxpy", show_default=True)
@click.option("--solver", default=None, help="QP solver (cvxpy: CLARABEL, OSQP, ...; direct: daqp, osqp).")
@click.option("--no-min-norm", is_flag=True, help="Skip the final minimal-norm step.")
def solve(stack: str, as_json: bool, backend: str, solver: str | None, no_min_norm: bool) -> None:
    """Solve the stack of levels in STACK (JSON or YAML) and report every level."""
    from .hqp import HierarchicalSolver
    from .stackfile import load_stack

    spec = load_stack(stack)
    min_norm = spec.min_norm and not no_min_norm
    sol = HierarchicalSolver(backend=backend, solver=solver, min_norm=min_norm).solve(spec.levels)
    if as_json:
        click.echo(json.dumps({"stack": spec.path, "min_norm": min_norm, **sol.as_dict()}, indent=2))
    else:
        click.echo(_solution_table(sol))


def _overrides(values: tuple[str, ...]):
    from .experiment.overrides import parse_override

    return [parse_override(v) for v in values]


_SET_HELP = "Override a key of the experiment, e.g. --set dt=0.005 --set levels[1].tasks[0].gain=0.3."


@cli.command()
@click.argument("experiment", type=click.Path(dir_okay=False))
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help=_SET_HELP)
def validate(experiment: str, sets: tuple[str, ...]) -> None:
    """Check an experiment file (schema, robot names, initial posture) without running it."""
    from .experiment import build_experiment, load_experiment

    config = load_experiment(experiment, _overrides(sets))
    exp = build_experiment(config)
    try:
        rows = [(lv.name, t.name, t.kind) for lv in exp.levels for t in lv.tasks]
    finally:
        exp.close()
    click.echo(f"{experiment}: valid; {config.steps} steps of {config.dt} s, {len(exp.levels)} levels, "
               f"{len(rows)} tasks, robot {config.robot}")
    for level, task, kind in rows:
        click.echo(f"  {level:<20} {task:<24} {kind}")


@cli.command()
@click.argument("experiment", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "out_dir", type=click.Path(file_okay=False), default=None,
              help="Parent folder of the run folder (default: the experiment's output.dir, runs/).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help=_SET_HELP)
@click.option("--backend", type=click.Choice(["direct", "cvxpy"]), default=None,
              help="Override the experiment's solver backend.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def run(experiment: str, out_dir: str | None, sets: tuple[str, ...], backend: str | None, quiet: bool) -> None:
    """Run EXPERIMENT (YAML) and write a new run folder."""
    from .experiment import load_experiment, run_experiment

    config = load_experiment(experiment, _overrides(sets))
    with click.progressbar(length=config.steps, label=config.name, file=sys.stderr,
                           item_show_func=_residual_text, hidden=quiet) as bar:
        def on_step(info):
            bar.update(1, info)

        try:
            result = run_experiment(config, out_dir=out_dir, command=sys.argv, on_step=on_step, backend=backend)
        except KeyboardInterrupt:
            click.echo("\ninterrupted; the run folder keeps every step computed so far", err=True)
            sys.exit(EXIT_INTERRUPTED)
    click.echo(f"run folder: {result.path}")
    click.echo(f"status: {result.status} after {result.steps} of {config.steps} steps")
    for name, res in result.summary.get("tasks", {}).items():
        click.echo(f"  {name:<24} residual {res['initial']:.4g} -> {res['final']:.4g} (max {res['max']:.4g})")
    timing = result.summary.get("timing_ms", {})
    if timing:
        click.echo("  per step [ms], median (p95): " + ", ".join(
            f"{k} {v['median']:.3f} ({v['p95']:.3f})" for k, v in timing.items()))
    if result.status != "completed":
        click.echo(f"error: {result.error.splitlines()[0] if result.error else result.status}", err=True)
        sys.exit(EXIT_SOLVE_FAILED)


def _residual_text(info) -> str:
    if info is None:
        return ""
    return "  ".join(f"{name} {value:.3g}" for name, value in list(info.residuals.items())[-3:])


def _formats(text: str) -> tuple[str, ...]:
    formats = tuple(f.strip().lower() for f in text.split(",") if f.strip())
    bad = [f for f in formats if f not in ("pdf", "png", "svg")]
    if bad or not formats:
        raise click.BadParameter(f"{text!r}: give a comma-separated list of pdf, png, svg", param_hint="--format")
    return formats


@cli.command()
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", "out_dir", default="plots", show_default=True, type=click.Path(file_okay=False))
@click.option("--format", "fmt", default="pdf,png", show_default=True, help="Comma-separated: pdf, png, svg.")
@click.option("--illustrations", is_flag=True, help="Also draw Fig. 1, 3 and 4 from solved 2-D stacks.")
def plot(run_dirs: tuple[str, ...], out_dir: str, fmt: str, illustrations: bool) -> None:
    """Regenerate the figures of stored RUN_DIRS (never re-simulates)."""
    from .plots.figures import plot_illustrations, plot_runs

    formats = _formats(fmt)
    written = plot_runs(run_dirs, out_dir, formats)
    if illustrations:
        written += plot_illustrations(out_dir, formats)
    for path in written:
        click.echo(str(path))


@cli.command()
@click.option("-o", "--output", "out_dir", default="plots", show_default=True, type=click.Path(file_okay=False))
@click.option("--runs", "runs_dir", default="runs", show_default=True, type=click.Path(file_okay=False))
@click.option("--experiments", "experiments_dir", default="experiments", show_default=True,
              type=click.Path(file_okay=False))
@click.option("--format", "fmt", default="pdf,png", show_default=True)
@click.option("--rerun", is_flag=True, help="Run every experiment again instead of reusing matching runs.")
def paper(out_dir: str, runs_dir: str, experiments_dir: str, fmt: str, rerun: bool) -> None:
    """Run (or reuse) the paper's experiments and regenerate every figure into plots/."""
    from .paper import make_paper

    written = make_paper(experiments_dir, runs_dir, out_dir, _formats(fmt), rerun=rerun,
                         report=lambda text: click.echo(text, err=True))
    click.echo(f"{len(written)} files in {out_dir}")


@cli.group()
def bench() -> None:
    """Benchmarks that print numbers (medians and ratios)."""


@bench.command("solver")
@click.option("--repeats", default=200, show_default=True, help="Timed solves per method.")
@click.option("--seed", default=0, show_default=True)
@click.option("--solver", "cvxpy_solver", default=None, help="cvxpy solver for the cvxpy and naive rows.")
def bench_solver(repeats: int, seed: int, cvxpy_solver: str | None) -> None:
    """Time both backends on an HRP-2-sized stack against a naive cascade and DAQP's own."""
    from .bench.solver_bench import format_report, run_solver_benchmark

    click.echo(format_report(run_solver_benchmark(repeats=repeats, seed=seed, cvxpy_solver=cvxpy_solver)))


@bench.command("kinematics")
@click.option("--repeats", default=2000, show_default=True, help="Timed updates.")
@click.option("--seed", default=0, show_default=True)
def bench_kinematics(repeats: int, seed: int) -> None:
    """Time one full kinematics update of the humanoid (FK, Jacobians, CoM, 33 pairs)."""
    from .bench.kinematics_bench import format_report, run_kinematics_benchmark

    click.echo(format_report(run_kinematics_benchmark(repeats=repeats, seed=seed)))


@bench.command("run")
@click.argument("experiment", type=click.Path(dir_okay=False), default="experiments/scenario1_prioritized.yaml")
@click.option("--steps", default=300, show_default=True, help="Control steps per backend.")
@click.option("--backend", "backends", multiple=True, type=click.Choice(["direct", "cvxpy"]),
              help="Backends to time (default: both).")
def bench_run(experiment: str, steps: int, backends: tuple[str, ...]) -> None:
    """Per-step cost of EXPERIMENT (default Scenario 1) with both solver backends."""
    from .bench.run_bench import format_report, run_step_benchmark

    results = run_step_benchmark(experiment, steps, backends or ("direct", "cvxpy"))
    click.echo(format_report(experiment, results))


def main(argv: list[str] | None = None) -> None:
    """Entry point: one clear line and a non-zero exit for every expected error."""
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
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":  # pragma: no cover
    main()
