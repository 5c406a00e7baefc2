"""Studies: sweep and tune, on a local pool or a Dask cluster."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from .app import EXIT_SOLVE_FAILED, cli, interrupted_code
from .common import overrides, sweep_extremes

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
    from ..study.engine import TLSFiles

    return TLSFiles(*(str(Path(v).resolve()) for v in (ca, cert, key)))


def _progress_text(item) -> str:
    if item is None:
        return ""
    left = item["total"] - item["done"]
    return f"done {item['done']}, failed {item['failed']}, left {left}"


def _run_study(kind: str, file: str, parent, resume, workers, scheduler, quiet: bool, sets=(), count=None,
               store=None, pruner=None, tls=None):
    from ..experiment.interrupts import exit_guard
    from ..experiment.shipped import experiment_path
    from ..study import load_sweep, load_tune, run_sweep
    from ..study.tune import run_tune

    changes = overrides(sets)
    if kind == "sweep":
        spec = load_sweep(experiment_path(file), changes, samples=count, store=store)
    else:
        spec = load_tune(experiment_path(file), changes, trials=count, store=store, pruner=pruner)
    total = len(spec.variants) if kind == "sweep" else spec.trials
    from ..progress import Progress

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
            sys.exit(interrupted_code(exc))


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
    for line in sweep_extremes(result.path, [m.name for m in spec.metrics]):
        click.echo(line)
    if result.counts.get("failed"):
        sys.exit(EXIT_SOLVE_FAILED)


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
