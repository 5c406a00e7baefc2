"""Per-step cost of an experiment (kinematics + build + solve) with both solver backends.

Runs the same experiment once per backend into a temporary folder and reads the recorded
per-step timings, so the numbers are exactly what ``hqpbench run`` measures.
"""

from __future__ import annotations

import functools
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from ..experiment import load_experiment, run_experiment
from ..run_folder import RunFolder
from ..run_folder.records import TIMING_COLUMNS
from .timed_calls import calls_timed

PARTS = TIMING_COLUMNS  # the timing stream's columns, from the run folder's own record


DEFAULT_BACKENDS = ("compiled", "direct", "cvxpy")


def run_step_benchmark(experiment: str | Path, steps: int, backends=DEFAULT_BACKENDS) -> dict[str, dict]:
    """Each backend's recorded per-step timings, and DAQP's own hierarchical solve of the very
    stack the first backend solved at each step.

    The backends' runs take turns, ``TURN_STEPS`` control steps each (``_Turns``), with one more
    run whose turns time DAQP's solve: a shared machine whose speed drifts (2x within a minute
    here) then slows every figure alike. Run one after the other, the same code
    measured 1.24x to 1.92x cvxpy / direct in four runs. Turns of one step each made every
    step run with the other run's data in the caches: the direct step measured 2.8-3.2 ms
    where it measured 2.1-2.8 ms alone, and the backends' solves came out within 10 % of each
    other (1.6x apart in ``bench solver``).
    """
    from .solver_bench import daqp_hierarchical

    out, daqp = {}, []

    def time_daqp(info) -> None:
        t0 = time.perf_counter()
        daqp_hierarchical(info.levels)
        daqp.append(time.perf_counter() - t0)

    with tempfile.TemporaryDirectory(prefix="hqpbench-bench-") as tmp:
        jobs = [functools.partial(_timed_run, experiment, steps, str(Path(tmp) / backend), backend)
                for backend in backends]
        # DAQP's solve gets a run of its own (the first backend's steps, their timings dropped): timed
        # inside a backend's turn, it slowed that backend's other parts (kinematics 0.34 against
        # 0.27 ms, with the same PyBullet calls)
        jobs.append(functools.partial(_timed_run, experiment, steps, str(Path(tmp) / "daqp"), backends[0]))
        results = _Turns(len(jobs), TURN_STEPS).run(jobs, {len(jobs) - 1: time_daqp})
        for backend, result in zip(backends, results):
            out[backend] = result
        out["daqp hierarchical"] = {"status": "completed", "steps": len(daqp), "timing": {"solve": np.array(daqp)}}
        out["pybullet"] = {"status": "completed", "steps": steps,
                           "timing": {"calls": _pybullet_times(experiment, steps, tmp, backends[0])}}
    return out


def _timed_run(experiment, steps: int, out_dir: str, backend: str, on_step) -> dict:
    result = run_experiment(load_experiment(experiment, [("steps", steps)]), out_dir=out_dir, backend=backend,
                            on_step=on_step)
    run = RunFolder.open(result.path)
    return {"status": result.status, "steps": result.steps, "timing": {name: run.timing[name] for name in PARTS}}


TURN_STEPS = 25  # steps a run keeps the machine before the other's turn: 30-60 ms here


class _Turns:
    """Jobs that call their ``on_step`` once a step, run so that they take turns of ``every``
    steps: that many of job 0, then of job 1, ... (each in its own thread, only one of them
    ever running). A job that ends leaves the turns to the others; an error in any job stops
    them all and is raised to the caller."""

    def __init__(self, n: int, every: int = 1):
        self.n, self.every = n, every
        self.turn = 0
        self.done = [False] * n
        self.error: BaseException | None = None
        self.cond = threading.Condition()

    def _wait(self, i: int) -> None:
        with self.cond:
            self.cond.wait_for(lambda: self.turn == i or self.error is not None)
            if self.error is not None:
                raise _Stopped

    def _pass(self, i: int, finished: bool = False) -> None:
        with self.cond:
            self.done[i] = self.done[i] or finished
            for k in range(1, self.n + 1):
                if not self.done[(i + k) % self.n]:
                    self.turn = (i + k) % self.n
                    break
            self.cond.notify_all()

    def run(self, jobs, extra: dict | None = None) -> list:
        """Each job(on_step)'s result, in order; ``extra[i](info)`` is called in job i's turn."""
        extra = extra or {}
        results = [None] * len(jobs)

        def body(i: int) -> None:
            steps = [0]

            def on_step(info) -> None:
                if i in extra:
                    extra[i](info)
                steps[0] += 1
                if steps[0] % self.every == 0:
                    self._pass(i)
                    self._wait(i)

            try:
                self._wait(i)
                results[i] = jobs[i](on_step)
            except _Stopped:
                return
            except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
                with self.cond:
                    self.error = self.error or exc
                    self.cond.notify_all()
            finally:
                self._pass(i, finished=True)

        threads = [threading.Thread(target=body, args=(i,), daemon=True) for i in range(1, len(jobs))]
        for thread in threads:
            thread.start()
        try:
            body(0)  # catches everything, Ctrl-C included: the others stop at their next step
        finally:
            for thread in threads:
                thread.join()
        if self.error is not None:
            raise self.error
        return results


class _Stopped(Exception):
    """Raised in a job's step when another job failed: its run ends (recorded as failed)."""


#: the PyBullet functions a control step calls: forward kinematics and the closest points
PYBULLET_STEP_CALLS = ("resetJointStatesMultiDof", "getLinkStates", "getClosestPoints")


def _pybullet_times(experiment, steps: int, tmp: str, backend: str) -> np.ndarray:
    """Seconds per step spent inside PyBullet's own calls, from one more run of the experiment
    with those calls timed: the part of a step no change to hqpbench's Python can remove."""
    import pybullet

    per_step = []
    with calls_timed(pybullet, PYBULLET_STEP_CALLS) as spent:
        def on_step(_info):
            per_step.append(spent[0])
            spent[0] = 0.0

        run_experiment(load_experiment(experiment, [("steps", steps)]), out_dir=tmp, backend=backend,
                       on_step=on_step)
    return np.array(per_step[1:] or per_step)  # the first also holds the robot's loading pose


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
    from .table import render

    backends = _backends(results)
    headers = ["part of a step"] + [h for b in backends for h in (f"{b} median [ms]", f"{b} p95 [ms]")]
    rows = [[part, *[s for r in backends.values()
                     for s in (np.median(r["timing"][part]) * 1e3, np.percentile(r["timing"][part], 95) * 1e3)]]
            for part in PARTS]
    steps = ", ".join(f"{b} {r['steps']}" for b, r in backends.items())
    lines = [f"per-step cost of {experiment} (steps: {steps}), medians and 95th percentiles",
             render(headers, rows, ["s"] + [".3f"] * (2 * len(backends)))]
    for backend, r in _backends(results).items():
        lines.append(f"  {backend}: recording (margins, poses, appending to the run folder) takes "
                     f"{100 * record_share(r):.1f} % of a step (median; target < 5 % with direct)")
    if {"direct", "cvxpy"} <= set(results):
        ratio = np.median(results["cvxpy"]["timing"]["total"]) / np.median(results["direct"]["timing"]["total"])
        lines.append(f"  cvxpy / direct total: {ratio:.2f}x   (target <= 1.5x)")
    if "compiled" in results:
        ms = np.median(results["compiled"]["timing"]["total"]) * 1e3
        lines.append(f"  compiled step: {ms:.3f} ms median   (target <= 1.0 ms: 1 kHz)")
    daqp = results.get("daqp hierarchical")
    if daqp is not None:
        ms = np.median(daqp["timing"]["solve"]) * 1e3
        lines.append(f"  DAQP's hierarchical solve of the same steps' stacks: {ms:.3f} ms median")
        for backend, r in _backends(results).items():
            target = "   (target <= 4x)" if backend == "compiled" else ""
            lines.append(f"  {backend} total step / DAQP hierarchical solve: "
                         f"{np.median(r['timing']['total']) * 1e3 / ms:.1f}x{target}")
        if "pybullet" in results:
            calls = np.median(results["pybullet"]["timing"]["calls"]) * 1e3
            lines.append(f"  PyBullet's own calls in a step ({', '.join(PYBULLET_STEP_CALLS)}): {calls:.3f} ms "
                         f"median = {calls / ms:.1f}x DAQP's solve, before any of hqpbench's own work")
    return "\n".join(lines)


def docs_table(doc: dict) -> str:
    """docs/benchmarks.md's step table, from a file ``bench run -o`` wrote."""
    from .machine import describe
    from .table import markdown

    result = doc["result"]
    backends = result["backends"]
    rows = [[part, *[f"{b['ms'][part]['median']:.3f} ({b['ms'][part]['p95']:.3f})" for b in backends.values()]]
            for part in PARTS]
    lines = [f"`{doc['command']}` ({describe(doc['machine'])}), per step [ms], median (p95):", "",
             markdown(["part", *backends], rows), ""]
    total = {name: b["ms"]["total"]["median"] for name, b in backends.items()}
    if {"direct", "cvxpy"} <= set(total):
        lines.append(f"- cvxpy / direct: {total['cvxpy'] / total['direct']:.2f}x")
    if "daqp_hierarchical_ms" in result:
        ms = result["daqp_hierarchical_ms"]
        lines.append(f"- DAQP's hierarchical solve of the same steps' stacks: {ms:.3f} ms; "
                     + ", ".join(f"{name} step / that: {value / ms:.1f}x" for name, value in total.items()))
    if "pybullet_calls_ms" in result:
        lines.append(f"- PyBullet's own calls in a step: {result['pybullet_calls_ms']:.3f} ms")
    return "\n".join(lines)
