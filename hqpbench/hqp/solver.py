"""The cascade of Algorithm 1: one QP per level, each inside the optimal set above it."""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from scipy.linalg.lapack import dgeqp3 as _geqp3
from scipy.linalg.lapack import dgesdd as _gesdd
from scipy.linalg.lapack import dgesvd as _gesvd
from scipy.linalg.lapack import dorgqr as _orgqr
from scipy.linalg.lapack import dtrtri as _trtri

from ..exceptions import InvalidStackError, LevelSolveError
from ..thresholds import VIOLATION_TOL
from . import active_set
from .backends import get_backend_class
from .backends.base import CascadeBackend, LevelOutcome, LevelQP
from .certificate import certify, outside
from .level import Level
from .solution import LevelReport, Solution
from .stack import StackShape, stack_shape, validate_stack

log = logging.getLogger(__name__)

DEFAULT_BACKEND = "cvxpy"
ACTIVE = 1e-9  # a kept row with less room than this (relative) at the anchor is active there
ZERO_ROW = 1e-10  # a row (or singular value) below this, relative to the rows in x, is round-off
FROZEN = 1e-7  # a row violated by more than this (relative) at x* is frozen; below it, the primary
# solver's primal tolerance (DAQP 1e-7) cannot tell it from a row met with equality (measured on 200
# random rho = 0.001 stacks: 63 off the reference by > 1e-6 with 1e-9, 45 with 1e-7, 47 with 1e-6)
HELD = 1e-9  # the primary's answer may leave the set handed down by this much (relative), no more: a
# warm DAQP answered 5e-5 outside the constraints' speed bounds on a racecar of pybullet_data, status optimal


def split_rank(AZ: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """(AZ with its round-off rank removed, orthonormal basis of its null space).

    A singular value counts as zero below ZERO_ROW max(1, scale), scale the norm of the rows
    in x: a row that depends on the levels above leaves only round-off in AZ (measured: 4.7e-16
    for a row of norm 1.9), which must neither count as rank (it would pin z) nor be inverted
    (1e-16 then steers z by 1e16).

    The rank is the SVD's. A QR with column pivoting of AZ' is tried first (a quarter of the
    SVD's cost on a 12 x 34 level, where the SVD took 45 us) and used only when it proves that
    the SVD would decide the same rank r: sigma_r+1 <= ||R22||_F <= tol and
    sigma_r >= 1 / ||R11^-1||_F > tol. Otherwise (a singular value near the threshold), the SVD.
    """
    m, p = AZ.shape
    if m == 0 or p == 0:
        return AZ, np.eye(p)
    tol = ZERO_ROW * max(1.0, scale)
    if m >= _QR_MIN_ROWS and p >= m:
        split = _split_by_pivoted_qr(AZ, tol)
        if split is not None:
            return split
    # LAPACK's divide and conquer, as np.linalg.svd, without numpy's wrapper (8 us a call here)
    u, s, vt, info = _gesdd(AZ, compute_uv=1, full_matrices=1)
    if info != 0:  # no convergence (rare in divide and conquer): the QR-iteration SVD
        u, s, vt, info = _gesvd(AZ, compute_uv=1, full_matrices=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"SVD of a {m} x {p} level did not converge (LAPACK info {info})")
    rank = len(s) if s[-1] > tol else int(np.count_nonzero(s > tol))  # s is sorted, largest first
    if rank == m:  # full row rank (the usual case): AZ has no round-off rank to remove
        return AZ, vt[rank:].T
    return (u[:, :rank] * s[:rank]) @ vt[:rank], vt[rank:].T


_QR_MIN_ROWS = 8  # below this the SVD costs what the QR and its certificate do (measured: 16 us each on 6 x 22)


@functools.lru_cache(maxsize=64)
def _upper(k: int) -> np.ndarray:
    """The cached mask of a k x k upper triangle (np.triu rebuilds it each call: 8 us)."""
    mask = np.triu(np.ones((k, k), dtype=bool))
    mask.setflags(write=False)
    return mask


def _split_by_pivoted_qr(AZ: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray] | None:
    """split_rank by AZ' P = Q R, or None when R does not certify the SVD's rank decision."""
    m, p = AZ.shape
    qr, jpvt, tau, _, info = _geqp3(np.asfortranarray(AZ.T))
    if info != 0:
        return None
    diagonal = np.abs(np.diagonal(qr))  # R's, non-increasing under pivoting
    rank = m if diagonal[-1] > tol else int(np.count_nonzero(diagonal > tol))
    R = qr[:m]  # R is its upper triangle (below it, the reflectors); dtrtri reads only that
    if rank < m:
        R = np.where(_upper(m), R, 0.0)
        if np.linalg.norm(R[rank:, rank:]) > tol:
            return None
    if rank:
        inv, info = _trtri(R[:rank, :rank])  # leaves the part below the diagonal as it was
        if info != 0:
            return None
        upper = inv[_upper(rank)]
        if not upper @ upper * tol * tol < 1.0:  # 1 / ||R11^-1||_F > tol
            return None
    full = np.zeros((p, p), order="F")
    full[:, :m] = qr
    Q, _, info = _orgqr(full, tau)
    if info != 0:
        return None
    if rank == m:
        return AZ, Q[:, rank:]
    clean = np.empty_like(AZ)
    clean[jpvt - 1] = (Q[:, :rank] @ R[:rank]).T  # undo the pivoting (LAPACK counts from 1)
    return clean, Q[:, rank:]


@functools.cache
def _eye(n: int) -> np.ndarray:
    """The shared, read-only identity of size n: the first level's Z, recognised by identity
    so that products with it are skipped."""
    eye = np.eye(n)
    eye.setflags(write=False)
    return eye


def implicit_equalities_eliminated(x, Z, G, g, G_norm=None):
    """(Z, G, g, G_norm) with the implicit equalities of {x + Z z : G (x + Z z) <= g}
    eliminated; G_norm (G's row norms, computed when omitted) follows the rows kept.

    Kept inequality rows can pin the set below to lower dimension without any of them being an
    equality: a violated row kept as ``c x <= c x*`` beside the rows that made it violated, or
    several rows active at a degenerate vertex of a rho = 0 level. The set then has no interior,
    and DAQP (a dual active-set method, which needs linearly independent active rows) called
    such feasible levels infeasible (measured on a KUKA iiwa stack: 4 rows active in 3
    dimensions). Only when the rows active at x are linearly dependent, a small LP finds which
    of them hold with equality on the whole set; those become equalities, eliminated like the
    levels' own, and leave G.
    """
    if G_norm is None:
        G_norm = row_norms(G)
    p = Z.shape[1]
    if p == 0 or G.shape[0] < 2:
        return Z, G, g, G_norm
    Gz = G @ Z
    room = g - G @ x
    live = row_norms(Gz) > ZERO_ROW * np.maximum(1.0, G_norm)
    active = np.flatnonzero((room <= ACTIVE * np.maximum(1.0, np.abs(g))) & live)
    if len(active) < 2:
        return Z, G, g, G_norm
    R = Gz[active]
    if np.linalg.matrix_rank(R) == len(active):
        return Z, G, g, G_norm  # independent: the set has an interior near x
    # each row at unit norm: whether a row can be made strict does not depend on its scale, and a
    # row of norm 5e-10 in z could reach no more than the LP's 1e-9 (a humanoid's orientation level
    # had 5 directions eliminated that way, and the posture level below it read 91.2 for 82.2)
    implicit = _implicit_rows(R / row_norms(R)[:, None])
    if not implicit.any():
        return Z, G, g, G_norm
    rows = active[implicit]
    Z = Z @ split_rank(R[implicit], float(np.linalg.norm(G[rows])))[1]
    keep = np.ones(G.shape[0], dtype=bool)
    keep[rows] = False
    return Z, G[keep], g[keep], G_norm[keep]


def row_norms(M: np.ndarray) -> np.ndarray:
    """Euclidean norm of each row (einsum: a third of np.linalg.norm's cost on small matrices)."""
    return np.sqrt(np.einsum("ij,ij->i", M, M))


def _implicit_rows(R: np.ndarray) -> np.ndarray:
    """Rows i of the cone {z : R z <= 0} with r_i z = 0 on all of it: repeated LPs
    max sum s_i, R z + s <= 0, 0 <= s <= 1, |z| <= 1 (HiGHS), until no row can be made strict."""
    from scipy.optimize import linprog

    k, p = R.shape
    undecided = np.ones(k, dtype=bool)
    while undecided.any():
        c = np.concatenate([np.zeros(p), -undecided.astype(float)])
        res = linprog(c, A_ub=np.hstack([R, np.eye(k)]), b_ub=np.zeros(k),
                      bounds=[(-1.0, 1.0)] * p + [(0.0, 1.0)] * k, method="highs")
        if res.status != 0:
            log.debug("implicit-equality test: %s; every row kept an inequality", res.message)
            return np.zeros(k, dtype=bool)
        strict = res.x[p:] > 1e-9
        if not (strict & undecided).any():
            break
        undecided &= ~strict
    return undecided


class _Prior(NamedTuple):
    """The inequality rows kept from the levels above: G x <= g, G's row norms, and the squared
    norm below which a row's part in z is round-off ((ZERO_ROW max(1, norm))^2)."""

    G: np.ndarray
    g: np.ndarray
    norm: np.ndarray
    floor2: np.ndarray

    @classmethod
    def of(cls, G: np.ndarray, g: np.ndarray, norm: np.ndarray) -> _Prior:
        return cls(G, g, norm, np.square(ZERO_ROW * np.maximum(1.0, norm)))


@functools.lru_cache(maxsize=16)
def _no_prior(n: int) -> _Prior:
    """No inequality kept yet (read-only, shared: the rows kept are always new arrays)."""
    empty = [np.zeros((0, n)), np.zeros(0), np.zeros(0)]
    for a in empty:
        a.setflags(write=False)
    return _Prior.of(*empty)


class HierarchicalSolver:
    """Solves stacks of levels by strict priority (Kanoun et al. 2011, eq. 39-41, 49-50).

    The optimal set of level k is propagated exactly as Propositions 4.1/4.2 state: its
    equalities ``A_k x = A_k x*`` by restricting every level below to ``x = x* + Z z``, Z an
    orthonormal basis of their null space (as Algorithm 1 does), so that no solver ever sees
    an equality constraint; its inequality rows met at x* stay ``c x <= d``, and its rows
    violated at x* (by more than ``FROZEN`` relative) are frozen, ``c x = c x*``, and
    eliminated like equalities (Algorithm 1, lines 12-21). Before each level the right-hand
    sides are re-anchored at the last optimum x*, so that z = 0 lies in the prior set exactly
    and round-off cannot empty it.

    One backend instance is compiled per stack shape and reused, so calling
    :meth:`solve` every control step with new numbers only re-solves.

    Args:
        backend: ``"cvxpy"`` (DPP problems), ``"direct"`` (QP data to the solver's API),
            ``"compiled"`` (the direct backend's cascade in C, ``hqp.core``) or ``"daqp-h"``
            (DAQP's own hierarchical solve, rho = 0 stacks only); plugins add others.
        solver: QP solver name for that backend (default DAQP). Whichever it is, when it fails
            on a level the fallbacks DAQP, Clarabel, OSQP (without it) try in turn, unless the
            ``fallback`` option names others or None; every fallback is reported.
        min_norm: Finish with the minimal-norm point of the last optimal set.
        violation_tol: A row is violated when ``c x - d > violation_tol max(1, |d|)``: at the
            final x in ``LevelReport.violated``, at the level's optimum in ``LevelReport.active``.
        band: Relative widening of the propagated inequality bounds (default 0: exact);
            the propagated equalities are always exact.
        options: Backend options, checked: ``cvxpy``: fallback, accept_inaccurate,
            compiled_map, solver_settings; ``direct``: warm_start, fallback, soft_rows,
            solver_settings; ``compiled``: direct's and reuse_factorisation; ``daqp-h``:
            solver_settings (see each backend class). Any other name is a TypeError.

    Raises:
        TypeError: for an option the backend does not read.
        SolverNotAvailableError: for an unknown backend or a solver that is not installed.
    """

    def __init__(self, backend: str = DEFAULT_BACKEND, solver: str | None = None,
                 min_norm: bool = True, violation_tol: float = VIOLATION_TOL, band: float | None = None,
                 **options):
        self.backend_name = backend
        self._backend_class = get_backend_class(backend)
        unknown = sorted(set(options) - set(self._backend_class.OPTIONS))
        if unknown:
            valid = ["backend", "solver", "min_norm", "violation_tol", "band",
                     *(o for o in self._backend_class.OPTIONS if o != "band")]
            raise TypeError(f"HierarchicalSolver() got an unexpected keyword argument {unknown[0]!r} for backend "
                            f"{backend!r}; valid: {', '.join(valid)}")
        if not (isinstance(violation_tol, (int, float)) and not isinstance(violation_tol, bool)
                and 0 < violation_tol < 1):
            raise InvalidStackError(f"violation_tol={violation_tol!r} must be a number in (0, 1)")
        self.solver_name = solver
        self.min_norm = bool(min_norm)
        self.violation_tol = float(violation_tol)
        if band is not None:
            if isinstance(band, bool) or not isinstance(band, (int, float)) or not band >= 0:
                raise InvalidStackError(f"band={band!r} must be a number >= 0")
            options["band"] = float(band)  # the compiled backend declines a banded stack
        self.band = float(options.get("band", 0.0))
        self.options = options
        self._compiled: dict[StackShape, CascadeBackend] = {}
        if solver is not None or "fallback" in options:
            # a solver or fallback that is not installed is refused here, not at the first solve:
            # a backend is built for the smallest stack, and not kept (it checks both when built)
            self._backend_class(stack_shape([Level(A=np.zeros((1, 1)), b=np.zeros(1))]), self.min_norm,
                                self.solver_name, self.options)

    def backend_for(self, shape: StackShape) -> CascadeBackend:
        """The compiled backend for a stack shape, built on first use."""
        backend = self._compiled.get(shape)
        if backend is None:
            t0 = time.perf_counter()
            backend = self._backend_class(shape, self.min_norm, self.solver_name, self.options)
            self._compiled[shape] = backend
            log.debug("compiled %s backend for shape %s in %.3f s", self.backend_name, shape,
                      time.perf_counter() - t0)
        return backend

    def reset(self) -> None:
        """Forget warm starts (keep the compiled backends): the next solve answers as a new
        solver's would, so that runs sharing one solver are reproducible one by one."""
        for backend in self._compiled.values():
            backend.reset()

    def solve(self, levels: Sequence[Level], n: int | None = None) -> Solution:
        """Solve a stack of levels (highest priority first).

        Raises:
            InvalidStackError: for an empty or inconsistent stack.
            LevelSolveError: when a level QP cannot be solved.
        """
        levels = validate_stack(levels, n)
        backend = self.backend_for(stack_shape(levels))
        whole = getattr(backend, "solve_stack", None)  # a backend that runs the cascade itself
        if whole is not None:
            done = whole(levels, self.min_norm)
            if done is not None:
                return self._solution(levels, backend, *done)
        n = levels[0].n
        x = np.zeros(n)
        Z = _eye(n)  # orthonormal basis of the directions the levels above leave free
        prior = _no_prior(n)
        outcomes = []
        for k, level in enumerate(levels):
            out, x, Z, prior = self._solve_level(backend, k, level.name, x, Z, prior, level)
            outcomes.append((out, x))  # the level's own optimum x_k*, for its report
            if level.m_in:
                Cx = level.C @ x
                # Algorithm 1, lines 12-21: a violated row is frozen, c x = c x*, and eliminated
                # like an equality. Without regularisation Prop. 4.1 makes c x <= c x* the same
                # set, but one without interior, which a dual active-set solver cannot start
                # from; with rho > 0 (eq. 49) x* is not the unregularised optimum, and only
                # freezing keeps the set the paper keeps.
                frozen = Cx - level.d > FROZEN * np.maximum(1.0, np.abs(level.d))
                if frozen.any():
                    Cf = level.C[frozen]
                    Z = Z @ split_rank(Cf @ Z, float(np.linalg.norm(Cf)))[1]
                    kept = ~frozen
                    C, bound = level.C[kept], np.maximum(level.d, Cx)[kept]
                else:
                    # the slack x* implies, not the solver's w: an interior-point w is only
                    # accurate to the square root of its tolerance, and would loosen S_k+1
                    C, bound = level.C, np.maximum(level.d, Cx)
                if prior.g.size:
                    prior = _Prior.of(np.vstack([prior.G, C]), np.concatenate([prior.g, bound]),
                                      np.concatenate([prior.norm, row_norms(C)]))
                else:  # the first level with inequalities (vstack copies the level's read-only C)
                    prior = _Prior.of(np.array(C), bound, row_norms(C))
        min_norm_time = 0.0
        if self.min_norm:
            out, x, *_ = self._solve_level(backend, len(levels), "min-norm", x, Z, prior, None)
            min_norm_time = out.build_time + out.solve_time
        return self._solution(levels, backend, x, [(x_k, out) for out, x_k in outcomes], min_norm_time)

    def _solution(self, levels, backend, x, outcomes, min_norm_time: float) -> Solution:
        # the reports read x when asked, later: a read-only copy, shared with Solution.x
        x_kept = x.copy()
        x_kept.setflags(write=False)
        reports = [self._report(level, out, x_kept if x_k is x else x_k, x_kept)
                   for level, (x_k, out) in zip(levels, outcomes)]
        return Solution(x=x_kept, levels=tuple(reports), backend=backend.name, solver=backend.solver,
                        min_norm_time=min_norm_time)

    def _solve_level(self, backend, key: int, name: str, x_last, Z, prior: _Prior, level: Level | None):
        """One level: (outcome, x_k*, Z and the prior rows for the levels below).

        The cascade's policy, the same for every backend: the primary solver first; if it
        fails, the prior set's implicit equalities are found and eliminated
        (``implicit_equalities_eliminated``: the degenerate sets a dual active-set solver
        cannot start from) and the primary solver tries again (the search costs a rank test
        and a small LP, about 1 ms, so it runs only there). Then the cascade's own primal
        active-set method (``active_set``: it starts inside the set, so it cannot call a level
        infeasible) and the backend's fallbacks in turn. Every answer after the primary's must
        pass the level's optimality conditions inside the set handed down
        (``certificate.certify``); one that fails is that solver's failure, and the next one is
        tried. ``fallback=None`` (no fallback) stops after the primary's two tries.
        """
        t0 = time.perf_counter()
        qp, x0, Z_next, reduce_time = self._reduced(x_last, Z, prior, level)
        if qp is None:
            return self._nothing_left(level, x0, t0), x0, Z_next, prior
        out, first, _ = self._primary(backend, key, name, qp)
        if out is not None:
            return _timed(out, reduce_time), _moved(x0, Z, out.z), Z_next, prior
        tried = [first.status]
        Z2, *rows = implicit_equalities_eliminated(x_last, Z, prior.G, prior.g, prior.norm)
        if Z2.shape[1] < Z.shape[1]:
            log.info("level %s (%s): %s; implicit equalities eliminated (%d free directions of %d)", key, name,
                     first.status, Z2.shape[1], Z.shape[1])
            Z, prior = Z2, _Prior.of(*rows)
            qp, x0, Z_next, _ = self._reduced(x_last, Z, prior, level)
            if qp is None:
                return self._nothing_left(level, x0, t0), x0, Z_next, prior
            out, failed, raised = self._primary(backend, key, name, qp)
            if out is not None:
                return _timed(out, time.perf_counter() - t0 - out.solve_time), _moved(x0, Z, out.z), Z_next, prior
            tried.append(f"{failed.status} (implicit equalities eliminated)")
            if raised:  # the error the solver raised is the one reported, not an answer refused
                first = failed
        if not backend.fallbacks:
            raise first
        # the level's size in x, where round-off is made (certificate.certify)
        data = None if level is None else float(np.linalg.norm(level.A) * np.linalg.norm(qp.b) + np.linalg.norm(
            level.C) * np.linalg.norm(qp.d) + np.linalg.norm(qp.q))
        for candidate in (active_set.NAME, *self._fallback_calls(backend)):
            t1 = time.perf_counter()
            if candidate == active_set.NAME:
                z, w, status = active_set.solve(qp)
                if z is None:
                    tried.append(f"{active_set.NAME}: {status}")
                    continue
                out = active_set.outcome(0.0, time.perf_counter() - t1, z, w, status)
            else:
                try:
                    out = backend.solve_qp(key, name, qp, candidate, None if candidate != "fallbacks" else first.status)
                except LevelSolveError as exc:
                    tried.append(exc.status)
                    continue
            cert = certify(qp, out.z, data)
            if not cert.ok:
                tried.append(f"{out.solver}: answered, but not optimal in the set handed down ({cert.describe()})")
                continue
            log.warning("level %s (%s): %s; %s answered", key, name, "; ".join(tried), out.solver)
            out = out._replace(fallback=True, build_time=time.perf_counter() - t0 - out.solve_time)
            return out, _moved(x0, Z, out.z), Z_next, prior
        names = [backend.solver, active_set.NAME, *backend.fallbacks]
        raise LevelSolveError(key, name, "; ".join(tried), " then ".join(dict.fromkeys(names)), first.data)

    @staticmethod
    def _primary(backend, key: int, name: str, qp):
        """(outcome, None, False) when the primary solver answers inside the set handed down (to
        HELD); else (None, the LevelSolveError saying why, whether the solver raised it)."""
        try:
            out = backend.solve_qp(key, name, qp, "primary")
        except LevelSolveError as exc:
            return None, exc, True
        gap = outside(qp, out.z)
        if gap <= HELD:
            return out, None, False
        return None, LevelSolveError(key, name, f"{out.solver}: answered {gap:.2g} outside the set handed down",
                                     backend.solver), False

    @staticmethod
    def _fallback_calls(backend) -> tuple[str, ...]:
        """The backend's fallbacks one call each (protocol 2: ``solvers`` may name one solver,
        so that the cascade checks each answer), or one call for them all (protocol 1)."""
        if getattr(backend, "PROTOCOL", 1) >= 2:
            return tuple(backend.fallbacks)
        return ("fallbacks",)

    @staticmethod
    def _nothing_left(level: Level | None, x0, t0: float) -> LevelOutcome:
        """No free direction left: the level has nothing to choose."""
        d_z = level.d - level.C @ x0 if level is not None and level.m_in else np.zeros(0)
        return LevelOutcome(z=np.zeros(0), w=np.maximum(-d_z, 0.0), status="optimal", solver="none",
                            fallback=False, build_time=time.perf_counter() - t0, solve_time=0.0)

    def _reduced(self, x_last, Z, prior: _Prior, level: Level | None):
        """(level QP in z or None when no direction is left, x0, Z_next, seconds): x = x0 + Z z,
        and the basis Z the levels below keep (A_k x = A_k x* from there on, exactly);
        ``level`` None is the min-norm step.

        The inequality bounds are re-anchored at x_last, which the set contains exactly despite
        round-off, so that z = 0 is feasible.
        """
        t0 = time.perf_counter()
        n, p = Z.shape
        G = prior.G
        band = self.band
        identity = Z is _eye(n)
        if level is None:
            A = C = np.zeros((0, n))
            b = d = np.zeros(0)
            rho = 1.0
        else:
            A, b, C, d, rho = level.A, level.b, level.C, level.d, level.rho
        # levels: anchored at x_last, so that z = 0 is feasible (DAQP, started from an infeasible
        # origin with a singular Hessian, called 16 of 16 feasible Panda levels infeasible); the
        # min-norm step: at the point nearest the origin, so that the objective has no linear
        # term (an interior-point solver that drifted in a flat direction of a rho = 0 level
        # carried the drift into a min-norm term q of that size: 4e-5 off on Fig. 4b)
        if level is not None:
            x0 = x_last
            Gx = G @ x_last
            if band:
                anchored = np.maximum(prior.g, Gx)
                room = anchored - Gx + band * np.maximum(1.0, np.abs(anchored))
            else:
                room = np.maximum(prior.g - Gx, 0.0)  # = max(g, G x_last) - G x_last, bit for bit
        else:
            x0 = np.zeros(n) if identity else x_last - Z @ (Z.T @ x_last)
            anchored = np.maximum(prior.g, G @ x_last)
            room = anchored - G @ x0
            if band:
                room = room + band * np.maximum(1.0, np.abs(anchored))
        if p == 0:
            return None, x0, Z, time.perf_counter() - t0
        Az, Z_next = (A if identity else A @ Z), Z
        if A.shape[0]:
            Az, null = split_rank(Az, float(np.linalg.norm(A)))
            Z_next = null if identity else Z @ null
        Gz = G if identity else G @ Z
        # a kept row with no component left in z (e.g. a violated row frozen by an equality
        # below it) holds by construction; dropped, since 0 z <= 0 leaves an interior-point
        # solver no interior (Clarabel stopped 4e-5 off on Fig. 4b)
        if Gz.shape[0]:
            live = np.einsum("ij,ij->i", Gz, Gz) > prior.floor2
            if not live.all():
                Gz, room = np.ascontiguousarray(Gz[live]), room[live]
        q = np.zeros(p) if rho == 0.0 else (2.0 * rho * rho) * (x0 if identity else Z.T @ x0)
        d_z = d - C @ x0 if C.shape[0] else d
        qp = LevelQP(A=Az, b=b - A @ x0 if A.shape[0] else b, C=C if identity else C @ Z, d=d_z, G=Gz, g=room,
                     rho=float(rho), q=q)
        return qp, x0, Z_next, time.perf_counter() - t0

    def _report(self, level: Level, out: LevelOutcome, x_k: np.ndarray, x: np.ndarray) -> LevelReport:
        return LevelReport(level, x_k, x, self.violation_tol, out.status, out.build_time, out.solve_time,
                           out.solver, out.fallback)


def kept_rows_hold(levels: Sequence[Level], optima: Sequence[np.ndarray], x: np.ndarray, tol: float = HELD) -> bool:
    """Whether each level's optimum (and the final x) meets the inequality rows of the levels
    above it as Algorithm 1 keeps them, ``c x <= max(d, c x_j*)``, within ``tol`` relative: the
    check of an answer whose sets this cascade did not build (the compiled core's)."""
    points = [*optima[1:], x]
    for j, level in enumerate(levels):
        if not level.m_in:
            continue
        bound = np.maximum(level.d, level.C @ optima[j])
        scale = np.maximum(1.0, np.abs(bound))
        for point in points[j:]:
            if np.max((level.C @ point - bound) / scale) > tol:
                return False
    return True


def _moved(x0: np.ndarray, Z: np.ndarray, z: np.ndarray) -> np.ndarray:
    """x0 + Z z (the first level's Z is the identity, recognised as such: no product)."""
    return x0 + (z if Z is _eye(Z.shape[0]) else Z @ z)


def _timed(out: LevelOutcome, reduce_time: float) -> LevelOutcome:
    return out._replace(build_time=out.build_time + reduce_time)


def solve(levels: Sequence[Level], n: int | None = None, **kwargs) -> Solution:
    """One-shot convenience: build a :class:`HierarchicalSolver` (``kwargs``) and solve once."""
    return HierarchicalSolver(**kwargs).solve(levels, n)
