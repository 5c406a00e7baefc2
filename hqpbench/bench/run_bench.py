"""Per-step cost of an experiment (kinematics + build + solve) with both solver backends.

Runs the same experiment once per backend into a temporary folder and reads the recorded
per-step timings, so the numbers are exactly what ``hqpbench run`` measures.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ..experiment import load_experiment, run_experiment
from ..run_folder import RunFolder

PARTS = ("kinematics", "build", "solve", "residuals", "record", "total")


def run_step_benchmark(experiment: str | Path, steps: int, backends=("direct", "cvxpy")) -> dict[str, dict]:
    out = {}
    with tempfile.TemporaryDirectory(prefix="hqpbench-bench-") as tmp:
        for backend in backends:
            config = load_experiment(experiment, [("steps", steps)])
            result = run_experiment(config, out_dir=tmp, backend=backend)
            timing = RunFolder.open(result.path).timing
            cols = {name: timing[name] for name in PARTS}
            out[backend] = {"status": result.status, "steps": result.steps, "timing": cols}
    return out


def record_share(result: dict) -> float:
    """Median share of a step spent recording what readers need beyond the residuals (margins,
    poses, appending to the run folder's streams)."""
    timing = result["timing"]
    return float(np.median(timing["record"] / timing["total"]))


def as_json(experiment: str, results: dict[str, dict]) -> dict:
    return {"experiment": str(experiment), "backends": {
        backend: {"status": r["status"], "steps": r["steps"], "record_share": record_share(r),
                  "ms": {part: {"median": float(np.median(r["timing"][part]) * 1e3),
                                "p95": float(np.percentile(r["timing"][part], 95) * 1e3)} for part in PARTS}}
        for backend, r in results.items()}}


def format_report(experiment: str, results: dict[str, dict]) -> str:
    lines = [f"per-step cost of {experiment}, medians and 95th percentiles [ms]",
             f"  {'backend':<8}{'steps':>6}" + "".join(f"{p + ' med':>14}{'p95':>8}" for p in PARTS)]
    for backend, r in results.items():
        row = f"  {backend:<8}{r['steps']:>6}"
        for part in PARTS:
            values = r["timing"][part] * 1e3
            row += f"{np.median(values):>14.3f}{np.percentile(values, 95):>8.3f}"
        lines.append(row)
    for backend, r in results.items():
        lines.append(f"  {backend}: recording (margins, poses, appending to the run folder) takes "
                     f"{100 * record_share(r):.1f} % of a step (median; target < 5 % with direct)")
    if {"direct", "cvxpy"} <= set(results):
        ratio = np.median(results["cvxpy"]["timing"]["total"]) / np.median(results["direct"]["timing"]["total"])
        lines.append(f"  cvxpy / direct total: {ratio:.1f}x   (target: direct median <= 2 ms)")
    return "\n".join(lines)
