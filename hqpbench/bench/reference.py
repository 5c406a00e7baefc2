"""Independent computations of the lexicographic optimum, for the tests and the stack corpus.

None of them reuses hqpbench's propagation, its backends or its cached problems (this module
imports nothing of ``hqpbench.hqp``):

- :func:`pinv_cascade` is the classical recursive pseudo-inverse solution (eq. 7, 9, 13).
- :func:`algorithm1_literal` is the paper's Algorithm 1 as printed: each level's rows are
  classified at x* into satisfied (kept as ``c x <= d``) and violated (frozen to
  ``c x = c x*``), equalities frozen to ``A x = A x*``, and every QP is a fresh
  non-parametric cvxpy problem solved by Clarabel.
- :func:`algorithm1_polished` is the same with every QP solved by OSQP to residuals of 1e-12
  and polished, kept only where every polish succeeded: the second reference, consulted where
  the first one and hqpbench disagree.
- :func:`kkt_gaps` solves nothing: it checks given level optima against the optimality
  conditions of Algorithm 1's sets, built from those optima (a certificate, for where neither
  reference is accurate enough).
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np

_CLARABEL = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "tol_ktratio": 1e-8}
#: the second reference: ADMM, then OSQP's polish (the KKT system of the active set it found,
#: solved directly), accepted only when the polish succeeded, i.e. improved on ADMM's residuals.
#: At 1e-12 ADMM alone is often as good as the polish can make it, and the polish then reports
#: failure; the looser rungs certify those (on 12 open random stacks: 0 at 1e-12, 6 at 1e-10)
_OSQP = {"max_iter": 200000, "polishing": True, "delta": 1e-10, "polish_refine_iter": 10}
OSQP_LADDER = (1e-12, 1e-10, 1e-9)
MET = 1e-20  # a level value below this: every row met to 1e-10


class Uncertified(Exception):
    """A level of the polished reference did not converge, or its polish did not succeed."""


def _pinv(M, tol):
    """Pseudo-inverse with an absolute singular-value threshold (round-off in A P is not rank)."""
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    keep = s > tol
    return (Vt[keep].T / s[keep]) @ U[:, keep].T


def pinv_cascade(levels, tol=1e-9):
    """Equality-only stacks, rho = 0: x_{k} = x_{k-1} + (A_k P_{k-1})^+ (b_k - A_k x_{k-1})."""
    n = levels[0].A.shape[1]
    x = np.zeros(n)
    P = np.eye(n)
    for lv in levels:
        AP = lv.A @ P
        AP_pinv = _pinv(AP, tol * max(1.0, np.linalg.norm(lv.A, 2)))
        x = x + AP_pinv @ (lv.b - lv.A @ x)
        P = P - AP_pinv @ AP
    return x


def level_cost(level, x):
    r = level.A @ x - level.b
    v = np.maximum(0.0, level.C @ x - level.d)
    return float(r @ r + v @ v)


def _affine_param(Abar, bbar, n, rank_tol=1e-9):
    """x = x0 + Z z spanning {x : Abar x = bbar} (least squares for inconsistent round-off)."""
    if not Abar:
        return np.zeros(n), np.eye(n)
    M = np.array(Abar)
    x0 = np.linalg.lstsq(M, np.array(bbar), rcond=None)[0]
    _, s, Vt = np.linalg.svd(M)
    rank = int(np.sum(s > rank_tol * max(1.0, s[0])))
    return x0, Vt[rank:].T


def _solve_in(Abar, bbar, Cbar, dbar, n, make_cost, solver="CLARABEL", eps=1e-12, level=None):
    """Minimise make_cost(x) over {Abar x = bbar, Cbar x <= dbar} in null-space coordinates.

    With OSQP, raises ``Uncertified`` unless the polish succeeded, or ``level`` (None for the
    min-norm step) is met exactly at x: a level of value 0 hands the same set to the levels
    below whichever of its optima is returned (no row violated, A x* = b), so its x* needs no
    polish. That is the common case of a first level of inequalities with rho = 0, whose
    optima form a whole polytope and whose polish, on a zero Hessian, cannot improve on ADMM.
    """
    x0, Z = _affine_param(Abar, bbar, n)
    z = cp.Variable(Z.shape[1]) if Z.shape[1] else None
    x = x0 + Z @ z if z is not None else cp.Constant(x0)
    cost, cons = make_cost(x)
    cons = cons + ([np.array(Cbar) @ x <= np.array(dbar)] if Cbar else [])
    prob = cp.Problem(cp.Minimize(cost), cons)
    with warnings.catch_warnings():  # "may be inaccurate": the status says so, and is kept
        warnings.simplefilter("ignore", UserWarning)
        # an ADMM iterate that diverged (OSQP's "infeasible") overflows in cvxpy's value of it;
        # the status, checked below, says so
        warnings.simplefilter("ignore", RuntimeWarning)
        settings = _CLARABEL if solver == "CLARABEL" else {**_OSQP, "eps_abs": eps, "eps_rel": eps}
        prob.solve(solver=solver, **settings)
    assert prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE), prob.status
    x_star = np.asarray(x.value, dtype=float).reshape(n)
    if solver == "OSQP" and z is not None:  # with no variable left, cvxpy calls no solver: exact
        info = getattr(prob.solver_stats.extra_stats, "info", None)
        polished = getattr(info, "status_polish", 0) == 1
        met = level is not None and level_cost(level, x_star) <= MET
        if prob.status != cp.OPTIMAL or not (polished or met):
            raise Uncertified(f"OSQP: {prob.status}, polish {getattr(info, 'status_polish', None)}")
    return x_star


def interior_margin(Abar, bbar, Cbar, dbar, n) -> float:
    """How deep inside its inequalities the set {Abar x = bbar, Cbar x <= dbar} reaches: the
    largest t <= 1 with ``Cbar x + t max(1, |c|) <= dbar`` for some x of the affine part (an LP,
    HiGHS). Below the solvers' feasibility tolerance (about 1e-7) the set has no interior that
    a solver can tell from none: its kept rows hold some implicit equalities, and the levels
    below it can change their value by O(1) when a bound moves by that tolerance."""
    from scipy.optimize import linprog

    if not Cbar:
        return float("inf")
    x0, Z = _affine_param(Abar, bbar, n)
    C, d = np.array(Cbar), np.array(dbar)
    p = Z.shape[1]
    scale = np.maximum(1.0, np.linalg.norm(C, axis=1))
    res = linprog(np.r_[np.zeros(p), -1.0], A_ub=np.hstack([C @ Z, scale[:, None]]), b_ub=d - C @ x0,
                  bounds=[(None, None)] * p + [(None, 1.0)], method="highs")
    return float(res.x[-1]) if res.status == 0 else float("-inf")


def _handed_down(lv, x, threshold):
    """What level ``lv``, solved at x, hands to the levels below (Algorithm 1, lines 12-21):
    (E, e) its equalities and the rows it violates by more than ``threshold`` (relative), frozen
    at x as ``E x = e``; (G, g) the rows it meets, kept as ``G x <= g``."""
    cx = np.array([row @ x for row in lv.C])  # row by row, as the reference has always computed it
    met = cx <= lv.d + threshold * np.maximum(1.0, np.abs(lv.d))
    E = np.vstack([lv.A, lv.C[~met]])
    return E, np.array([row @ x for row in E]), lv.C[met], lv.d[met]


def algorithm1_polished(levels, min_norm=True, threshold=1e-7, with_optima=False):
    """:func:`algorithm1_literal` with every QP solved by OSQP and polished, or None when no
    rung of ``OSQP_LADDER`` (ADMM's tolerance) certifies every level (``Uncertified``).

    The second reference, for stacks where the first one and hqpbench disagree: Clarabel's
    interior point stops at gaps of 1e-10, which on a level of curvature rho^2 = 1e-6 leaves x*
    about 1e-6 off in its flat directions (measured), enough to classify a row wrongly at the
    1e-7 threshold; a polished active-set solution has no such error.
    """
    for eps in OSQP_LADDER:  # the first rung on which every level is certified
        try:
            return algorithm1_literal(levels, min_norm, threshold, solver="OSQP", eps=eps, with_optima=with_optima)
        except (Uncertified, AssertionError, cp.error.SolverError):
            continue
    return None


def algorithm1_literal(levels, min_norm=True, threshold=1e-7, with_margins=False, solver="CLARABEL", eps=1e-12,
                       with_optima=False):
    """Algorithm 1 of the paper with eq. (49) regularisation; returns (x, values), and with
    ``with_margins`` the :func:`interior_margin` of the set each level is solved in, with
    ``with_optima`` (after them) each level's own optimum, one row per level.

    Frozen equalities are eliminated with an SVD null-space basis, as hqpbench now does too,
    but here every row is classified at x* with a threshold (hqpbench keeps every row in a
    fixed structure), each QP is a fresh non-parametric problem, and nothing else is shared.
    """
    n = levels[0].A.shape[1]
    Abar, bbar, Cbar, dbar = [], [], [], []
    values, margins, optima = [], [], []
    x_star = None
    for lv in levels:
        if with_margins:
            margins.append(interior_margin(Abar, bbar, Cbar, dbar, n))
        def make_cost(x, lv=lv):
            cost = lv.rho**2 * cp.sum_squares(x)
            cons = []
            if lv.A.shape[0]:
                cost = cost + cp.sum_squares(lv.A @ x - lv.b)
            if lv.C.shape[0]:
                w = cp.Variable(lv.C.shape[0], nonneg=True)
                cons.append(lv.C @ x - w <= lv.d)
                cost = cost + cp.sum_squares(w)
            return cost, cons

        x_star = _solve_in(Abar, bbar, Cbar, dbar, n, make_cost, solver, eps, lv)
        optima.append(np.asarray(x_star, dtype=float))
        values.append(level_cost(lv, x_star))
        E, e, G, g = _handed_down(lv, x_star, threshold)
        Abar += list(E)
        bbar += list(e)
        Cbar += list(G)
        dbar += list(g)
    if min_norm:
        x_star = _solve_in(Abar, bbar, Cbar, dbar, n, lambda x: (cp.sum_squares(x), []), solver, eps)
    out = (np.asarray(x_star), np.array(values))
    if with_margins:
        out += (np.array(margins),)
    if with_optima:
        out += (np.array(optima),)
    return out


#: kkt_gaps that certify a cascade: 1e-12 on every level that hands its set down, 1e-9 on the
#: last. A set handed down with an error e moves the values below by up to S e, and on the KUKA
#: stacks where the references give out S reaches 1e5 (the first reference's reach optimum,
#: 1.8e-10 off the conditions, moves the posture value by 1.7e-5): 1e-12 keeps that below 1e-7
KKT_TOL = 1e-12
KKT_TOL_LAST = 1e-9
#: the gradient's scale is at least this times the data's (the stack's largest row norm times
#: ||b|| + ||d||): far below every
#: tolerance above, so that only a scale of round-off size is lifted (1.0, the cascade's own floor,
#: certified seeded rho = 0.001 stacks whose references stand 5e-7 apart)
FLOOR = 1e-9


def kkt_gaps(levels, optima, threshold=1e-7) -> list[tuple[float, float]]:
    """(stationarity, feasibility) of each level's optimum in the set Algorithm 1 builds from
    the optima above it: a certificate that needs no solver's tolerance.

    The set of level k is ``A_j x = A_j x_j*`` and, for each row of C_j, ``c x <= d`` when x_j*
    meets it within ``threshold`` (relative) and ``c x = c x_j*`` otherwise, for every j < k.
    The level's objective ``||A x - b||^2 + ||max(0, C x - d)||^2 + rho^2 ||x||^2`` (eq. 49
    with the slack eliminated) is convex and differentiable, so x is optimal in that set iff
    ``grad + E' mu + G_a' lam = 0`` with lam >= 0 on the rows of G active at x. Stationarity
    is the least residual of that system (scipy's NNLS, mu split into two signs), relative to
    the size of the gradient's terms (each row's norm times its residual, and rho^2 |x|);
    feasibility the largest violation of the set's
    rows, relative to max(1, |rhs|).
    """
    from scipy.optimize import nnls

    n = levels[0].A.shape[1]
    E, e, G, g = np.zeros((0, n)), np.zeros(0), np.zeros((0, n)), np.zeros(0)
    gaps = []
    unit = max([1.0, *(float(np.max(np.linalg.norm(M, axis=1))) for lv in levels for M in (lv.A, lv.C) if M.size)])
    for lv, x in zip(levels, optima):
        x = np.asarray(x, dtype=float)
        parts = (lv.A.T @ (lv.A @ x - lv.b), lv.C.T @ np.maximum(lv.C @ x - lv.d, 0.0), lv.rho**2 * x)
        grad = 2.0 * sum(parts)
        room = g - G @ x
        infeasible = max(np.max(np.abs(E @ x - e) / np.maximum(1.0, np.abs(e)), initial=0.0),
                         np.max(-room / np.maximum(1.0, np.abs(g)), initial=0.0))
        active = room <= 1e-9 * np.maximum(1.0, np.abs(g))
        M = np.hstack([E.T, -E.T, G[active].T])
        # relative to the size of the gradient's terms row by row, which cancel at an interior
        # optimum: a pair of mirrored violated rows cancels inside C' max(0, C x - d) itself
        residual, violation = np.abs(lv.A @ x - lv.b), np.maximum(lv.C @ x - lv.d, 0.0)
        scale = 2.0 * (float(np.linalg.norm(lv.A, axis=1) @ residual) + float(np.linalg.norm(lv.C, axis=1) @ violation)
                       + float(np.linalg.norm(parts[2])))
        # at least FLOOR times the data's size, rows measured by the stack's largest: rows of
        # round-off norm (1e-19, a Jacobian row of joints that cannot move the frame) with large
        # residuals made a gradient of 5e-20 read 0.43 against a scale of 1e-19 (a Spirit 40 leg)
        scale = max(scale, FLOOR * unit * float(np.linalg.norm(lv.b) + np.linalg.norm(lv.d)))
        if scale == 0.0 or (lv.rho == 0.0 and level_cost(lv, x) <= MET):
            stationary = 0.0  # the objective's least value, 0, is attained: optimal with no multiplier
        elif M.shape[1]:
            stationary = float(nnls(M, -grad, maxiter=50 * M.shape[1])[1]) / scale
        else:
            stationary = float(np.linalg.norm(grad)) / scale
        gaps.append((stationary, float(infeasible)))
        E_k, e_k, G_k, g_k = _handed_down(lv, x, threshold)
        E, e = np.vstack([E, E_k]), np.concatenate([e, e_k])
        G, g = np.vstack([G, G_k]), np.concatenate([g, g_k])
    return gaps


def kkt_certified(levels, optima, tol=KKT_TOL, tol_last=KKT_TOL_LAST) -> bool:
    """Whether every level's optimum passes :func:`kkt_gaps`: within ``tol`` on the levels
    that hand a set down, ``tol_last`` on the last one."""
    gaps = kkt_gaps(levels, optima)
    limits = [tol] * (len(gaps) - 1) + [tol_last]
    return all(s <= t and f <= t for (s, f), t in zip(gaps, limits))
