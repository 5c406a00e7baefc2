"""Pruning's saving: one tuning run twice on one started pool, without and with a pruner.

``hqpbench bench prune`` runs a shipped (or given) tuning with ``pruner: none`` and then with
the chosen pruner, same seed and budget, and reports each one's wall time, the steps its
trials ran, how many were pruned, and the best value and trial found: the time saved, and
whether it bought the same answer.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path


def run_prune_benchmark(tuning: str = "tune_scenario2", pruner: str = "median", trials: int | None = None,
                        workers: int = 2, overrides=()) -> dict:
    from ..experiment.shipped import experiment_path
    from ..run_folder import RunFolder
    from ..study import load_tune
    from ..study.engine import make_engine
    from ..study.tune import run_tune

    path = experiment_path(tuning)
    from .machine import machine

    out = {"benchmark": "pruning", "machine": machine(), "tuning": tuning, "pruner": pruner, "workers": workers,
           "trials": trials, "set": [f"{k}={v}" for k, v in overrides], "runs": {}}
    engine = make_engine(workers)
    try:
        with tempfile.TemporaryDirectory(prefix="hqpbench-bench-prune-") as tmp:
            for kind in ("none", pruner):
                spec = load_tune(path, overrides, trials=trials, pruner=kind)
                t0 = time.perf_counter()
                result = run_tune(spec, parent=Path(tmp) / kind, figures=False, engine=engine)
                wall = time.perf_counter() - t0
                steps = 0
                for run in result.path.glob("runs/*/*/"):
                    steps += RunFolder.open(run).steps
                best = result.best[0] if result.best else None
                out["runs"][kind] = {"wall_s": wall, "trials": result.trials, "pruned": result.pruned,
                                     "feasible": result.feasible, "steps_run": steps,
                                     "steps_planned": spec.steps * result.trials,
                                     "best_value": best["values"][0] if best else None,
                                     "best_trial": best["number"] if best else None,
                                     "objective": spec.objectives[0].metric}
    finally:
        engine.close()
    a, b = out["runs"]["none"], out["runs"][pruner]
    out["time_ratio"] = b["wall_s"] / a["wall_s"]
    out["steps_ratio"] = b["steps_run"] / a["steps_run"] if a["steps_run"] else None
    return out


def format_prune_report(result: dict) -> str:
    from .machine import describe

    lines = [f"{result['tuning']}: without a pruner and with the {result['pruner']} pruner, one pool of "
             f"{result['workers']}, {describe(result['machine'])}",
             f"  {'pruner':<20}{'wall s':>8}{'trials':>7}{'pruned':>7}{'feasible':>9}{'steps run':>11}"
             f"{'best':>12}{'trial':>6}"]
    for kind, r in result["runs"].items():
        best = "none" if r["best_value"] is None else f"{r['best_value']:.6g}"
        lines.append(f"  {kind:<20}{r['wall_s']:>8.1f}{r['trials']:>7}{r['pruned']:>7}{r['feasible']:>9}"
                     f"{r['steps_run']:>11}{best:>12}{str(r['best_trial']):>6}")
    lines.append(f"  with {result['pruner']}: {result['time_ratio']:.2f}x the time, "
                 f"{result['steps_ratio']:.2f}x the steps; best = {next(iter(result['runs'].values()))['objective']}")
    return "\n".join(lines)


def docs_table(result: dict) -> str:
    """The Markdown table docs/studies.md shows, from `bench prune --json` (docs/data/prune.json)."""
    from .machine import describe

    a, b = result["runs"]["none"], result["runs"][result["pruner"]]
    lines = [f"Measured {describe(result['machine'])}: `hqpbench bench prune --tuning {result['tuning']} --pruner "
             f"{result['pruner']} --json` ({a['trials']} trials, seed of the file, one pool of "
             f"{result['workers']}).", "",
             f"| pruner | wall s | trials pruned | feasible | steps run | best {a['objective']} | best trial |",
             "|---|---|---|---|---|---|---|"]
    for kind, r in result["runs"].items():
        best = "none" if r["best_value"] is None else f"{r['best_value']:.4g}"
        lines.append(f"| {kind} | {r['wall_s']:.0f} | {r['pruned']} of {r['trials']} | {r['feasible']} | "
                     f"{r['steps_run']} of {r['steps_planned']} | {best} | {r['best_trial']} |")
    lines += ["", f"With the {result['pruner']} pruner: {b['wall_s'] / a['wall_s']:.2f}x the time and "
              f"{b['steps_run'] / a['steps_run']:.2f}x the steps."]
    return "\n".join(lines)
