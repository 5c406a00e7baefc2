"""The HQP benchmark: shipped sets of hierarchical problems, every solver entered, a report."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import click

from .app import EXIT_SOLVE_FAILED, cli


@cli.command()
@click.option("--set", "sets", multiple=True, metavar="NAME",
              help="A shipped set (closed_form, adversarial, robots, scale) or a set folder; repeat for "
                   "several [default: all shipped sets].")
@click.option("--solvers", default=None, metavar="A,B,...",
              help="Entrants to run, separated by commas [default: hqpbench-direct, hqpbench-cvxpy-daqp, "
                   "daqp-h, cascade-daqp, weighted]; --list shows them all.")
@click.option("--tier", default="default", show_default=True, type=click.Choice(["low", "default", "high"]),
              help="Tolerance of success: low 1e-3, default 1e-6, high 1e-9 (relative to max(1, |value|)).")
@click.option("--time-limit", default=10.0, show_default=True, type=click.FloatRange(0.001, 3600),
              help="Seconds a solver may spend on one problem; it is stopped and recorded past it.")
@click.option("-o", "--output", "out_dir", default="benchmark", show_default=True,
              type=click.Path(file_okay=False),
              help="Folder of results.jsonl, results.csv, REPORT.md and the figures; rerun to resume.")
@click.option("--record", "record", default=None, type=click.Path(file_okay=False, exists=True),
              help="Also take this run folder's recorded stacks (run --record-stacks) as a set.")
@click.option("--list", "list_only", is_flag=True, help="List the shipped sets and the entrants, and stop.")
@click.option("--rebuild", "rebuild", default=None, metavar="SET",
              help="Instead, rebuild a shipped set from its seeds and experiments into -o and compare it "
                   "with the shipped index (exit 3 on a difference).")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--quiet", is_flag=True, help="No progress lines.")
def benchmark(sets, solvers, tier, time_limit, out_dir, record, list_only, rebuild, as_json, quiet) -> None:
    """Run the HQP benchmark: every entrant on every problem, scored against certified answers."""
    from ..benchmark import session

    if list_only:
        from ..benchmark.entrants import registry
        from ..benchmark.problem import read_index

        for name in session.set_names():
            index = read_index(name)
            click.echo(f"set {name} (version {index['version']}): {len(index['problems'])} problems")
        for name in registry():
            click.echo(f"solver {name}")
        return
    if rebuild is not None:
        from ..benchmark.problem import set_names
        from ..benchmark.sets import compare

        if rebuild not in set_names():
            raise click.BadParameter(f"{rebuild!r}; the shipped sets: {', '.join(set_names())}", param_hint="--rebuild")
        differences = compare(rebuild, Path(out_dir))
        for line in differences:
            click.echo(line)
        click.echo(f"{rebuild}: rebuilt in {out_dir}; " + ("identical to the shipped set" if not differences
                                                          else f"{len(differences)} differences"))
        sys.exit(EXIT_SOLVE_FAILED if differences else 0)
    tty, shown = sys.stderr.isatty(), {"at": time.monotonic()}

    def progress(done, total, row):
        if quiet:
            return
        if done == total or time.monotonic() - shown["at"] >= (0.5 if tty else 5.0):
            shown["at"] = time.monotonic()
            start = "\r" if tty else ""
            click.echo(f"{start}{done}/{total} {row['solver']} {row['set']}/{row['problem']}{' ' * 8}", err=True,
                       nl=not tty or done == total)

    try:
        result = session.run_benchmark(list(sets) or list(session.DEFAULT_SETS),
                                       [s for s in solvers.split(",") if s] if solvers else None, out_dir, tier,
                                       time_limit, record, " ".join(["hqpbench", *sys.argv[1:]]), progress)
    except KeyboardInterrupt:
        from .app import interrupted_code

        click.echo(f"interrupted: the rows solved are kept in {Path(out_dir) / 'results.jsonl'}; the same command "
                   "resumes from there", err=True)
        sys.exit(interrupted_code(None))
    if as_json:
        click.echo(json.dumps(result, indent=1, default=str))
        return
    for line in result["summary"]:
        rate = line[f"success_{tier}"]
        click.echo(f"{line['set']:<12} {line['mode']:<5} {line['solver']:<22} success "
                   f"{'-' if rate is None else f'{100 * rate:.0f} %':>6}  time x{line.get('sgm_time_rel', 0):.3g}")
    taken = result.get("recorded")
    if taken is not None:
        click.echo(f"recorded: {taken['certified']} of {taken['problems']} steps certified")
        for entry in taken["uncertified"][:5]:
            said = "; ".join(f"{k}: {v}" for k, v in entry["candidates"].items())
            click.echo(f"  {entry['problem']} uncertified: {said}")
        if len(taken["uncertified"]) > 5:
            click.echo(f"  ... and {len(taken['uncertified']) - 5} more (--json lists them all)")
    click.echo(f"report: {result['files']['report']}")
