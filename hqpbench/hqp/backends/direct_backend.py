"""The fast backend: the same level QPs as the cvxpy backend, handed straight to a solver.

A level QP in reduced coordinates (``base.LevelQP``) is assembled as dense matrices. With
DAQP, the level's inequality rows are given as soft constraints (``C z <= d + s``, cost
``s^2 / 2``, DAQP's ``sense`` bit 8 with unit weights): exactly the slack term of eq. (49)-(50)
with p variables instead of p + m_in. Otherwise, and when DAQP fails, the explicit slack QP
over ``y = (w, z)``::

    minimise   1/2 y' H y + f' y,   H = diag(I, A'A + rho^2 I),  f = (0, -A'b)
    subject to w >= 0,  G z <= g,  C z - w <= d

(eq. 49-50 divided by two) goes to the solvers of the shared policy (``hqp.policy``), each
through its own Python API, warm-started from the previous control step where it can.
"""

from __future__ import annotations

import functools
import importlib
import logging
import time
from typing import Any

import numpy as np

from ..._c_output import c_output_silenced
from ...exceptions import LevelSolveError, SolverNotAvailableError
from .. import policy
from . import daqp_model
from .base import CascadeBackend, LevelOutcome, LevelQP

log = logging.getLogger(__name__)

_INF = 1e30  # DAQP's own infinity
INTERIOR_POINT_RHO2 = 1e-12  # see cvxpy_backend.INTERIOR_POINT_RHO2


@functools.lru_cache(maxsize=256)
def _scaled_eye(p: int, scale: float) -> np.ndarray:
    """scale I_p, read-only, cached: rho^2 I is added to every level's Hessian."""
    eye = scale * np.eye(p)
    eye.setflags(write=False)
    return eye


class _QP:
    """Dense QP data ``min 1/2 y'Hy + f'y, lo <= M y <= hi`` (first m_box entries of lo/hi bound y)."""

    __slots__ = ("H", "f", "M", "lo", "hi", "m_box")

    def __init__(self, H, f, M, lo, hi, m_box):
        self.H, self.f, self.M, self.lo, self.hi, self.m_box = H, f, M, lo, hi, m_box

    def inequality_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, r) with every constraint as ``R y <= r`` (bounds and two-sided rows split)."""
        n = self.H.shape[0]
        box = np.eye(self.m_box, n)
        full = np.vstack([box, self.M])
        rows, rhs = [], []
        finite_hi, finite_lo = self.hi < _INF / 2, self.lo > -_INF / 2
        rows.append(full[finite_hi])
        rhs.append(self.hi[finite_hi])
        rows.append(-full[finite_lo])
        rhs.append(-self.lo[finite_lo])
        return np.vstack(rows), np.concatenate(rhs)


class _Daqp:
    name = "daqp"
    interior_point = False

    def __init__(self, settings):
        self.daqp = importlib.import_module("daqp")
        self.settings = settings
        self.models: dict[int, tuple] = {}  # key: (daqp.Model, shape), the soft-row QPs
        self.plain: dict[int, tuple] = {}  # the same for the QPs without soft rows

    def _solve_model(self, store: dict, key, qp: _QP, m_soft: int, warm: bool):
        """One daqp.Model per level, kept while the level's shape stays: each step only updates
        the numbers, and DAQP starts from the last working set (``daqp_model``; the arrays are
        all built fresh for this call, so nothing is copied)."""
        shape = (qp.M.shape, qp.lo.shape[0])
        entry = store.get(key) if warm else None
        kept = entry[0] if entry is not None and entry[1] == shape else None
        model, y, flag = daqp_model.warm_or_fresh(kept, qp.H, qp.f, qp.M, qp.hi, qp.lo,
                                                  functools.partial(self._fresh, qp, m_soft), _SOLVED[bool(m_soft)])
        if model is None:
            store.pop(key, None)
            return None, _DAQP_STATUS.get(flag, f"exitflag {flag}")
        if warm and model is not kept:
            store[key] = (model, shape)
        return y, "optimal"

    def _fresh(self, qp: _QP, m_soft: int):
        sense = np.zeros(qp.lo.shape[0], dtype=np.intc)  # DAQP keeps its working set here
        if m_soft:
            sense[sense.shape[0] - m_soft:] = 8  # DAQP_SOFT
        model, flag = daqp_model.new_model(self.daqp, qp.H, qp.f, qp.M, qp.hi, qp.lo, sense, self.settings)
        if model is not None and m_soft:
            ones = np.ones(sense.shape[0])
            model.soft_weights(rho_l=ones, rho_u=ones, w_l=np.zeros_like(ones), w_u=np.zeros_like(ones))
        return model, flag

    def solve(self, key, qp: _QP, warm: bool):
        return self._solve_model(self.plain, key, qp, 0, warm)

    def solve_soft(self, key, qp: _QP, m_soft: int, warm: bool):
        """The last m_soft rows of qp soft, cost s^2 / 2 each."""
        return self._solve_model(self.models, key, qp, m_soft, warm)


#: the exit flags that are an answer, without and with soft rows (2: optimal, soft rows violated)
_SOLVED = {False: lambda flag: flag == 1, True: lambda flag: flag in (1, 2)}
_DAQP_STATUS = {-1: "infeasible", -2: "cycling", -3: "unbounded", -4: "iteration_limit",
                -5: "nonconvex", -6: "initial_active_set_infeasible", daqp_model.NON_FINITE: "non-finite x"}


class _Osqp:
    name = "osqp"
    interior_point = False  # ADMM: converges to some optimal point, no drift to infinity

    def __init__(self, settings):
        self.osqp = importlib.import_module("osqp")
        self.sparse = importlib.import_module("scipy.sparse")
        self.settings = {"verbose": False, **settings}
        self.cache: dict[int, tuple] = {}  # level key -> (OSQP solver, constraint shape)

    def _csc(self, dense, upper=False):
        # A full pattern, so that updates with new numbers keep OSQP's factorisation structure.
        pattern = np.triu(np.ones_like(dense)) if upper else np.ones_like(dense)
        rows, cols = np.nonzero(pattern.T)
        return self.sparse.csc_matrix((dense[cols, rows], (cols, rows)), shape=dense.shape)

    def solve(self, key, qp: _QP, warm: bool):
        M = np.vstack([np.eye(qp.m_box, qp.H.shape[0]), qp.M])
        P, Ac = self._csc(qp.H, upper=True), self._csc(M)
        solver = self.cache.get(key) if warm else None
        if solver is None or solver[1] != M.shape:
            solver = (self.osqp.OSQP(), M.shape)
            solver[0].setup(P, qp.f, Ac, qp.lo, qp.hi, **self.settings)
            if warm:
                self.cache[key] = solver
        else:
            solver[0].update(q=qp.f, l=qp.lo, u=qp.hi, Px=P.data, Ax=Ac.data)
        with c_output_silenced():  # "Polishing not needed", printed from C
            res = solver[0].solve()
        status = res.info.status
        if status == "solved":
            return np.asarray(res.x, dtype=float), "optimal"
        if status == "solved inaccurate":
            return np.asarray(res.x, dtype=float), "optimal_inaccurate"
        self.cache.pop(key, None)
        return None, status


class _Clarabel:
    name = "clarabel"
    interior_point = True

    def __init__(self, settings):
        self.clarabel = importlib.import_module("clarabel")
        self.sparse = importlib.import_module("scipy.sparse")
        self.settings = {"verbose": False, **settings}

    def solve(self, key, qp: _QP, warm: bool):
        R, r = qp.inequality_rows()
        settings = self.clarabel.DefaultSettings()
        for name, value in self.settings.items():
            setattr(settings, name, value)
        P = self.sparse.csc_matrix(np.triu(qp.H))
        solver = self.clarabel.DefaultSolver(P, qp.f, self.sparse.csc_matrix(R), r,
                                             [self.clarabel.NonnegativeConeT(R.shape[0])], settings)
        res = solver.solve()
        status = str(res.status)
        if status == "Solved":
            return np.asarray(res.x, dtype=float), "optimal"
        if status == "AlmostSolved":
            return np.asarray(res.x, dtype=float), "optimal_inaccurate"
        return None, status


_SOLVERS: dict[str, Any] = {"daqp": _Daqp, "clarabel": _Clarabel, "osqp": _Osqp}  # same methods, no common base


def _chosen(chain: list, solvers: str) -> list:
    """The solvers a call runs: "primary", "fallbacks", "all", or one fallback by name (protocol 2)."""
    if solvers == "primary":
        return chain[:1]
    if solvers == "fallbacks":
        return chain[1:]
    if solvers == "all":
        return chain
    return [impl for impl in chain[1:] if impl.name == solvers]


class DirectBackend(CascadeBackend):
    """Level QPs assembled by hand and solved through the solvers' own APIs.

    Options:
        warm_start: Reuse the previous step's active set or iterate (default True).
        fallback: Solver name, or list of names, tried in order when the solver fails
            (default: DAQP, Clarabel, OSQP without the primary: ``hqp.policy.DEFAULT_CHAIN``); None: none.
        soft_rows: Give DAQP the level's inequality rows as soft constraints (default True).
        solver_settings: Settings passed to the primary solver, over the policy's.
    """

    name = "direct"
    PROTOCOL = 2
    OPTIONS: tuple[str, ...] = ("warm_start", "fallback", "soft_rows", "solver_settings", "band")

    @classmethod
    def qp_solvers(cls) -> dict[str, str | None]:
        from .plugins import package_version

        return {name: package_version(name) for name in _SOLVERS}

    def __init__(self, shape, min_norm, solver, options):
        super().__init__(shape, min_norm, solver, options)
        name = (solver or policy.DEFAULT_SOLVER).lower()
        if name not in _SOLVERS:
            raise SolverNotAvailableError(
                f"{self.name} backend has no solver {name!r}; valid: {', '.join(sorted(_SOLVERS))}"
            )
        chain = policy.fallbacks(name, options.get("fallback", "default"), set(_SOLVERS))
        user = options.get("solver_settings", {})
        try:
            self._chain = [_SOLVERS[s](policy.settings_for(s, name, user)) for s in (name, *chain)]
        except ImportError as exc:
            raise SolverNotAvailableError(f"{self.name} backend: solver {name!r} is not installed ({exc})") from None
        self._impl = self._chain[0]
        self.fallbacks = tuple(chain)
        self.warm = bool(options.get("warm_start", True))
        self.soft_rows = bool(options.get("soft_rows", True)) and hasattr(self._impl, "solve_soft")

    def reset(self) -> None:
        for impl in self._chain:
            for state in ("plain", "models", "cache"):
                if hasattr(impl, state):
                    getattr(impl, state).clear()

    @property
    def solver(self) -> str:
        return self._impl.name

    def solve_qp(self, key: int, name: str, qp: LevelQP, solvers: str = "all",
                 failed: str | None = None) -> LevelOutcome:
        t0 = time.perf_counter()
        p, m = qp.A.shape[1], qp.C.shape[0]
        H_z = qp.A.T @ qp.A
        if qp.rho:
            H_z += _scaled_eye(p, qp.rho * qp.rho)
        f_z = 0.5 * qp.q - qp.A.T @ qp.b if qp.rho else -(qp.A.T @ qp.b)
        if m == 0 and qp.G.shape[0] == 0:
            # no inequality at all: a least-squares problem, solved in closed form (DAQP's
            # proximal point on a singular unconstrained Hessian is neither needed nor exact)
            t1 = time.perf_counter()
            stacked = np.vstack([qp.A, qp.rho * np.eye(p)]) if qp.rho else qp.A
            # rho^2 ||x0 + Z z||^2 = ||rho (z + q / (2 rho^2))||^2 + const
            rhs = np.concatenate([qp.b, -qp.q / (2.0 * qp.rho)]) if qp.rho else qp.b
            # the cascade removed AZ's round-off rank already: no cut-off beyond machine precision
            z = np.linalg.lstsq(stacked, rhs, rcond=None)[0] if stacked.shape[0] else np.zeros(p)
            return LevelOutcome(z=z, w=np.zeros(0), status="optimal", solver="lstsq", fallback=False,
                                build_time=t1 - t0, solve_time=time.perf_counter() - t1)
        tried = [failed] if failed else []  # failed names the solver already
        chain = _chosen(self._chain, solvers)
        if m and self.soft_rows and solvers in ("primary", "all"):
            soft = _QP(H_z, f_z, np.vstack([qp.G, qp.C]), np.full(qp.G.shape[0] + m, -_INF),
                       np.concatenate([qp.g, qp.d]), 0)
            t1 = time.perf_counter()
            z, status = self._impl.solve_soft(key, soft, m, self.warm)
            if z is not None:
                return LevelOutcome(z=z, w=np.maximum(qp.C @ z - qp.d, 0.0), status=status, solver=self.solver,
                                    fallback=False, build_time=t1 - t0, solve_time=time.perf_counter() - t1)
            tried.append(f"{self.solver} (soft rows): {status}")
            log.info("level %s (%s): DAQP with soft rows says %s; solving the explicit slack QP", key, name, status)
        qp_y = self._explicit(H_z, f_z, qp)
        qp_ip = None
        t1 = time.perf_counter()
        for impl in chain:
            if impl.interior_point and qp.rho**2 < INTERIOR_POINT_RHO2:
                # the same least-norm pull as the cvxpy backend gives interior-point solvers
                # on the flat directions of a rho = 0 level (cvxpy_backend.INTERIOR_POINT_RHO2)
                if qp_ip is None:
                    H = qp_y.H.copy()
                    H[m:, m:] += INTERIOR_POINT_RHO2 * np.eye(p)
                    qp_ip = _QP(H, qp_y.f, qp_y.M, qp_y.lo, qp_y.hi, qp_y.m_box)
                y, status = impl.solve(key, qp_ip, self.warm)
            else:
                y, status = impl.solve(key, qp_y, self.warm)
            if y is not None:
                if tried:
                    log.warning("level %s (%s): %s; %s answered", key, name, "; ".join(tried), impl.name)
                return LevelOutcome(z=y[m:], w=np.maximum(y[:m], 0.0), status=status, solver=impl.name,
                                    fallback=impl is not self._impl, build_time=t1 - t0,
                                    solve_time=time.perf_counter() - t1)
            tried.append(f"{impl.name}: {status}")
        data = {"H": qp_y.H, "f": qp_y.f, "M": qp_y.M, "lo": qp_y.lo, "hi": qp_y.hi, "m_box": qp_y.m_box}
        names = [self.solver] + [impl.name for impl in chain if impl is not self._impl]
        raise LevelSolveError(key, name, "; ".join(tried), " then ".join(dict.fromkeys(names)), data)

    @staticmethod
    def _explicit(H_z, f_z, qp: LevelQP) -> _QP:
        """The slack QP over y = (w, z): w >= 0 as bounds, then G z <= g, C z - w <= d."""
        p, m, mg = qp.A.shape[1], qp.C.shape[0], qp.G.shape[0]
        if m == 0:  # no slack: the QP in z itself (levels below the first, the min-norm step)
            return _QP(H_z, f_z, qp.G, np.full(mg, -_INF), qp.g, 0)
        H = np.zeros((m + p, m + p))
        H[:m, :m] = np.eye(m)
        H[m:, m:] = H_z
        M = np.zeros((mg + m, m + p))
        M[:mg, m:] = qp.G
        M[mg:, :m] = -np.eye(m)
        M[mg:, m:] = qp.C
        lo = np.concatenate([np.zeros(m), np.full(mg + m, -_INF)])
        hi = np.concatenate([np.full(m, _INF), qp.g, qp.d])
        return _QP(H, np.concatenate([np.zeros(m), f_z]), M, lo, hi, m)
