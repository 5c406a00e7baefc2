"""A cascade backend that hands each level QP to any solver qpsolvers knows.

The level QP in z (hqpbench.hqp.backends.base) with the slack w of the level's inequalities:

    minimise   ||A z - b||^2 + ||w||^2 + rho^2 ||z||^2 + q' z
    subject to G z <= g,  C z - w <= d,  w >= 0

as the QP in (z, w): P = 2 diag(A'A + rho^2 I, I), c = (q - 2 A'b, 0).
"""

import time

import numpy as np
import qpsolvers

from hqpbench.exceptions import LevelSolveError
from hqpbench.hqp.backends.base import CascadeBackend, LevelOutcome


class QpsolversBackend(CascadeBackend):
    name = "qpsolvers"
    PROTOCOL = 1
    OPTIONS = ("band",)

    def __init__(self, shape, min_norm, solver, options):
        super().__init__(shape, min_norm, solver, options)
        self._solver = (solver or "daqp").lower()
        if self._solver not in qpsolvers.available_solvers:
            from hqpbench.exceptions import SolverNotAvailableError

            raise SolverNotAvailableError(f"qpsolvers has no solver {self._solver!r} installed; available: "
                                          f"{', '.join(qpsolvers.available_solvers)}")

    @classmethod
    def qp_solvers(cls):
        return {s: qpsolvers.__version__ for s in qpsolvers.available_solvers}

    @property
    def solver(self):
        return self._solver

    def solve_qp(self, key, name, qp, solvers="all", failed=None):
        t0 = time.perf_counter()
        p, m = qp.A.shape[1], qp.C.shape[0]
        P = np.zeros((p + m, p + m))
        P[:p, :p] = 2.0 * (qp.A.T @ qp.A + qp.rho**2 * np.eye(p))
        P[p:, p:] = 2.0 * np.eye(m)
        c = np.concatenate([qp.q - 2.0 * qp.A.T @ qp.b, np.zeros(m)])
        G = np.vstack([np.hstack([qp.G, np.zeros((qp.G.shape[0], m))]),
                       np.hstack([qp.C, -np.eye(m)]),
                       np.hstack([np.zeros((m, p)), -np.eye(m)])])
        h = np.concatenate([qp.g, qp.d, np.zeros(m)])
        t1 = time.perf_counter()
        x = qpsolvers.solve_qp(P, c, G if len(h) else None, h if len(h) else None, solver=self._solver)
        t2 = time.perf_counter()
        if x is None or not np.all(np.isfinite(x)):
            raise LevelSolveError(key, name, f"qpsolvers/{self._solver} found no solution", self._solver)
        return LevelOutcome(x[:p], np.maximum(x[p:], 0.0), "optimal", self._solver, False, t1 - t0, t2 - t1)
