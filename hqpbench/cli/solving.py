"""Commands on stacks, experiment files and robots: solve, solvers, schema, validate, describe, experiments."""

from __future__ import annotations

import json
from pathlib import Path

import click

from ..exceptions import HQPBenchError
from .app import cli
from .common import BACKEND, SET_HELP, overrides


def _solution_table(sol) -> str:
    lines = [f"backend {sol.backend}, solver {sol.solver}", "x = [" + ", ".join(f"{v:.6g}" for v in sol.x) + "]", ""]
    header = (f"{'level':<16}{'value':>14}{'|A x - b|':>12}{'viol/ineq':>11}{'status':>20}{'solver':>12}"
              f"{'build ms':>10}{'solve ms':>10}")
    lines += [header, "-" * len(header)]
    for r in sol.levels:
        res = float((r.equality_residual @ r.equality_residual) ** 0.5)
        n_in = len(r.satisfied) + len(r.violated)
        solver = r.solver + ("*" if r.fallback else "")
        lines.append(f"{r.name[:15]:<16}{r.value:>14.6g}{res:>12.3g}{f'{len(r.violated)}/{n_in}':>11}"
                     f"{r.status:>20}{solver:>12}{1e3 * r.build_time:>10.3f}{1e3 * r.solve_time:>10.3f}")
        if len(r.violated):
            lines.append(f"{'':<16}violated rows: {r.violated.tolist()}")
    lines.append(f"total {1e3 * sol.total_time:.3f} ms: build (the level's numbers into its QP) + solve (the QP "
                 f"solver), every level and the min-norm step ({1e3 * sol.min_norm_time:.3f} ms)"
                 + (f"; * {sol.fallbacks} level(s) answered by a fallback solver" if sol.fallbacks else ""))
    return "\n".join(lines)


@cli.command()
@click.argument("stack", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
@click.option("--backend", type=BACKEND, default="cvxpy",
              show_default=True)
@click.option("--solver", default=None, help="QP solver (cvxpy: DAQP, CLARABEL, OSQP, ...; direct: daqp, osqp).")
@click.option("--no-min-norm", is_flag=True, help="Skip the final minimal-norm step.")
def solve(stack: str, as_json: bool, backend: str, solver: str | None, no_min_norm: bool) -> None:
    """Solve the stack of levels in STACK (JSON or YAML) and report every level."""
    from ..hqp import HierarchicalSolver
    from ..stackfile import load_stack

    spec = load_stack(stack)
    min_norm = spec.min_norm and not no_min_norm
    sol = HierarchicalSolver(backend=backend, solver=solver, min_norm=min_norm).solve(spec.levels, spec.n)
    if as_json:
        click.echo(json.dumps({"stack": spec.path, "min_norm": min_norm, **sol.as_dict()}, indent=2))
    else:
        click.echo(_solution_table(sol))


@cli.command()
@click.argument("experiment", type=click.Path(dir_okay=False))
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help=SET_HELP)
def validate(experiment: str, sets: tuple[str, ...]) -> None:
    """Check an experiment file (or a shipped one by name) without running it."""
    from ..experiment import build_experiment, load_experiment
    from ..experiment.shipped import experiment_path

    config = load_experiment(experiment_path(experiment), overrides(sets))
    exp = build_experiment(config)
    try:
        rows = [(lv.name, t.name, t.kind) for lv in exp.levels for t in lv.tasks]
        world = exp.world
        carriers = [n for n in world.geometry_names() if n not in world.aliases]
        aliases = ", ".join(f"{a} = {b}" for a, b in world.aliases.items())
        obstacles = world.obstacle_names
        first = _first_step(config, exp)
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
    if first:
        click.echo(first)


def _first_step(config, exp) -> str | None:
    """One line on the first step's solve when there is something to say: a level solved in a set
    without interior (its value moves with round-off; docs/cascade.md), or a level not solved."""
    from ..exceptions import HQPBenchError
    from ..hqp import HierarchicalSolver
    from ..hqp.interior import sets_without_interior
    from ..tasks import build_levels

    levels = build_levels(exp.levels, exp.model.nq)
    try:
        sol = HierarchicalSolver(backend=config.solver["backend"], solver=config.solver["solver"],
                                 min_norm=config.solver["min_norm"]).solve(levels)
    except HQPBenchError as exc:
        return f"warning: the first step does not solve: {exc}"
    flat = [levels[k].name for k in sets_without_interior(levels, [r.optimum for r in sol.levels])]
    if not flat:
        return None
    return (f"warning: at the first step, level(s) {', '.join(flat)} are solved in a set without interior: their "
            "values move with round-off; rho > 0 on the task levels above avoids it (docs/cascade.md)")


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
    from ..robot.describe import describe as describe_urdf

    text, reports = describe_urdf(urdf, floating=floating, out=output, samples=samples, d_min=d_min, seed=seed)
    if output is None:
        click.echo(text, nl=False)
        return
    Path(output).write_text(text)
    kept = sum(r.reason == "kept" for r in reports)
    click.echo(f"{output}: {kept} of {len(reports)} self-collision pairs kept; check them, then add soles and camera")


@cli.command()
def schema() -> None:
    """Print every key of an experiment file with its valid forms and default (Markdown);
    task types that plugins add are marked with their package."""
    from ..experiment.schema import schema_table
    from ..tasks.registry import problems

    click.echo(schema_table(), nl=False)
    for line in problems():
        click.echo(f"warning: {line}", err=True)


@cli.command()
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def solvers(as_json: bool) -> None:
    """List the cascade backends (hqpbench's and plugins'), the QP solvers each can use with
    their versions, and what is missing."""
    from ..hqp.backends import PROTOCOLS, available_backends, backend_problems, backend_source, get_backend_class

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
    from ..hqp import core

    compiled = core.compiled_module() is not None
    if as_json:
        click.echo(json.dumps({"protocols": list(PROTOCOLS), "backends": rows, "left_out": left_out,
                               "core": {"compiled": compiled, "description": core.describe()}}, indent=2))
        return
    from ..bench.table import render

    table = [[r["backend"], r["from"], str(r["protocol"] or ""),
              ", ".join(f"{k} {v}" for k, v in r["solvers"].items()) or (r["problem"] or "none"),
              ", ".join(r["missing"])] for r in rows]
    click.echo(render(["backend", "from", "protocol", "QP solvers (version)", "not installed"], table, ["s"] * 5,
                      indent=""))
    note = "" if compiled else "; backend 'compiled' runs the Python cascade"
    click.echo(f"cascade core: {core.describe()}{note}")
    for line in left_out:
        click.echo(f"warning: {line}", err=True)


@cli.command()
@click.option("--all", "everything", is_flag=True,
              help="Also the studies (sweep, tune), the ablations, the paper's own values and the closed loops (hil).")
def experiments(everything: bool) -> None:
    """List the shipped experiments (run one by name: hqpbench run NAME)."""
    from ..experiment.shipped import describe, shipped_experiments, shipped_extras, shipped_studies

    for name, path in shipped_experiments().items():
        click.echo(f"{name:<34} {describe(path)}")
    if not everything:
        click.echo("(--all also lists the studies for sweep and tune, the ablations, the paper's own values and the "
                   "closed loops)")
        return
    for title, entries in (("studies (hqpbench sweep NAME / tune NAME)", shipped_studies()),
                           ("ablations, the paper's values, closed loops (hqpbench run NAME)", shipped_extras())):
        click.echo(f"\n{title}:")
        for name, path in entries.items():
            click.echo(f"{name:<34} {describe(path)}")
