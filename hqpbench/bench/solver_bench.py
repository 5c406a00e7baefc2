"""``hqpbench bench solver``: both backends against a naive cascade and DAQP's own.

The stack has the size of the paper's HRP-2 problem: n = 34 (28 joints and a 6-D
free-flyer); level 1 holds 12 equalities (feet, CoM) and 89 inequalities (56 joint
limits, 33 collision rows); level 2 three equalities (reach), level 3 two (gaze); then
the min-norm step. Every row has unit norm so DAQP's row normalisation changes nothing
in the problem it solves.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from ..hqp import HierarchicalSolver, Level
from ..hqp.backends import daqp_model
from .timed_calls import calls_timed


def _unit_rows(rng, m, n):
    rows = rng.standard_normal((m, n))
    return rows / np.linalg.norm(rows, axis=1, keepdims=True)


def hrp2_sized_stack(seed: int = 0, step: int = 0) -> list[Level]:
    """A feasible level 1 with active bounds, conflicting levels 2 and 3, and a time index
    ``step`` that moves the numbers slightly as a control loop would."""
    rng = np.random.default_rng(seed)
    n, n_joints = 34, 28
    A1 = _unit_rows(rng, 12, n)
    joint_rows = np.zeros((2 * n_joints, n))
    for i in range(n_joints):
        joint_rows[2 * i, 6 + i] = 1.0
        joint_rows[2 * i + 1, 6 + i] = -1.0
    C1 = np.vstack([joint_rows, _unit_rows(rng, 33, n)])
    A2, A3 = _unit_rows(rng, 3, n), _unit_rows(rng, 2, n)
    drift = 0.01 * np.sin(0.1 * step)
    b1 = 0.01 * rng.standard_normal(12) + drift
    d1 = np.concatenate([rng.uniform(0.02, 0.3, 2 * n_joints), rng.uniform(-0.02, 0.2, 33)])
    b2 = 0.2 * np.ones(3) + drift
    b3 = 0.1 * np.ones(2) - drift
    return [
        Level(A=A1, b=b1, C=C1, d=d1, name="feet+CoM, limits, collisions", rho=0.0),
        Level(A=A2, b=b2, name="reach", rho=0.1),
        Level(A=A3, b=b3, name="gaze", rho=0.1),
    ]


def naive_cascade(levels, solver: str) -> np.ndarray:
    """The same cascade with every cvxpy problem rebuilt from constants at every call."""
    import cvxpy as cp

    from ..hqp import policy
    from ..hqp.backends.cvxpy_backend import FORMULATION_SETTINGS, OTHER_SETTINGS

    n = levels[0].n
    x_star = np.zeros(n)
    E, G, g = np.zeros((0, n)), np.zeros((0, n)), np.zeros(0)
    settings = policy.settings_for(solver.lower(), solver.lower(), {}, OTHER_SETTINGS.get(solver),
                                   FORMULATION_SETTINGS.get(solver.lower()))
    for lv in [*levels, None]:
        x = cp.Variable(n)
        cons = []
        if E.shape[0]:
            cons.append(E @ x == E @ x_star)
        if G.shape[0]:
            cons.append(G @ x <= np.maximum(g, G @ x_star))
        if lv is None:
            cost = cp.sum_squares(x)
        else:
            cost = cp.sum_squares(lv.rho * x)
            if lv.m_eq:
                cost = cost + cp.sum_squares(lv.A @ x - lv.b)
            w = cp.Variable(lv.m_in, nonneg=True) if lv.m_in else None
            if w is not None:
                cons.append(lv.C @ x - w <= lv.d)
                cost = cost + cp.sum_squares(w)
        cp.Problem(cp.Minimize(cost), cons).solve(solver=solver, **settings)
        x_star = x.value
        if lv is not None:
            E = np.vstack([E, lv.A])
            G = np.vstack([G, lv.C])
            g = np.concatenate([g, lv.d + (np.maximum(w.value, 0) if w is not None else [])])
    return x_star


def daqp_hierarchical(levels) -> np.ndarray:
    """DAQP's own hierarchical solve; equalities as two-sided rows (its API has no equality type)."""
    import daqp

    n = levels[0].n
    rows, lo, hi, breaks = [], [], [], []
    for lv in levels:
        rows += [lv.A, lv.C]
        lo += [lv.b, np.full(lv.m_in, -1e30)]
        hi += [lv.b, lv.d]
        breaks.append(sum(r.shape[0] for r in rows))
    A = np.vstack(rows)
    x, _, flag, _ = daqp.solve(np.eye(n), np.zeros(n), A, np.concatenate(hi), np.concatenate(lo),
                               np.zeros(A.shape[0], dtype=np.int32),
                               break_points=np.array(breaks, dtype=np.int32))
    if flag <= 0:  # DAQP: a positive exit flag is a solution (1 optimal, 2 and up: optimal with soft rows)
        raise RuntimeError(f"DAQP hierarchical exit flag {flag}")
    return np.asarray(x)


REFACTORISING = "compiled, no reuse"  # refactorises every level at every step
_BACKENDS = ("cvxpy", "direct", "compiled", REFACTORISING)


def _rho_zero(stacks) -> dict:
    """The same stacks with rho = 0 on every level, which backend daqp-h (DAQP's hierarchical
    solve) takes: the compiled backend and it, taking turns; max|dx| between the two."""
    zero = [[Level(A=lv.A, b=lv.b, C=lv.C, d=lv.d, name=lv.name) for lv in st] for st in stacks]
    solvers = {"compiled": HierarchicalSolver(backend="compiled"), "daqp-h": HierarchicalSolver(backend="daqp-h")}
    for hqp in solvers.values():
        hqp.solve(zero[0])
    times: dict[str, list[float]] = {label: [] for label in solvers}
    dx = 0.0
    for st in zero:
        x = {}
        for label, hqp in solvers.items():
            t0 = time.perf_counter()
            x[label] = hqp.solve(st).x
            times[label].append(time.perf_counter() - t0)
        dx = max(dx, float(np.abs(x["daqp-h"] - x["compiled"]).max()))
    return {"total_ms": {label: _median_ms(t) for label, t in times.items()}, "max_dx": dx}


def _median_ms(samples):
    return 1e3 * statistics.median(samples)


def run_solver_benchmark(repeats: int = 200, seed: int = 0, cvxpy_solver: str | None = None) -> dict:
    """Time every method on the same sequence of stacks; returns medians in ms.

    The backends and DAQP's hierarchical solve take turns on each stack, so that a machine
    whose speed drifts during the run (shared machines vary 2x within a minute) slows them
    alike and their ratios stay meaningful; the naive cascade, 30x slower, runs after them.
    """
    stacks = [hrp2_sized_stack(seed, step) for step in range(repeats)]
    methods = (("cvxpy", "cvxpy", cvxpy_solver), ("direct", "direct", None), ("compiled", "compiled", None))
    solvers = {label: HierarchicalSolver(backend=backend, solver=solver) for label, backend, solver in methods}
    # the stack's rows stay from step to step (only targets move), which lets the compiled core
    # keep DAQP's factorisations; a robot's Jacobians move: this one refactorises at every step
    solvers[REFACTORISING] = HierarchicalSolver(backend="compiled", reuse_factorisation=False)
    # a second direct solver with DAQP's calls timed, apart, so that the timers' own cost stays
    # out of the direct backend's figures
    probe = HierarchicalSolver(backend="direct")
    for hqp in (*solvers.values(), probe):
        hqp.solve(stacks[0])  # compile
    per_level = {label: [[] for _ in stacks[0]] for label in solvers}
    split = {label: [([], []) for _ in range(len(stacks[0]))] for label in solvers}  # (build, solve) a level
    min_norm = {label: [] for label in solvers}
    total = {label: [] for label in (*solvers, "DAQP hierarchical")}
    xs = {label: [] for label in total}
    last, daqp_calls = {}, []
    for st in stacks:
        for label, hqp in solvers.items():
            t0 = time.perf_counter()
            sol = hqp.solve(st)
            total[label].append(time.perf_counter() - t0)
            for k, r in enumerate(sol.levels):
                per_level[label][k].append(r.build_time + r.solve_time)
                split[label][k][0].append(r.build_time)
                split[label][k][1].append(r.solve_time)
            min_norm[label].append(sol.min_norm_time)
            xs[label].append(sol.x)
            last[label] = sol
        with calls_timed(daqp_model, ("update", "solve")) as spent:  # DAQP's own calls, the rest is hqpbench's
            probe.solve(st)
        daqp_calls.append(spent[0])
        t0 = time.perf_counter()
        x = daqp_hierarchical(st)
        total["DAQP hierarchical"].append(time.perf_counter() - t0)
        xs["DAQP hierarchical"].append(x)
    results = {}
    for label in solvers:
        results[label] = {
            "solver": last[label].solver,
            "levels_ms": [_median_ms(s) for s in per_level[label]],
            # a level's rows reduced to its QP (projections, null spaces, assembly), then its QP solve
            "levels_split_ms": [[_median_ms(b), _median_ms(q)] for b, q in split[label]],
            "min_norm_ms": _median_ms(min_norm[label]),
            "total_ms": _median_ms(total[label]),
            "x": np.array(xs[label]),
        }
    results["direct"]["daqp_calls_ms"] = _median_ms(daqp_calls)
    results["rho = 0"] = _rho_zero(stacks)
    reference_x = results["cvxpy"]["x"]
    cv_solver = results["cvxpy"]["solver"]
    n_naive = max(10, repeats // 10)
    naive_t, naive_x = [], []
    for st in stacks[:n_naive]:
        t0 = time.perf_counter()
        naive_x.append(naive_cascade(st, cv_solver))
        naive_t.append(time.perf_counter() - t0)
    results["naive cvxpy"] = {"solver": cv_solver, "total_ms": _median_ms(naive_t), "x": np.array(naive_x)}
    results["DAQP hierarchical"] = {"solver": "daqp", "total_ms": _median_ms(total["DAQP hierarchical"]),
                                    "x": np.array(xs["DAQP hierarchical"])}
    for label, res in results.items():
        if label == "rho = 0":
            continue
        k = res["x"].shape[0]
        res["max_dx"] = float(np.max(np.abs(res["x"] - reference_x[:k])))
    results["_meta"] = {"repeats": repeats, "naive_repeats": n_naive, "seed": seed}
    return results


def as_json(results: dict) -> dict:
    """The figures without the arrays of x."""
    return {label: {k: v for k, v in r.items() if k != "x"} for label, r in results.items()}


def format_report(results: dict) -> str:
    meta = results["_meta"]
    cv, di = results["cvxpy"], results["direct"]
    naive, hier = results["naive cvxpy"], results["DAQP hierarchical"]
    lines = [
        f"HRP-2-sized stack: n=34; L1 12 eq + 89 ineq, L2 3 eq, L3 2 eq, min-norm; "
        f"{meta['repeats']} control steps (naive: {meta['naive_repeats']}), medians in ms",
        "",
        f"{'method':<22}{'solver':<10}{'L1':>8}{'L2':>8}{'L3':>8}{'min-norm':>10}{'total':>9}{'max|dx| vs cvxpy':>19}",
    ]
    for label in _BACKENDS:
        r = results[label]
        lv = "".join(f"{t:>8.3f}" for t in r["levels_ms"])
        lines.append(f"{label:<22}{r['solver']:<10}{lv}{r['min_norm_ms']:>10.3f}{r['total_ms']:>9.3f}"
                     f"{r['max_dx']:>19.2e}")
    for label in ("naive cvxpy", "DAQP hierarchical"):
        r = results[label]
        lines.append(f"{label:<22}{r['solver']:<10}{'':>34}{r['total_ms']:>9.3f}{r['max_dx']:>19.2e}")
    lines += [
        "",
        f"naive rebuild / cvxpy backend (same solver): {naive['total_ms'] / cv['total_ms']:.1f}x",
        f"cvxpy backend / direct backend:              {cv['total_ms'] / di['total_ms']:.1f}x",
        f"direct backend / DAQP hierarchical:          {di['total_ms'] / hier['total_ms']:.2f}x",
        f"compiled backend / DAQP hierarchical:        {results['compiled']['total_ms'] / hier['total_ms']:.2f}x"
        " (floor 1.2x)",
        f"direct backend / compiled backend:           {di['total_ms'] / results['compiled']['total_ms']:.2f}x",
        f"compiled, refactorising every step (no reuse) / DAQP hierarchical: "
        f"{results[REFACTORISING]['total_ms'] / hier['total_ms']:.2f}x",
        f"rho = 0 on every level: compiled {results['rho = 0']['total_ms']['compiled']:.3f} ms, backend daqp-h "
        f"{results['rho = 0']['total_ms']['daqp-h']:.3f} ms, max|dx| {results['rho = 0']['max_dx']:.1e}",
        f"cvxpy backend / direct backend:              {cv['total_ms'] / di['total_ms']:.2f}x (floor 1.5x)",
        "(DAQP hierarchical normalises rows and is not regularised like eq. 49: its max|dx| is a "
        "difference of problem, not of accuracy)",
        "",
        "per level, building the QP (projections, null spaces, assembly) + solving it [ms]:",
        *(f"  {label:<20}" + "  ".join(f"L{k + 1} {b:.3f} + {q:.3f}" for k, (b, q) in
                                        enumerate(results[label]["levels_split_ms"]))
          for label in ("direct", "compiled", REFACTORISING)),
        "",
        f"of a direct solve, DAQP's own calls (update and solve of its {len(di['levels_ms']) + 1} level QPs): "
        f"{di['daqp_calls_ms']:.3f} ms = {di['daqp_calls_ms'] / hier['total_ms']:.2f}x DAQP hierarchical",
        f"  the rest (null spaces, projections, QP assembly, in Python): "
        f"{di['total_ms'] - di['daqp_calls_ms']:.3f} ms; at 2x it would have "
        f"{max(2 * hier['total_ms'] - di['daqp_calls_ms'], 0.0):.3f} ms",
    ]
    return "\n".join(lines)


def docs_table(doc: dict) -> str:
    """docs/benchmarks.md's solver table, from a file ``bench solver -o`` wrote."""
    from .machine import describe
    from .table import markdown

    r = doc["result"]
    levels = len(r["direct"]["levels_ms"])
    rows = []
    for label in (b for b in _BACKENDS if b in r):  # files written before the compiled core have two
        rows.append([label, r[label]["solver"], *[f"{t:.3f}" for t in r[label]["levels_ms"]],
                     f"{r[label]['min_norm_ms']:.3f}", f"**{r[label]['total_ms']:.3f}**"])
    for label in ("naive cvxpy", "DAQP hierarchical"):
        rows.append([label, r[label]["solver"], *[""] * (levels + 1), f"{r[label]['total_ms']:.3f}"])
    headers = ["method", "solver", *[f"L{i + 1}" for i in range(levels)], "min-norm", "total [ms]"]
    cv, di, hier = r["cvxpy"]["total_ms"], r["direct"]["total_ms"], r["DAQP hierarchical"]["total_ms"]
    return "\n".join([
        f"`{doc['command']}` ({describe(doc['machine'])}), medians:", "",
        markdown(headers, rows), "",
        f"- cvxpy / direct: {cv / di:.2f}x; direct / DAQP hierarchical: {di / hier:.2f}x"
        + (f"; compiled / DAQP hierarchical: {r['compiled']['total_ms'] / hier:.2f}x" if "compiled" in r else "")
        + (f"; refactorising every step: {r[REFACTORISING]['total_ms'] / hier:.2f}x" if REFACTORISING in r else ""),
        *([f"- every level at rho = 0: compiled {r['rho = 0']['total_ms']['compiled']:.3f} ms, backend daqp-h "
           f"{r['rho = 0']['total_ms']['daqp-h']:.3f} ms, max|dx| between them {r['rho = 0']['max_dx']:.1e}"]
          if "rho = 0" in r else []),
        *(f"- {label}, per level, building its QP + solving it [ms]: "
          + ", ".join(f"L{k + 1} {b:.3f} + {q:.3f}" for k, (b, q) in enumerate(r[label]["levels_split_ms"]))
          for label in ("direct", "compiled", REFACTORISING) if "levels_split_ms" in r.get(label, {})),
        f"- DAQP's own calls inside a direct solve: {r['direct']['daqp_calls_ms']:.3f} ms = "
        f"{r['direct']['daqp_calls_ms'] / hier:.2f}x DAQP's whole hierarchical solve; the rest of the direct "
        f"solve (null spaces, projections, QP assembly): {di - r['direct']['daqp_calls_ms']:.3f} ms",
    ])
