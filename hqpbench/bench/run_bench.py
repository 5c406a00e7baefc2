"""Per-step cost of an experiment (kinematics + build + solve) with both solver backends.

Runs the same experiment once per backend into a temporary folder and reads the recorded
per-step timings, so the numbers are exactly what ``hqpbench run`` measures.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from ..experiment import load_experiment, run_experiment
from ..run_folder import RunFolder

PARTS = ("kinematics", "build", "solve", "residuals", "record", "total")


def run_step_benchmark(experiment: str | Path, steps: int, backends=("direct", "cvxpy")) -> dict[str, dict]:
    """Each backend's recorded per-step timings, and DAQP's own hierarchical solve of the very
    stacks the first backend's run solved (recorded with the run), timed in the same session."""
    out = {}
    with tempfile.TemporaryDirectory(prefix="hqpbench-bench-") as tmp:
        for i, backend in enumerate(backends):
            config = load_experiment(experiment, [("steps", steps)])
            result = run_experiment(config, out_dir=tmp, backend=backend, record_stacks=i == 0)
            run = RunFolder.open(result.path)
            cols = {name: run.timing[name] for name in PARTS}
            out[backend] = {"status": result.status, "steps": result.steps, "timing": cols}
            if i == 0:
                out["daqp hierarchical"] = {"status": "completed", "steps": result.steps,
                                            "timing": {"solve": _daqp_times(run)}}
        out["pybullet"] = {"status": "completed", "steps": steps,
                           "timing": {"calls": _pybullet_times(experiment, steps, tmp, backends[0])}}
    return out


#: the PyBullet functions a control step calls: forward kinematics and the closest points
PYBULLET_STEP_CALLS = ("resetJointStatesMultiDof", "getLinkStates", "getClosestPoints")


def _pybullet_times(experiment, steps: int, tmp: str, backend: str) -> np.ndarray:
    """Seconds per step spent inside PyBullet's own calls, from one more run of the experiment
    with those calls timed: the part of a step no change to hqpbench's Python can remove."""
    import pybullet

    spent, per_step = [0.0], []

    def timed(fn):
        def call(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[0] += time.perf_counter() - t0
        return call

    def on_step(_info):
        per_step.append(spent[0])
        spent[0] = 0.0

    originals = {name: getattr(pybullet, name) for name in PYBULLET_STEP_CALLS}
    try:
        for name, fn in originals.items():
            setattr(pybullet, name, timed(fn))
        run_experiment(load_experiment(experiment, [("steps", steps)]), out_dir=tmp, backend=backend,
                       on_step=on_step)
    finally:
        for name, fn in originals.items():
            setattr(pybullet, name, fn)
    return np.array(per_step[1:] or per_step)  # the first also holds the robot's loading pose


def _daqp_times(run: RunFolder) -> np.ndarray:
    from ..hqp import Level
    from .solver_bench import daqp_hierarchical

    _, steps = run.stacks()
    times = []
    for entries in steps:
        levels = [Level(A=e["A"], b=e["b"], C=e["C"], d=e["d"], name=e["name"], rho=e["rho"]) for e in entries]
        t0 = time.perf_counter()
        daqp_hierarchical(levels)
        times.append(time.perf_counter() - t0)
    return np.array(times)


def _backends(results: dict) -> dict:
    return {k: v for k, v in results.items() if k not in ("daqp hierarchical", "pybullet")}


def record_share(result: dict) -> float:
    """Median share of a step spent recording what readers need beyond the residuals (margins,
    poses, appending to the run folder's streams)."""
    timing = result["timing"]
    return float(np.median(timing["record"] / timing["total"]))


def as_json(experiment: str, results: dict[str, dict]) -> dict:
    daqp = results.get("daqp hierarchical")
    extra = {"daqp_hierarchical_ms": float(np.median(daqp["timing"]["solve"]) * 1e3)} if daqp else {}
    if "pybullet" in results:
        extra["pybullet_calls_ms"] = float(np.median(results["pybullet"]["timing"]["calls"]) * 1e3)
    return {"experiment": str(experiment), **extra, "backends": {
        backend: {"status": r["status"], "steps": r["steps"], "record_share": record_share(r),
                  "ms": {part: {"median": float(np.median(r["timing"][part]) * 1e3),
                                "p95": float(np.percentile(r["timing"][part], 95) * 1e3)} for part in PARTS}}
        for backend, r in _backends(results).items()}}


def format_report(experiment: str, results: dict[str, dict]) -> str:
    lines = [f"per-step cost of {experiment}, medians and 95th percentiles [ms]",
             f"  {'backend':<8}{'steps':>6}" + "".join(f"{p + ' med':>14}{'p95':>8}" for p in PARTS)]
    for backend, r in _backends(results).items():
        row = f"  {backend:<8}{r['steps']:>6}"
        for part in PARTS:
            values = r["timing"][part] * 1e3
            row += f"{np.median(values):>14.3f}{np.percentile(values, 95):>8.3f}"
        lines.append(row)
    for backend, r in _backends(results).items():
        lines.append(f"  {backend}: recording (margins, poses, appending to the run folder) takes "
                     f"{100 * record_share(r):.1f} % of a step (median; target < 5 % with direct)")
    if {"direct", "cvxpy"} <= set(results):
        ratio = np.median(results["cvxpy"]["timing"]["total"]) / np.median(results["direct"]["timing"]["total"])
        lines.append(f"  cvxpy / direct total: {ratio:.2f}x   (target <= 1.5x; direct median <= 2 ms)")
    daqp = results.get("daqp hierarchical")
    if daqp is not None:
        ms = np.median(daqp["timing"]["solve"]) * 1e3
        lines.append(f"  DAQP's hierarchical solve of the same steps' stacks: {ms:.3f} ms median")
        for backend, r in _backends(results).items():
            lines.append(f"  {backend} total step / DAQP hierarchical solve: "
                         f"{np.median(r['timing']['total']) * 1e3 / ms:.1f}x   (target <= 4x for direct)")
        if "pybullet" in results:
            calls = np.median(results["pybullet"]["timing"]["calls"]) * 1e3
            lines.append(f"  PyBullet's own calls in a step ({', '.join(PYBULLET_STEP_CALLS)}): {calls:.3f} ms "
                         f"median = {calls / ms:.1f}x DAQP's solve, before any of hqpbench's own work")
    return "\n".join(lines)
