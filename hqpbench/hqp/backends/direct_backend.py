"""The fast backend: the same level QPs as the cvxpy backend, handed straight to a solver.

Each level QP is assembled as dense matrices over ``y = (w, x)``::

    minimise   1/2 y' H y + f' y,   H = diag(I, A'A + rho^2 I),  f = (0, -A'b)
    subject to w >= 0,  e - band <= E x <= e + band,  G x <= g,  C x - w <= d

which is eq. (49)-(50) divided by two, and handed to the solver's own Python API,
warm-started from the previous control step's active set (DAQP) or iterate (OSQP). No modelling
layer sits in between. With DAQP, a level's inequality rows are first given as soft
constraints over x alone (``C x <= d + s``, cost ``s^2 / 2``): the same QP with n variables
instead of n + m_in; the explicit form above is the fallback.
"""

from __future__ import annotations

import importlib
import logging
import time

import numpy as np

from ..._c_output import c_output_silenced
from ...exceptions import LevelSolveError, SolverNotAvailableError
from ..level import Level
from .base import CascadeBackend, LevelOutcome, PriorSet

log = logging.getLogger(__name__)

DEFAULT_SOLVER = "daqp"
_INF = 1e30  # DAQP's own infinity
ETA_PROX = 1e-12  # proximal-point convergence tolerance, for every level with rho = 0


class _QP:
    """Dense QP data ``min 1/2 y'Hy + f'y, lo <= M y <= hi`` (first m_box rows are bounds on y)."""

    __slots__ = ("H", "f", "M", "lo", "hi", "m_box", "n_var")

    def __init__(self, H, f, M, lo, hi, m_box):
        self.H, self.f, self.M, self.lo, self.hi, self.m_box = H, f, M, lo, hi, m_box
        self.n_var = H.shape[0]

    def full_rows(self) -> np.ndarray:
        """Constraint matrix with the simple bounds written as identity rows."""
        box = np.eye(self.m_box, self.n_var)
        return np.vstack([box, self.M])


class _Daqp:
    name = "daqp"

    def __init__(self, settings):
        self.daqp = importlib.import_module("daqp")
        # eps_prox < 0 (DAQP's default) regularises only when the Hessian is singular (rho = 0);
        # eta_prox then iterates the proximal point to convergence (with DAQP's default a rho = 0
        # level of equalities stopped 4e-7 short). primal_tol 1e-7 and exact equalities: no
        # failure on the test stacks, where a band of 1e-9 moved x by 3e-6 (README)
        self.settings = {"primal_tol": 1e-7, "eta_prox": ETA_PROX, **settings}
        self.dual: dict[int, np.ndarray] = {}
        self.models: dict[int, tuple] = {}

    def solve(self, key, qp: _QP, warm: bool):
        sense = np.zeros(qp.lo.shape[0], dtype=np.int32)
        kwargs = dict(self.settings)
        if warm and key in self.dual and self.dual[key].shape == qp.lo.shape:
            kwargs["dual_start"] = self.dual[key]
        y, _, flag, info = self.daqp.solve(qp.H, qp.f, qp.M, qp.hi, qp.lo, sense, **kwargs)
        if flag == 1:
            self.dual[key] = np.asarray(info["lam"], dtype=float)
            return np.asarray(y, dtype=float), "optimal"
        self.dual.pop(key, None)
        return None, _DAQP_STATUS.get(flag, f"exitflag {flag}")

    def solve_soft(self, key, qp: _QP, m_soft: int, warm: bool):
        """The last m_soft rows of qp soft, cost s^2 / 2 each; one daqp.Model per level, so that
        each step only updates the numbers and DAQP starts from the last working set."""
        H, f, M = (np.array(a, dtype=float, order="C") for a in (qp.H, qp.f, qp.M))
        hi, lo = np.array(qp.hi, dtype=float), np.array(qp.lo, dtype=float)
        model = self.models.get(key) if warm else None
        if model is None or model[1] != M.shape:
            sense = np.zeros(M.shape[0], dtype=np.intc)
            sense[M.shape[0] - m_soft:] = 8  # DAQP_SOFT
            model = (self.daqp.Model(), M.shape)
            flag, _ = model[0].setup(H, f, M, hi, lo, sense)
            if flag < 0:
                return None, _DAQP_STATUS.get(flag, f"setup exitflag {flag}")
            model[0].settings = dict(self.settings)
            ones = np.ones(M.shape[0])
            model[0].soft_weights(rho_l=ones, rho_u=ones, w_l=np.zeros_like(ones), w_u=np.zeros_like(ones))
            if warm:
                self.models[key] = model
        else:
            model[0].update(H=H, f=f, A=M, bupper=hi, blower=lo)
        y, _, flag, _ = model[0].solve()
        if flag in (1, 2):  # 2: optimal with soft rows violated
            return np.asarray(y, dtype=float), "optimal"
        self.models.pop(key, None)
        return None, _DAQP_STATUS.get(flag, f"exitflag {flag}")


_DAQP_STATUS = {-1: "infeasible", -2: "cycling", -3: "unbounded", -4: "iteration_limit",
                -5: "nonconvex", -6: "initial_active_set_infeasible"}


class _Osqp:
    name = "osqp"

    def __init__(self, settings):
        self.osqp = importlib.import_module("osqp")
        self.sparse = importlib.import_module("scipy.sparse")
        self.settings = {"eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True, "max_iter": 200000,
                         "verbose": False, "eps_prim_inf": 1e-12, "eps_dual_inf": 1e-12, **settings}
        self.cache: dict[int, object] = {}

    def _csc(self, dense, upper=False):
        # A full pattern, so that updates with new numbers keep OSQP's factorisation structure.
        pattern = np.triu(np.ones_like(dense)) if upper else np.ones_like(dense)
        rows, cols = np.nonzero(pattern.T)
        mat = self.sparse.csc_matrix((dense[cols, rows], (cols, rows)), shape=dense.shape)
        return mat

    def solve(self, key, qp: _QP, warm: bool):
        M = qp.full_rows()
        P = self._csc(qp.H, upper=True)
        Ac = self._csc(M)
        solver = self.cache.get(key) if warm else None
        if solver is None:
            solver = self.osqp.OSQP()
            solver.setup(P, qp.f, Ac, qp.lo, qp.hi, **self.settings)
            if warm:
                self.cache[key] = solver
        else:
            solver.update(q=qp.f, l=qp.lo, u=qp.hi, Px=P.data, Ax=Ac.data)
        with c_output_silenced():
            res = solver.solve()
        status = res.info.status
        if status == "solved":
            return np.asarray(res.x, dtype=float), "optimal"
        if status == "solved inaccurate":
            return np.asarray(res.x, dtype=float), "optimal_inaccurate"
        self.cache.pop(key, None)
        return None, status


_SOLVERS = {"daqp": _Daqp, "osqp": _Osqp}


class DirectBackend(CascadeBackend):
    """Level QPs assembled by hand and solved through the solver's own API.

    Options:
        warm_start: Reuse the previous step's active set or iterate (default True).
        fallback: Second solver tried when the first fails (default "osqp" behind "daqp").
        solver_settings: Settings passed to the solver, over the defaults.
    """

    name = "direct"

    def __init__(self, shape, min_norm, solver, options):
        super().__init__(shape, min_norm, solver, options)
        name = (solver or DEFAULT_SOLVER).lower()
        if name not in _SOLVERS:
            raise SolverNotAvailableError(
                f"direct backend has no solver {name!r}; valid: {', '.join(sorted(_SOLVERS))}"
            )
        fallback = options.get("fallback", "osqp" if name == DEFAULT_SOLVER else None)
        if fallback is not None and fallback not in _SOLVERS:
            raise SolverNotAvailableError(
                f"direct backend has no fallback solver {fallback!r}; valid: {', '.join(sorted(_SOLVERS))}"
            )
        try:
            self._impl = _SOLVERS[name](options.get("solver_settings", {}))
            self._fallback = _SOLVERS[fallback]({}) if fallback else None
        except ImportError as exc:
            raise SolverNotAvailableError(f"solver {name!r} is not installed ({exc})") from None
        self.warm = bool(options.get("warm_start", True))
        self.soft_rows = bool(options.get("soft_rows", True)) and hasattr(self._impl, "solve_soft")

    @property
    def solver(self) -> str:
        return self._impl.name

    def _assemble(self, prior: PriorSet, H_x, f_x, C, d) -> _QP:
        n = H_x.shape[0]
        m = C.shape[0]
        nv = m + n
        H = np.zeros((nv, nv))
        H[:m, :m] = np.eye(m)
        H[m:, m:] = H_x
        f = np.concatenate([np.zeros(m), f_x])
        blocks, lo, hi = [], [np.zeros(m)], [np.full(m, np.inf)]
        if prior.E.shape[0]:
            blocks.append(np.hstack([np.zeros((prior.E.shape[0], m)), prior.E]))
            lo.append(prior.e - prior.e_tol)
            hi.append(prior.e + prior.e_tol)
        if prior.G.shape[0]:
            blocks.append(np.hstack([np.zeros((prior.G.shape[0], m)), prior.G]))
            lo.append(np.full(prior.G.shape[0], -_INF))
            hi.append(prior.g)
        if m:
            blocks.append(np.hstack([-np.eye(m), C]))
            lo.append(np.full(m, -_INF))
            hi.append(d)
        M = np.vstack(blocks) if blocks else np.zeros((0, nv))
        return _QP(H, f, M, np.concatenate(lo), np.concatenate(hi), m)

    def solve_level(self, k: int, level: Level, prior: PriorSet) -> LevelOutcome:
        t0 = time.perf_counter()
        n = level.n
        H_x = level.A.T @ level.A + level.rho**2 * np.eye(n)
        f_x = -level.A.T @ level.b
        if level.m_in and self.soft_rows:
            outcome = self._try_soft(k, level, prior, H_x, f_x, t0)
            if outcome is not None:
                return outcome
        qp = self._assemble(prior, H_x, f_x, level.C, level.d)
        return self._run(k, level.name, qp, t0)

    def _try_soft(self, k, level, prior, H_x, f_x, t0) -> LevelOutcome | None:
        """The same slack QP with the slacks inside DAQP: n variables instead of n + m_in.

        DAQP's soft rows ``C x <= d + s``, ``s >= 0``, cost ``s^2 / (2 rho_u)`` with rho_u = 1
        and no linear weight (in the original scale) are exactly the level's ``||w||^2 / 2``.
        None (e.g. DAQP failed) falls back to the explicit slack QP and its fallback solver.
        """
        m = level.m_in
        qp = self._assemble(prior, H_x, f_x, np.zeros((0, level.n)), np.zeros(0))
        qp = _QP(qp.H, qp.f, np.vstack([qp.M, level.C]), np.concatenate([qp.lo, np.full(m, -_INF)]),
                 np.concatenate([qp.hi, level.d]), 0)
        t1 = time.perf_counter()
        y, status = self._impl.solve_soft(k, qp, m, self.warm)
        t2 = time.perf_counter()
        if y is None:
            log.info("level %d (%s): DAQP soft rows say %s; solving the explicit slack QP", k, level.name, status)
            return None
        return LevelOutcome(x=y, w=np.maximum(level.C @ y - level.d, 0.0), status=status,
                            build_time=t1 - t0, solve_time=t2 - t1)

    def solve_min_norm(self, prior: PriorSet) -> LevelOutcome:
        t0 = time.perf_counter()
        n = prior.E.shape[1]
        qp = self._assemble(prior, np.eye(n), np.zeros(n), np.zeros((0, n)), np.zeros(0))
        return self._run(len(self.shape[1]), "min-norm", qp, t0)

    def _run(self, k, name, qp: _QP, t0) -> LevelOutcome:
        t1 = time.perf_counter()
        y, status = self._impl.solve(k, qp, self.warm)
        if y is None and self._fallback is not None:
            log.warning("level %d (%s): %s says %s, trying %s", k, name, self.solver, status,
                        self._fallback.name)
            y, status = self._fallback.solve(k, qp, self.warm)
        t2 = time.perf_counter()
        if y is None:
            data = {"H": qp.H, "f": qp.f, "M": qp.M, "lo": qp.lo, "hi": qp.hi, "m_box": qp.m_box}
            raise LevelSolveError(k, name, status, self.solver, data)
        m = qp.m_box
        return LevelOutcome(x=y[m:], w=np.maximum(y[:m], 0.0), status=status,
                            build_time=t1 - t0, solve_time=t2 - t1)
