"""The cascade's own exact level solver: a primal active-set method started inside the set.

Why one of our own: the cascade re-anchors every level so that z = 0 lies in the set handed
down exactly (``solver._solve_reduced``), so a primal method has its feasible start for free,
and a level can then never be called infeasible: every iterate stays in the set. DAQP (dual)
and the interior-point solvers have no such start; at rho = 0 DAQP's proximal point met a
singular Hessian it called infeasible (a user's humanoid: 28 variables, a rank-3 Hessian, 4
rows active), and Clarabel's answer stopped 0.69 (relative) off the optimality conditions, which
moved every level below it (a torso level at 22.9 where 0.0076 is reachable).

The level QP (``base.LevelQP``) is solved in its slack form over ``y = (w, z)``::

    minimise   1/2 y' H y + f' y,   H = diag(I, A'A + rho^2 I),  f = (0, q/2 - A'b)
    subject to G z <= g,  C z - w <= d,  -w <= 0

(eq. 49-50 halved), with Nocedal & Wright's Algorithm 16.3: each iteration minimises over the
working set's null space (a least-squares solve of minimal norm: H may be singular, and the
gradient of a least-squares cost always lies in its range, so the subproblem has a solution),
steps to the first blocking row, and drops the row of most negative multiplier at a
subproblem's optimum. A blocking row that the working set implies is passed over (it binds
with them); a bounded number of iterations (degenerate cycling) is a failure, reported like any
solver's.
"""

from __future__ import annotations

import numpy as np

from .backends.base import LevelOutcome, LevelQP

NAME = "active-set"
_STEP = 1e-12  # a step shorter than this (relative to 1 + |y|) is no step
_DUAL = 1e-10  # a multiplier above -this (relative to the gradient) is nonnegative
_INDEPENDENT = 1e-9  # a row whose part outside the working set's span is below this is dependent
_PARALLEL = 1e-11  # a step meeting a row at less than this (relative) runs along it
MAX_ITERATIONS = 400  # each an SVD of the working set: a large degenerate level costs seconds, not minutes


def solve(qp: LevelQP, max_iterations: int | None = None) -> tuple[np.ndarray | None, np.ndarray | None, str]:
    """(z, w, status) of a level QP; z None with the status when it did not converge."""
    p, m, mg = qp.A.shape[1], qp.C.shape[0], qp.G.shape[0]
    n = m + p
    H = np.zeros((n, n))
    H[:m, :m] = np.eye(m)
    H[m:, m:] = qp.A.T @ qp.A + qp.rho**2 * np.eye(p)
    f = np.concatenate([np.zeros(m), 0.5 * qp.q - qp.A.T @ qp.b])
    M = np.zeros((mg + 2 * m, n))  # every row as M y <= r
    M[:mg, m:] = qp.G
    M[mg:mg + m, :m] = -np.eye(m)
    M[mg:mg + m, m:] = qp.C
    M[mg + m:, :m] = -np.eye(m)
    r = np.concatenate([qp.g, qp.d, np.zeros(m)])
    row_norm = np.sqrt(np.einsum("ij,ij->i", M, M))
    y = np.concatenate([np.maximum(-qp.d, 0.0), np.zeros(p)])  # z = 0 is in the set: the cascade anchors it
    if np.any(M @ y - r > 1e-9 * np.maximum(1.0, np.abs(r))):
        return None, None, "start outside the set (the prior rows' room must be >= 0)"
    working: list[int] = []
    limit = max_iterations or min(10 * (n + len(r)) + 50, MAX_ITERATIONS)
    for _ in range(limit):
        grad = H @ y + f
        N = _null_space(M[working]) if working else None
        if N is None:
            step = -np.linalg.lstsq(H, grad, rcond=None)[0] if n else np.zeros(0)
        elif N.shape[1] == 0:
            step = np.zeros(n)
        else:
            u = np.linalg.lstsq(N.T @ H @ N, -(N.T @ grad), rcond=None)[0]
            step = N @ u
        if np.linalg.norm(step) <= _STEP * (1.0 + np.linalg.norm(y)):
            if not working:
                return _answer(y, m, p)
            lam = np.linalg.lstsq(M[working].T, -grad, rcond=None)[0]
            worst = int(np.argmin(lam))
            if lam[worst] >= -_DUAL * max(1.0, float(np.linalg.norm(grad))):
                return _answer(y, m, p)
            working.pop(worst)
            continue
        Ms = M @ step
        room = r - M @ y
        # a row blocks when the step moves against it by more than round-off of its own size
        blocking = Ms > _PARALLEL * row_norm * float(np.linalg.norm(step))
        blocking[working] = False
        alpha, hit = 1.0, -1
        for j in np.flatnonzero(blocking)[np.argsort(np.maximum(room[blocking], 0.0) / Ms[blocking])]:
            ratio = max(float(room[j]), 0.0) / float(Ms[j])
            if ratio >= 1.0:
                break
            if working and _dependent(M[working], M[j]):
                continue  # implied by the working set: it binds when they do (round-off made it block)
            alpha, hit = ratio, int(j)
            break
        y = y + alpha * step
        if hit >= 0:
            working.append(hit)
    return None, None, f"iteration_limit ({limit})"


def outcome(build_time: float, solve_time: float, z, w, status) -> LevelOutcome:
    return LevelOutcome(z=z, w=w, status=status, solver=NAME, fallback=True, build_time=build_time,
                        solve_time=solve_time)


def _answer(y: np.ndarray, m: int, p: int):
    return y[m:].copy(), np.maximum(y[:m], 0.0), "optimal"


def _null_space(R: np.ndarray) -> np.ndarray:
    _, s, vt = np.linalg.svd(R, full_matrices=True)
    rank = int(np.count_nonzero(s > 1e-12 * max(1.0, s[0] if s.size else 0.0)))
    return vt[rank:].T


def _dependent(R: np.ndarray, row: np.ndarray) -> bool:
    coef = np.linalg.lstsq(R.T, row, rcond=None)[0]
    return float(np.linalg.norm(R.T @ coef - row)) <= _INDEPENDENT * max(1.0, float(np.linalg.norm(row)))
