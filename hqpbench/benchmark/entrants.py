"""The solvers entered in the benchmark: a registry of names, each a factory of an entrant.

An entrant is any object with ``solve(levels) -> x`` (levels: a sequence of
``hqpbench.hqp.Level``, each with ``A, b, C, d, rho``; x: the final point, shape (n,)) that
raises on failure. A new entrant is made for every problem solved cold; one entrant solves a
whole control sequence in order when timed warm. ``solves = "hqp"`` says it solves the
benchmark's problem (the lexicographic optimum of eq. 49, then the least-norm point);
anything else (``"weighted"``, ``"rho = 0 only"``) is scored as a different problem where the
levels' rho or priorities make it one.

Entered here: hqpbench's own backends (every one the backend registry lists, plugins too),
DAQP's hierarchical solve, a naive cascade over each QP solver qpsolvers finds, and a weighted
single QP (level k weighted 10^(3 (p - 1 - k))). A third party enters with an entry point of the group
``hqpbench.benchmark_solvers`` naming a factory: ``mine = "mypkg.bench:make"``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

log = logging.getLogger(__name__)
GROUP = "hqpbench.benchmark_solvers"
CVXPY_SOLVERS = ("DAQP", "CLARABEL", "OSQP")


class Backend:
    """hqpbench's cascade with one backend and QP solver, no fallback (a failure is the solver's)."""

    solves = "hqp"

    def __init__(self, backend: str, solver: str | None = None):
        from ..hqp import HierarchicalSolver
        from ..hqp.backends import get_backend_class

        # the built-in backends fall back to another QP solver unless told not to; a plugin's
        # backend has its own options
        options = {"fallback": None} if "fallback" in getattr(get_backend_class(backend), "OPTIONS", ()) else {}
        self.hqp = HierarchicalSolver(backend=backend, solver=solver, **options)

    def solve(self, levels) -> np.ndarray:
        return np.asarray(self.hqp.solve(list(levels)).x, dtype=float)


def _qp(solver: str, P, q, G, h, A=None, b=None):
    import qpsolvers

    x = qpsolvers.solve_qp(P, q, G if G is not None and len(G) else None, h if h is not None and len(h) else None,
                           A if A is not None and len(A) else None, b if b is not None and len(b) else None,
                           solver=solver)
    if x is None:
        raise RuntimeError(f"{solver}: no solution")
    return np.asarray(x, dtype=float)


class NaiveCascade:
    """One QP a level in (x, w) with any qpsolvers solver: the levels above kept as
    ``A_j x = A_j x_j*`` and ``C_j x <= d_j + w_j*`` (their slacks fixed at the optimum), then
    the least-norm point of the last set. No elimination, no tolerance handling: what a first
    implementation does."""

    solves = "hqp"

    def __init__(self, solver: str):
        self.solver = solver

    def solve(self, levels) -> np.ndarray:
        n = levels[0].A.shape[1]
        E, e, G, g = np.zeros((0, n)), np.zeros(0), np.zeros((0, n)), np.zeros(0)
        for lv in levels:
            m = lv.C.shape[0]
            P = np.zeros((n + m, n + m))
            P[:n, :n] = 2.0 * (lv.A.T @ lv.A + lv.rho**2 * np.eye(n))
            P[n:, n:] = 2.0 * np.eye(m)
            q = np.concatenate([-2.0 * lv.A.T @ lv.b, np.zeros(m)])
            GG = np.vstack([np.hstack([G, np.zeros((len(G), m))]), np.hstack([lv.C, -np.eye(m)]),
                            np.hstack([np.zeros((m, n)), -np.eye(m)])])
            hh = np.concatenate([g, lv.d, np.zeros(m)])
            z = _qp(self.solver, P, q, GG, hh, np.hstack([E, np.zeros((len(E), m))]), e)
            x, w = z[:n], np.maximum(z[n:], 0.0)
            E, e = np.vstack([E, lv.A]), np.concatenate([e, lv.A @ x])
            G, g = np.vstack([G, lv.C]), np.concatenate([g, lv.d + w])
        return _qp(self.solver, 2.0 * np.eye(n), np.zeros(n), G, g, E, e)


class Weighted:
    """One QP: level k's cost weighted 10^(3 (p - 1 - k)), the first level heaviest; the common
    foil in whole-body control."""

    solves = "hqp"  # an approximation of the same problem: scored against it, to show what priority is worth

    def __init__(self, solver: str):
        self.solver = solver

    def solve(self, levels) -> np.ndarray:
        n, p = levels[0].A.shape[1], len(levels)
        ms = [lv.C.shape[0] for lv in levels]
        N = n + sum(ms)
        P, q = np.zeros((N, N)), np.zeros(N)
        rows, h, at = [], [], n
        for k, lv in enumerate(levels):
            wk = 10.0 ** (3 * (p - 1 - k))
            P[:n, :n] += 2.0 * wk * (lv.A.T @ lv.A + lv.rho**2 * np.eye(n))
            q[:n] += -2.0 * wk * lv.A.T @ lv.b
            m = ms[k]
            P[at:at + m, at:at + m] = 2.0 * wk * np.eye(m)
            block = np.zeros((2 * m, N))
            block[:m, :n], block[:m, at:at + m], block[m:, at:at + m] = lv.C, -np.eye(m), -np.eye(m)
            rows.append(block)
            h.append(np.concatenate([lv.d, np.zeros(m)]))
            at += m
        P[:n, :n] += 2e-8 * np.eye(n)  # the least-norm point among equal costs, roughly (and P > 0)
        return _qp(self.solver, P, q, np.vstack(rows), np.concatenate(h))[:n]


class DaqpHierarchical:
    """DAQP's own hierarchical solve (``break_points``): every level soft (an empty first level),
    equalities as two-sided rows, min 1/2 |x|^2 below the last level. DAQP normalises each row
    and hands each level's slacks down as ``C x <= d + w*``; with the soft weights all equal to
    its ``rho_soft`` (1e-8: its |x|^2 term then weighs 1e-8 against the slacks), the slacks'
    perturbation of the bounds and the weights agree. No rho: a stack with rho > 0 is another
    problem for it."""

    solves = "rho = 0 only"

    def __init__(self):
        import daqp

        self.daqp = daqp

    def solve(self, levels) -> np.ndarray:
        from ..hqp.backends.daqp_h_backend import solve_hierarchical

        x, flag = solve_hierarchical(self.daqp, levels)
        if x is None:
            raise RuntimeError(f"daqp: exit flag {flag}")
        return x


def _qpsolvers() -> list[str]:
    try:
        import qpsolvers
    except ImportError:
        return []
    return sorted(qpsolvers.available_solvers)


def builtin() -> dict[str, Callable[[], object]]:
    from ..hqp.backends import available_backends

    out: dict[str, Callable[[], object]] = {}
    for backend in available_backends():
        if backend == "daqp-h":
            continue  # the entrant daqp-h below, the same solve
        if backend == "cvxpy":
            for s in CVXPY_SOLVERS:
                out[f"hqpbench-cvxpy-{s.lower()}"] = lambda s=s: Backend("cvxpy", s)
        else:
            out[f"hqpbench-{backend}"] = lambda backend=backend: Backend(backend)
    out["daqp-h"] = DaqpHierarchical
    for s in _qpsolvers():
        out[f"cascade-{s}"] = lambda s=s: NaiveCascade(s)
    if "daqp" in _qpsolvers() or "clarabel" in _qpsolvers():
        s = "clarabel" if "clarabel" in _qpsolvers() else "daqp"
        out["weighted"] = lambda s=s: Weighted(s)
    return out


_problems: list[str] = []
_found: dict[str, Callable[[], object]] | None = None


def registry() -> dict[str, Callable[[], object]]:
    """Every entrant's name and factory: the built-in ones, then the plugins' (read once)."""
    global _found
    if _found is not None:
        return dict(_found)
    from ..entry_points import load_group

    out = builtin()
    found, problems = load_group(GROUP, "benchmark solver", out, lambda obj, name: None if callable(obj)
                                 else f"is {obj!r}, not a factory")
    _problems[:] = problems
    for line in problems:
        log.warning("%s", line)
    out.update({name: obj for name, (obj, _dist, _version) in found.items()})
    _found = out
    return dict(out)


DEFAULT = ("hqpbench-direct", "hqpbench-cvxpy-daqp", "daqp-h", "cascade-daqp", "weighted")
