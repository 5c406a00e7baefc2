"""Each QP solver alone (no fallback) on seeded random stacks, against the reference.

The stacks (``seeded_stack``) mix conflicting levels, dependent rows and infeasible pairs of
inequalities at rho = 0: the stacks the solver tests use. For every backend and QP solver:
the stacks it failed on, the worst relative error of a level value against Algorithm 1 as
printed (``reference.algorithm1_literal``), and the median time of a level when the same
stack is solved a second time (compiled, warm-started: what a control loop pays per step).
"""

from __future__ import annotations

import time

import numpy as np

from ..exceptions import LevelSolveError
from ..hqp import HierarchicalSolver, Level

CONFIGS = (("cvxpy", "DAQP"), ("cvxpy", "CLARABEL"), ("cvxpy", "OSQP"), ("direct", "daqp"), ("direct", "clarabel"),
           ("direct", "osqp"))
DEFAULTS = {"cvxpy": "DAQP", "direct": "daqp"}
DOCS_FILE = "bench_accuracy.json"  # docs/cascade.md's solver table


def seeded_stack(seed: int, equality_only: bool = False, rho: float | None = None) -> list[Level]:
    """2 to 7 variables, 1 to 4 levels; dependent rows (a combination of rows above) and an
    infeasible pair ``c x <= d0, -c x <= -d0 - gap`` each with probability 1/2."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    p = int(rng.integers(1, 5))
    levels, previous_rows = [], []
    for k in range(p):
        m_eq = int(rng.integers(0 if not equality_only else 1, 4))
        m_in = 0 if equality_only else int(rng.integers(0 if m_eq else 1, 6))
        A, C = rng.standard_normal((m_eq, n)), rng.standard_normal((m_in, n))
        b, d = rng.standard_normal(m_eq), rng.standard_normal(m_in)
        if previous_rows and m_eq and rng.random() < 0.5:
            A[0] = rng.standard_normal(len(previous_rows)) @ np.array(previous_rows)
        if previous_rows and m_in and rng.random() < 0.5:
            C[0] = rng.standard_normal() * previous_rows[int(rng.integers(len(previous_rows)))]
        if m_in >= 2 and rng.random() < 0.5:
            C[1] = -C[0]
            d[1] = -d[0] - abs(rng.standard_normal()) - 0.1
        previous_rows += list(A) + list(C)
        levels.append(Level(A=A, b=b, C=C, d=d, name=f"L{k}", rho=rho if rho is not None else 0.0))
    return levels


def run_accuracy(stacks: int = 200, configs=CONFIGS) -> dict:
    """The table's rows; a solver's own complaints (Clarabel's "optimal_inaccurate" on most of
    these stacks) are what is measured, so they are kept out of the log while it runs."""
    import logging
    import warnings

    quiet = logging.getLogger("hqpbench.hqp")
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # cvxpy's "Solution may be inaccurate"
            return _run(stacks, configs)
    finally:
        quiet.setLevel(level)


def _run(stacks: int, configs) -> dict:
    from .reference import algorithm1_literal

    seeds = range(stacks)
    cases = [seeded_stack(seed) for seed in seeds]
    references = [algorithm1_literal(levels)[1] for levels in cases]
    rows = []
    for backend, solver in configs:
        hqp = HierarchicalSolver(backend=backend, solver=solver, fallback=None)
        failures, worst, per_level = [], 0.0, []
        for seed, levels, ref in zip(seeds, cases, references):
            try:
                sol = hqp.solve(levels)
                t0 = time.perf_counter()  # again, compiled and warm: what a control loop pays
                hqp.solve(levels)
                per_level.append((time.perf_counter() - t0) / len(levels))
            except LevelSolveError:
                failures.append(seed)
                continue
            worst = max(worst, max(abs(v - r) / max(1.0, abs(r)) for v, r in zip(sol.values, ref)))
        rows.append({"backend": backend, "solver": solver, "default": DEFAULTS[backend] == solver,
                     "failures": len(failures), "failed_seeds": failures, "worst_error": worst,
                     "level_ms_median": float(np.median(per_level)) * 1e3 if per_level else None})
    return {"stacks": stacks, "rows": rows}


def format_report(result: dict) -> str:
    from .table import render

    body = [[r["backend"], r["solver"] + (" (default)" if r["default"] else ""), r["failures"], r["worst_error"],
             r["level_ms_median"]] for r in result["rows"]]
    return (f"each solver alone (no fallback) on {result['stacks']} seeded random stacks, against the reference\n"
            + render(["backend", "solver", "failures", "worst rel. error", "level, 2nd solve, median [ms]"], body,
                     ["", "", "d", ".1e", ".3f"]))


def docs_table(doc: dict) -> str:
    from .machine import describe
    from .table import markdown

    result = doc["result"]
    body = [[r["backend"], r["solver"] + (" — **default**" if r["default"] else ""), str(r["failures"]),
             f"{r['worst_error']:.1e}", f"{r['level_ms_median']:.3f}" if r["level_ms_median"] is not None else "-"]
            for r in result["rows"]]
    return (markdown(["backend", "solver", "failures without fallback", "worst rel. error",
                      "a level on a second solve, median [ms]"], body)
            + f"\n\n{result['stacks']} stacks. Measured {describe(doc['machine'])}: `{doc['command']}`.")
