"""The design's formulation: every level a DPP-parametrised cvxpy problem.

Each level QP (``base.LevelQP``, in the reduced coordinates z of the cascade) is compiled once
per level and size; every control step only writes new numbers into its parameters and calls
``Problem.solve``, which reuses the compiled problem. The solvers and their settings come from
the shared policy (``hqp.policy``); any other installed cvxpy QP solver can be named.
"""

from __future__ import annotations

import logging
import time

import cvxpy as cp
import numpy as np

from ..._c_output import c_output_silenced
from ...exceptions import LevelSolveError, SolverNotAvailableError
from .. import policy
from .base import CascadeBackend, LevelOutcome, LevelQP

log = logging.getLogger(__name__)

#: settings of cvxpy solvers beyond the shared policy's three
OTHER_SETTINGS: dict[str, dict] = {
    "PROXQP": {"eps_abs": 1e-10, "eps_rel": 0.0, "backend": "dense"},
    "SCS": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200000},
    "HIGHS": {},
}
#: cvxpy hands DAQP the canonical form, where sum_squares(A z - b) becomes auxiliary variables
#: and the Hessian on z is zero for rho = 0: eps_prox > 0 regularises that (1e-5, cvxpy's own,
#: failed on 2 test stacks; 1e-4 on none)
FORMULATION_SETTINGS = {"daqp": {"eps_prox": 1e-4}, "osqp": {"warm_start": True}}
_ACCEPTED = {cp.OPTIMAL: "optimal", cp.OPTIMAL_INACCURATE: "optimal_inaccurate"}
INTERIOR_POINT = ("CLARABEL", "SCS")
INTERIOR_POINT_RHO2 = 1e-12  # on the 200 test stacks, Clarabel: 2e-5 worst without it, 7.5e-9 with it


def _qp_solvers() -> list[str]:
    known = {s.upper() for s in policy.SETTINGS} | set(OTHER_SETTINGS)
    return [s for s in cp.installed_solvers() if s in known]


class _LevelProblem:
    """One compiled level QP in z: parameters for the prior rows and for the level's rows."""

    def __init__(self, p: int, m_eq: int, m_in: int, m_prior: int):
        self.z = cp.Variable(p, name="z")
        self.params: dict[str, cp.Parameter] = {}
        cons = []
        if m_prior:
            cons.append(self._param("G", (m_prior, p)) @ self.z <= self._param("g", m_prior))
        # rho^2 ||z||^2 rather than ||rho z||^2: the Hessian then sits on z itself instead of
        # on p auxiliary variables tied to z by p more rows
        terms = [self._param("rho2", (), nonneg=True) * cp.sum_squares(self.z), self._param("q", p) @ self.z]
        if m_eq:
            terms.append(cp.sum_squares(self._param("A", (m_eq, p)) @ self.z - self._param("b", m_eq)))
        self.w = None
        if m_in:
            self.w = cp.Variable(m_in, name="w", nonneg=True)
            cons.append(self._param("C", (m_in, p)) @ self.z - self.w <= self._param("d", m_in))
            terms.append(cp.sum_squares(self.w))
        self.problem = cp.Problem(cp.Minimize(cp.sum(terms)), cons)
        if not self.problem.is_dcp(dpp=True):  # pragma: no cover - a formulation bug
            raise AssertionError("level problem is not DPP")

    def _param(self, name, shape, **kw) -> cp.Parameter:
        p = cp.Parameter(shape, name=name, **kw)
        self.params[name] = p
        return p

    def assign(self, qp: LevelQP) -> None:
        # project_and_assign skips cvxpy's per-value checks (about 50 us a parameter): shapes
        # and finiteness were checked once, when the stack was validated
        values = {"A": qp.A, "b": qp.b, "C": qp.C, "d": qp.d, "G": qp.G, "g": qp.g, "q": qp.q, "rho2": qp.rho**2}
        for name, p in self.params.items():
            p.project_and_assign(np.asarray(values[name], dtype=float).reshape(p.shape))


class CvxpyBackend(CascadeBackend):
    """Level QPs formulated with cvxpy, compiled once per level and size (DPP).

    Options:
        fallback: Solver name, or list of names, tried in order when the solver fails
            (default: the shared policy's, ``hqp.policy.DEFAULT_FALLBACKS``); None: none.
        accept_inaccurate: Accept cvxpy's ``optimal_inaccurate`` (logged) instead of raising.
        solver_settings: Keyword arguments passed to the primary solver, over the policy's.
        band: Relative widening of the propagated inequality bounds (default 0).
    """

    name = "cvxpy"

    def __init__(self, shape, min_norm, solver, options):
        super().__init__(shape, min_norm, solver, options)
        self._solver = (solver or policy.DEFAULT_SOLVER).upper()
        installed = _qp_solvers()
        if self._solver not in installed:
            raise SolverNotAvailableError(
                f"cvxpy QP solver {self._solver!r} is not installed; installed: {', '.join(installed)}"
            )
        primary = self._solver.lower()
        chain = policy.fallbacks(primary, options.get("fallback", "default"), {s.lower() for s in installed})
        self.fallbacks = tuple(name.upper() for name in chain)
        self.accept_inaccurate = bool(options.get("accept_inaccurate", True))
        user = options.get("solver_settings", {})
        self._settings = {name: policy.settings_for(name.lower(), primary, user, OTHER_SETTINGS.get(name),
                                                    FORMULATION_SETTINGS.get(name.lower()))
                          for name in (self._solver, *self.fallbacks)}
        self._problems: dict[tuple, _LevelProblem] = {}

    def reset(self) -> None:
        # cvxpy keeps a solver's previous answer (OSQP warm start) next to the compiled map
        for prob in self._problems.values():
            prob.problem._solver_cache.clear()

    @property
    def solver(self) -> str:
        return self._solver

    def problem(self, key: int, qp: LevelQP) -> _LevelProblem:
        """The compiled problem of a level at these sizes (compiled on first use)."""
        index = (key, *qp.dims)
        prob = self._problems.get(index)
        if prob is None:
            prob = self._problems[index] = _LevelProblem(*qp.dims)
        return prob

    def solve_qp(self, key: int, name: str, qp: LevelQP, solvers: str = "all",
                 failed: str | None = None) -> LevelOutcome:
        t0 = time.perf_counter()
        prob = self.problem(key, qp)
        prob.assign(qp)
        t1 = time.perf_counter()
        tried: list[str] = [f"{self._solver}: {failed}"] if failed else []
        chain = ((self._solver,) if solvers == "primary" else self.fallbacks if solvers == "fallbacks"
                 else (self._solver, *self.fallbacks))
        status = failed
        for solver in chain:
            if "rho2" in prob.params:
                # an interior-point solver drifts along the flat directions of a rho = 0 level
                # (its optimal face may be unbounded): a regulariser far below every tolerance
                # keeps it at the face's least-norm point (the exact value moves by <= 1e-12 |z|^2)
                prob.params["rho2"].project_and_assign(max(qp.rho**2, INTERIOR_POINT_RHO2)
                                                        if solver in INTERIOR_POINT else qp.rho**2)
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
                    log.warning("level %d (%s): %s failed (%s), fallback %s succeeded", key, name,
                                self._solver, "; ".join(tried), solver)
                break
            tried.append(f"{solver}: {status}")
        t2 = time.perf_counter()
        if status not in _ACCEPTED or (status == cp.OPTIMAL_INACCURATE and not self.accept_inaccurate):
            data = {key_: np.array(p.value) for key_, p in prob.params.items()}
            # the status names every solver tried and what each said
            names = (self._solver, *(s for s in chain if s != self._solver))
            raise LevelSolveError(key, name, "; ".join(tried), " then ".join(names), data)
        if status == cp.OPTIMAL_INACCURATE:
            log.warning("level %d (%s): %s says optimal_inaccurate", key, name, solver)
        z = np.array(prob.z.value, dtype=float)
        w = np.maximum(np.array(prob.w.value, dtype=float), 0.0) if prob.w is not None else np.zeros(0)
        return LevelOutcome(z=z, w=w, status=_ACCEPTED[status], solver=solver, fallback=solver != self._solver,
                            build_time=t1 - t0, solve_time=t2 - t1)
