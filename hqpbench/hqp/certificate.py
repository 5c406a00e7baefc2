"""Is a level's answer optimal inside the set handed down? The cascade's check of a fallback.

A level QP (``base.LevelQP``) with the slack eliminated is ``min F(z) = ||A z - b||^2 +
||max(0, C z - d)||^2 + rho^2 ||z||^2 + q'z`` over ``G z <= g``: convex and differentiable, so z
is optimal iff it meets the rows and ``grad F(z) + G_a' lam = 0`` for some ``lam >= 0`` on the
rows active at z (KKT). The check needs no solver's tolerance: stationarity is the least
residual of that system (scipy's NNLS) relative to the size of the gradient's terms, as
``bench.reference.kkt_gaps`` measures whole stacks. An answer that fails is that solver's
failure, and the cascade tries the next one.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .backends.base import LevelQP

#: a row with less room than this (relative to max(1, |g|)) counts as active at z
ACTIVE = 1e-7
#: the largest stationarity residual accepted, relative to the gradient's terms
STATIONARY = 1e-6
#: the largest violation of the set handed down accepted, relative to max(1, |g|)
FEASIBLE = 1e-7
#: the gradient's scale is at least this times the data's (||A|| ||b|| + ||C|| ||d|| + ||q||)
FLOOR = 1.0


class Certificate(NamedTuple):
    stationarity: float  # relative residual of the KKT system
    infeasibility: float  # worst violation of G z <= g, relative to max(1, |g|)

    @property
    def ok(self) -> bool:
        return self.stationarity <= STATIONARY and self.infeasibility <= FEASIBLE

    def describe(self) -> str:
        return f"stationarity {self.stationarity:.2g} (<= {STATIONARY:g}), infeasibility {self.infeasibility:.2g} " \
               f"(<= {FEASIBLE:g})"


def outside(qp: LevelQP, z: np.ndarray) -> float:
    """How far z leaves the set handed down, G z <= g, relative to max(1, |g|); 0 inside it."""
    if not qp.G.shape[0]:
        return 0.0
    return float(max(0.0, np.max((qp.G @ z - qp.g) / np.maximum(1.0, np.abs(qp.g)))))


def certify(qp: LevelQP, z: np.ndarray, data: float | None = None) -> Certificate:
    """The KKT residuals of z for the level QP. ``data``: the level's size in x, before the
    reduction to z (the cascade's ``||A|| ||b|| + ||C|| ||d|| + ||q||`` with the full A and C):
    a level nearly dependent on the ones above has a reduced A of round-off size (singular values
    of 1e-8 against rows of norm 1, measured on a humanoid), whose own scale would read round-off
    in the gradient as a relative error of 1e-5."""
    from scipy.optimize import nnls

    z = np.asarray(z, dtype=float)
    residual = qp.A @ z - qp.b if qp.A.shape[0] else np.zeros(0)
    excess = np.maximum(qp.C @ z - qp.d, 0.0) if qp.C.shape[0] else np.zeros(0)
    grad = 2.0 * (qp.A.T @ residual + qp.C.T @ excess + qp.rho**2 * z) + qp.q
    scale = 2.0 * (float(np.linalg.norm(qp.A, axis=1) @ np.abs(residual)) if residual.size else 0.0)
    scale += 2.0 * (float(np.linalg.norm(qp.C, axis=1) @ excess) if excess.size else 0.0)
    scale += float(np.linalg.norm(2.0 * qp.rho**2 * z + qp.q))
    # a gradient of round-off size is no evidence against z: the terms are measured against at
    # least FLOOR times the data's own size (an exact answer's residual of 1e-17 otherwise reads 1)
    own = float(np.linalg.norm(qp.A) * np.linalg.norm(qp.b) + np.linalg.norm(qp.C) * np.linalg.norm(qp.d)
                + np.linalg.norm(qp.q))
    scale = max(scale, FLOOR * own, FLOOR * (data or 0.0))
    infeasible = outside(qp, z)
    G_active = np.zeros((0, z.size))
    if qp.G.shape[0]:
        room = (qp.g - qp.G @ z) / np.maximum(1.0, np.abs(qp.g))
        G_active = qp.G[room <= ACTIVE]
    if scale == 0.0:
        return Certificate(0.0, infeasible)
    if G_active.shape[0]:
        stationary = float(nnls(G_active.T, -grad, maxiter=50 * G_active.shape[0])[1])
    else:
        stationary = float(np.linalg.norm(grad))
    return Certificate(stationary / scale, infeasible)
