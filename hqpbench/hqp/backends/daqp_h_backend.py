"""DAQP's own hierarchical solve as a cascade backend (``backend: daqp-h``), for stacks whose
levels all have rho = 0.

One DAQP call for the whole stack (its ``break_points``): every level soft (an empty first
level), equalities as two-sided rows, min 1/2 |x|^2 below the last level, so the answer is the
minimal-norm point of the last level's optimal set (``min_norm`` is implied). DAQP normalises
each row and hands each level's slacks down as ``C x <= d + w*``; its bounds are perturbed by
``lambda rho_soft``, so the soft weights are all set to ``rho_soft`` (1e-8): with other weights
the sets it hands down are not the levels' optimal sets (read in DAQP's hierarchical loop). It
cannot solve eq. (49) with rho > 0 (its proximal iterations cancel a soft weight of rho^2): such
a stack is refused in one line naming the level.

It returns only the final x: every ``LevelReport.optimum`` is that x (the levels' task values
at x are their optimal values when the stack is solved exactly).
"""

from __future__ import annotations

import importlib
import time

import numpy as np

from ...exceptions import InvalidStackError, LevelSolveError
from .base import CascadeBackend, LevelOutcome

RHO_SOFT = 1e-8
SETTINGS = {"primal_tol": 1e-9, "rho_soft": RHO_SOFT}


def hierarchical_data(levels):
    """(A, upper, lower, break points): the stack as DAQP's hierarchical problem."""
    rows = [np.vstack([lv.A, lv.C]) for lv in levels]
    A = np.ascontiguousarray(np.vstack(rows))
    upper = np.concatenate([np.concatenate([lv.b, lv.d]) for lv in levels])
    lower = np.concatenate([np.concatenate([lv.b, np.full(lv.C.shape[0], -1e30)]) for lv in levels])
    breaks = np.cumsum([0] + [r.shape[0] for r in rows]).astype(np.int32)
    return A, upper, lower, breaks


def solve_hierarchical(daqp, levels, settings=SETTINGS) -> tuple[np.ndarray | None, int]:
    """(x, DAQP's exit flag); x is None when DAQP did not solve the stack."""
    n = levels[0].A.shape[1]
    A, upper, lower, breaks = hierarchical_data(levels)
    model = daqp.Model()
    model.settings = dict(settings)
    sense = np.zeros(A.shape[0], dtype=np.int32)
    flag, _ = model.setup(np.eye(n), None, A, upper, lower, sense, breaks)
    model.settings = dict(settings)  # kept for sure only by a second setup (daqp_model.new_model)
    flag, _ = model.setup(np.eye(n), None, A, upper, lower, np.zeros_like(sense), breaks)
    if flag < 0:
        return None, flag
    weights = np.full(A.shape[0], settings.get("rho_soft", RHO_SOFT))
    model.soft_weights(rho_l=weights, rho_u=weights, w_l=np.zeros_like(weights), w_u=np.zeros_like(weights))
    x, _, flag, _ = model.solve()
    if flag <= 0 or not np.isfinite(x).all():
        return None, flag
    return np.asarray(x, dtype=float), flag


class DaqpHierarchicalBackend(CascadeBackend):
    """DAQP's hierarchical QP for the whole stack; rho = 0 stacks only.

    Options:
        solver_settings: DAQP settings over ``SETTINGS`` (primal_tol 1e-9, rho_soft 1e-8).
    """

    name = "daqp-h"
    OPTIONS = ("solver_settings",)

    @classmethod
    def qp_solvers(cls) -> dict[str, str | None]:
        from .plugins import package_version

        return {"daqp": package_version("daqp")}

    def __init__(self, shape, min_norm, solver, options):
        super().__init__(shape, min_norm, solver, options)
        if solver not in (None, "daqp"):
            from ...exceptions import SolverNotAvailableError

            raise SolverNotAvailableError(f"backend 'daqp-h' is DAQP's own hierarchical solve; valid solver: daqp "
                                          f"(got {solver!r})")
        if self.band:
            raise InvalidStackError(f"backend 'daqp-h' keeps DAQP's own sets: band={self.band} is not one of its "
                                    "options (use backend 'compiled' or 'direct')")
        self._daqp = importlib.import_module("daqp")
        self._settings = {**SETTINGS, **options.get("solver_settings", {})}

    @property
    def solver(self) -> str:
        return "daqp"

    def solve_qp(self, key, name, qp, solvers="all", failed=None):  # pragma: no cover - the stack is solved whole
        raise NotImplementedError("backend 'daqp-h' solves whole stacks (solve_stack)")

    def solve_stack(self, levels, min_norm: bool):
        for k, level in enumerate(levels):
            if level.rho != 0.0:
                raise InvalidStackError(f"backend 'daqp-h' solves rho = 0 stacks only: level {k + 1} "
                                        f"({level.name!r}) has rho = {level.rho:g}; use backend 'compiled' or "
                                        "'direct' (eq. 49)")
        t0 = time.perf_counter()
        x, flag = solve_hierarchical(self._daqp, levels, self._settings)
        spent = time.perf_counter() - t0
        if x is None:
            raise LevelSolveError(0, levels[0].name, f"DAQP hierarchical exit flag {flag} for the whole stack",
                                  "daqp-h", {})
        empty = np.zeros(0)
        outcome = LevelOutcome(z=empty, w=empty, status="optimal", solver="daqp-h", fallback=False, build_time=0.0,
                               solve_time=spent / len(levels))
        return x, [(x, outcome) for _ in levels], 0.0
