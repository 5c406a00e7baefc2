"""The design's formulation: every level a DPP-parametrised cvxpy problem.

Each level QP is compiled once per stack shape; every control step only writes new
numbers into its parameters and calls ``Problem.solve``, which reuses the compiled
problem (and the solver's warm start where cvxpy passes it on).
"""

from __future__ import annotations

import logging
import time

import cvxpy as cp
import numpy as np

from ..._c_output import c_output_silenced
from ...exceptions import LevelSolveError, SolverNotAvailableError
from ..level import Level
from .base import CascadeBackend, LevelOutcome, PriorSet

log = logging.getLogger(__name__)

#: cvxpy QP solvers and settings chosen so that a cascade respects its hierarchy to 1e-6
#: relative on the test stacks (see README, "Choice of solver"). Users may override any key.
SOLVER_SETTINGS: dict[str, dict] = {
    "CLARABEL": {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12},
    "OSQP": {
        "eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True, "max_iter": 200000,
        "warm_start": True, "eps_prim_inf": 1e-12, "eps_dual_inf": 1e-12,
    },
    "PROXQP": {"eps_abs": 1e-10, "eps_rel": 0.0, "backend": "dense"},
    # eps_prox > 0 regularises the singular Hessians of rho = 0 levels and eta_prox iterates
    # the proximal point to convergence; each value measured (README, "Choice of solver")
    "DAQP": {"primal_tol": 1e-7, "eps_prox": 1e-4, "eta_prox": 1e-12},
    "SCS": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200000},
    "HIGHS": {},
}
#: Measured (README, "Choice of solver"): DAQP, an active-set solver, takes 0.05-0.3 ms per
#: level QP where Clarabel's interior point takes 2-4 ms, and with these settings it is as
#: accurate on the test stacks (2e-8); Clarabel, then OSQP, take over when it fails.
DEFAULT_SOLVER = "DAQP"
#: Tried in order when a solver fails, unless the user names the fallbacks.
DEFAULT_FALLBACKS = {"DAQP": ("CLARABEL", "OSQP"), "CLARABEL": ("OSQP",)}
_ACCEPTED = {cp.OPTIMAL: "optimal", cp.OPTIMAL_INACCURATE: "optimal_inaccurate"}


def _qp_solvers() -> list[str]:
    return [s for s in cp.installed_solvers() if s in SOLVER_SETTINGS]


class _LevelProblem:
    """One compiled level QP: parameters for the prior set and for the level's rows."""

    def __init__(self, n: int, m_prior_eq: int, m_prior_in: int, m_eq: int, m_in: int,
                 banded: bool, objective: str):
        self.x = cp.Variable(n, name="x")
        self.params: dict[str, cp.Parameter] = {}
        self.banded = banded
        cons = []
        if banded:
            # the whole prior set as one block of rows S x <= s (E, -E, G): one constraint
            # and one parameter instead of three
            m = 2 * m_prior_eq + m_prior_in
            if m:
                cons.append(self._param("S", (m, n)) @ self.x <= self._param("s", m))
        else:
            if m_prior_eq:
                cons.append(self._param("E", (m_prior_eq, n)) @ self.x == self._param("e", m_prior_eq))
            if m_prior_in:
                cons.append(self._param("G", (m_prior_in, n)) @ self.x <= self._param("g", m_prior_in))
        if objective == "min_norm":
            self.w = None
            cost = cp.sum_squares(self.x)
        else:
            # rho^2 ||x||^2 rather than ||rho x||^2: the Hessian then sits on x itself instead
            # of on n auxiliary variables tied to x by n more equality rows
            terms = [self._param("rho2", (), nonneg=True) * cp.sum_squares(self.x)]
            if m_eq:
                terms.append(cp.sum_squares(self._param("A", (m_eq, n)) @ self.x - self._param("b", m_eq)))
            if m_in:
                self.w = cp.Variable(m_in, name="w", nonneg=True)
                cons.append(self._param("C", (m_in, n)) @ self.x - self.w <= self._param("d", m_in))
                terms.append(cp.sum_squares(self.w))
            else:
                self.w = None
            cost = cp.sum(terms) if len(terms) > 1 else terms[0]
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        if not self.problem.is_dcp(dpp=True):  # pragma: no cover - a formulation bug
            raise AssertionError("level problem is not DPP")

    def _param(self, name, shape, **kw) -> cp.Parameter:
        p = cp.Parameter(shape, name=name, **kw)
        self.params[name] = p
        return p

    def assign_prior(self, prior) -> None:
        if self.banded:
            self.assign(S=np.vstack([prior.E, -prior.E, prior.G]),
                        s=np.concatenate([prior.e + prior.e_tol, prior.e_tol - prior.e, prior.g]))
        else:
            self.assign(E=prior.E, e=prior.e, G=prior.G, g=prior.g)

    def assign(self, **values) -> None:
        # project_and_assign skips cvxpy's per-value checks (about 50 us a parameter): shapes
        # and finiteness were checked once, when the stack was validated
        for name, value in values.items():
            p = self.params.get(name)
            if p is not None:
                p.project_and_assign(np.asarray(value, dtype=float).reshape(p.shape))


class CvxpyBackend(CascadeBackend):
    """Level QPs formulated with cvxpy, compiled once per shape (DPP).

    Options:
        band: Relative band on propagated right-hand sides (default 0: exact equalities);
            with a band, the prior set is compiled as one block of inequality rows.
        fallback: cvxpy solver name, or list of names, tried in order when the solver fails
            (default: CLARABEL then OSQP behind DAQP, OSQP behind CLARABEL, else none);
            None disables it.
        accept_inaccurate: Accept cvxpy's ``optimal_inaccurate`` (logged) instead of raising.
        solver_settings: Keyword arguments passed to the solver, over its defaults (not to
            the fallbacks).
    """

    name = "cvxpy"

    def __init__(self, shape, min_norm, solver, options):
        super().__init__(shape, min_norm, solver, options)
        self._solver = (solver or DEFAULT_SOLVER).upper()
        installed = _qp_solvers()
        if self._solver not in installed:
            raise SolverNotAvailableError(
                f"cvxpy QP solver {self._solver!r} is not installed; installed: {', '.join(installed)}"
            )
        fallback = options.get("fallback", DEFAULT_FALLBACKS.get(self._solver, ()))
        if fallback is None:
            fallback = ()
        elif isinstance(fallback, str):
            fallback = (fallback,)
        self.fallbacks = tuple(name.upper() for name in fallback if name.upper() != self._solver)
        for name in self.fallbacks:
            if name not in installed:
                raise SolverNotAvailableError(
                    f"fallback solver {name!r} is not installed; installed: {', '.join(installed)}"
                )
        self.accept_inaccurate = bool(options.get("accept_inaccurate", True))
        banded = self.band > 0
        n, sizes = shape
        self._problems: list[_LevelProblem] = []
        m_peq = m_pin = 0
        for m_eq, m_in in sizes:
            self._problems.append(_LevelProblem(n, m_peq, m_pin, m_eq, m_in, banded, "level"))
            m_peq += m_eq
            m_pin += m_in
        self._min_norm = _LevelProblem(n, m_peq, m_pin, 0, 0, banded, "min_norm") if min_norm else None
        # the user's settings are for the named solver; fallbacks keep their measured ones
        self._settings = {name: dict(SOLVER_SETTINGS.get(name, {})) for name in self.fallbacks}
        self._settings[self._solver] = {**SOLVER_SETTINGS.get(self._solver, {}),
                                        **options.get("solver_settings", {})}

    @property
    def solver(self) -> str:
        return self._solver

    def solve_level(self, k: int, level: Level, prior: PriorSet) -> LevelOutcome:
        t0 = time.perf_counter()
        prob = self._problems[k]
        prob.assign_prior(prior)
        prob.assign(A=level.A, b=level.b, C=level.C, d=level.d, rho2=level.rho**2)
        return self._solve(prob, k, level.name, t0)

    def solve_min_norm(self, prior: PriorSet) -> LevelOutcome:
        t0 = time.perf_counter()
        self._min_norm.assign_prior(prior)
        return self._solve(self._min_norm, len(self._problems), "min-norm", t0)

    def _solve(self, prob: _LevelProblem, k: int, name: str, t0: float) -> LevelOutcome:
        t1 = time.perf_counter()
        tried: list[str] = []
        for solver in (self._solver, *self.fallbacks):
            try:
                with c_output_silenced():  # HiGHS prints its banner from C, onto machine output
                    prob.problem.solve(solver=solver, **self._settings[solver])
                status = prob.problem.status
            except cp.error.SolverError as exc:
                status = f"solver_error: {exc}"
            except (TypeError, ValueError, ArithmeticError) as exc:
                # a solver interface broken by a version mismatch (measured: cvxpy 1.9 passes
                # ``ub`` to proxsuite 0.8's update()); reported like any failure, never leaked
                status = f"solver_error: {type(exc).__name__}: {str(exc).splitlines()[0]}"
            if status == cp.OPTIMAL or (status == cp.OPTIMAL_INACCURATE and self.accept_inaccurate):
                if tried:
                    log.warning("level %d (%s): %s failed (%s), fallback %s succeeded", k, name,
                                self._solver, "; ".join(tried), solver)
                break
            tried.append(f"{solver}: {status}")
        t2 = time.perf_counter()
        if status not in _ACCEPTED or (status == cp.OPTIMAL_INACCURATE and not self.accept_inaccurate):
            data = {key: np.array(p.value) for key, p in prob.params.items()}
            # with fallbacks, the status names every solver tried and what each said
            raise LevelSolveError(k, name, "; ".join(tried) if self.fallbacks else str(status),
                                  self._solver, data)
        if status == cp.OPTIMAL_INACCURATE:
            log.warning("level %d (%s): %s says optimal_inaccurate", k, name, solver)
        x = np.array(prob.x.value, dtype=float)
        w = np.maximum(np.array(prob.w.value, dtype=float), 0.0) if prob.w is not None else np.zeros(0)
        return LevelOutcome(x=x, w=w, status=_ACCEPTED[status], build_time=t1 - t0, solve_time=t2 - t1)
