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
from . import daqp_model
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
#: failed on 2 test stacks; 1e-4 on none). A quadratic-form level with rho > 0 goes without it
#: (CvxpyBackend._settings_for)
FORMULATION_SETTINGS: dict[str, dict] = {"daqp": {"eps_prox": 1e-4}, "osqp": {"warm_start": True}}
_ACCEPTED = {cp.OPTIMAL: "optimal", cp.OPTIMAL_INACCURATE: "optimal_inaccurate"}
INTERIOR_POINT = ("CLARABEL", "SCS")
INTERIOR_POINT_RHO2 = 1e-12  # on the 200 test stacks, Clarabel: 2e-5 worst without it, 7.5e-9 with it
_DAQP_STATUS = {1: cp.OPTIMAL, 2: cp.OPTIMAL, -1: cp.INFEASIBLE, -6: cp.INFEASIBLE, -3: cp.UNBOUNDED,
                -4: cp.USER_LIMIT}  # cvxpy's DAQP interface's map; anything else is a solver error


def _qp_solvers() -> list[str]:
    known = {s.upper() for s in policy.SETTINGS} | set(OTHER_SETTINGS)
    return [s for s in cp.installed_solvers() if s in known]


class _LevelProblem:
    """One compiled level QP in z: parameters for the prior rows and for the level's rows.

    A level without inequality rows writes its cost ``rho^2 ||z||^2 + q'z + ||A z - b||^2`` as
    the quadratic form ``z' P z + f'z``, ``P = A'A + rho^2 I`` and ``f = q - 2 A'b`` (b'b
    dropped), P a PSD parameter (DPP for QP solvers since cvxpy 1.9). Written as
    ``sum_squares(A z - b)`` with a parametric A, cvxpy's canonical form gets auxiliary
    variables t = A z - b that carry all the curvature, and the Hessian on z is rho^2 I alone.
    On that form DAQP called 5 of 8,311 feasible corpus levels infeasible (KUKA posture levels,
    at every eps_prox from 1e-5 to 1e-3); with the Hessian on z, the same levels solve at every
    eps_prox. A level with inequality rows keeps ``sum_squares``. Its slack w is in the QP too,
    and the lifted Hessian diag(rho^2 I, I, I) is diagonal, which DAQP factorises for free. With
    a dense P beside w, DAQP's update of the HRP-2-sized level 1 (123 variables) took 1.5 ms.
    """

    def __init__(self, p: int, m_eq: int, m_in: int, m_prior: int):
        self.z = cp.Variable(p, name="z")
        self.params: dict[str, cp.Parameter] = {}
        cons = []
        if m_prior:
            cons.append(self._param("G", (m_prior, p)) @ self.z <= self._param("g", m_prior))
        self.w = None
        if m_in:
            # rho^2 ||z||^2 rather than ||rho z||^2: the Hessian then sits on z itself instead
            # of on p auxiliary variables tied to z by p more rows
            terms = [self._param("rho2", (), nonneg=True) * cp.sum_squares(self.z), self._param("q", p) @ self.z]
            if m_eq:
                terms.append(cp.sum_squares(self._param("A", (m_eq, p)) @ self.z - self._param("b", m_eq)))
            self.w = cp.Variable(m_in, name="w", nonneg=True)
            cons.append(self._param("C", (m_in, p)) @ self.z - self.w <= self._param("d", m_in))
            terms.append(cp.sum_squares(self.w))
        else:
            terms = [cp.quad_form(self.z, self._param("P", (p, p), PSD=True)), self._param("f", p) @ self.z]
        self.quadratic_form = self.w is None
        self.problem = cp.Problem(cp.Minimize(cp.sum(terms)), cons)

    def _param(self, name, shape, **kw) -> cp.Parameter:
        p = cp.Parameter(shape, name=name, **kw)
        self.params[name] = p
        return p

    def values(self, qp: LevelQP, rho2: float | None = None) -> dict[str, np.ndarray | float]:
        """The parameters' values for a level QP (``rho2`` in place of rho^2 if given)."""
        rho2 = qp.rho**2 if rho2 is None else rho2
        if not self.quadratic_form:
            return {"A": qp.A, "b": qp.b, "C": qp.C, "d": qp.d, "G": qp.G, "g": qp.g, "q": qp.q, "rho2": rho2}
        P = qp.A.T @ qp.A
        P.flat[:: P.shape[0] + 1] += rho2  # the diagonal (np.diag_indices_from: 40 us)
        f = qp.q - 2.0 * (qp.A.T @ qp.b) if qp.A.shape[0] else qp.q
        return {"P": P, "f": f, "G": qp.G, "g": qp.g}

    def assign(self, qp: LevelQP, rho2: float | None = None) -> None:
        # project_and_assign skips cvxpy's per-value checks (about 50 us a parameter): shapes
        # and finiteness were checked once, when the stack was validated; P's projection onto
        # the PSD cone only removes round-off (A'A + rho^2 I is PSD by construction)
        values = self.values(qp, rho2)
        for name, p in self.params.items():
            p.project_and_assign(np.asarray(values[name], dtype=float).reshape(p.shape))


class _CompiledMap:
    """cvxpy's own compiled affine map from a level's parameters to its QP data, evaluated here.

    ``Problem.solve`` on a re-solved DPP problem spends most of its time in per-call Python
    (applying parameters through scipy.sparse, building the solver's dicts): 1.3 ms a level on
    the HRP-2-sized stack, for a DAQP solve of 0.1 ms. The QP stays exactly the one cvxpy
    canonicalises; this evaluates the same tensors (``reduced_mat @ parameter vector``) into
    dense arrays laid out as cvxpy's DAQP interface lays them out, and hands them to DAQP, so
    the answer is the one ``Problem.solve`` would give (tested on every stack). DAQP runs as a
    kept ``daqp.Model``, warm-started from the level's last working set at the next step
    (0.1 ms a step less on the HRP-2-sized stack); the first solve is a cold one, as
    ``Problem.solve``'s.
    """

    def __init__(self, prob: _LevelProblem, settings: dict):
        import cvxpy.settings as cs
        import daqp

        self.daqp, self.settings = daqp, dict(settings)
        data, chain, _ = prob.problem.get_problem_data(cp.DAQP)
        pp = data[cs.PARAM_PROB]
        pp.reduced_A.cache(False)
        pp.reduced_P.cache(False)
        self.n = pp.x.size
        self.m_eq, self.m_in = pp.cone_dims.zero, pp.cone_dims.nonneg
        self.vec = np.zeros(pp.total_param_size + 1)
        self.vec[pp.param_id_to_col[-1]] = 1.0  # the constant column (cvxpy's CONSTANT_ID)
        self.slots = [(name, *self._slot(pp, chain, p)) for name, p in prob.params.items()]
        self.RP, self.RA, self.Q = (pp.reduced_P.reduced_mat.tocsr(), pp.reduced_A.reduced_mat.tocsr(),
                                    pp.q.tocsr())
        rows, cols = self._pattern(pp.reduced_P.problem_data_index, (self.n, self.n))
        self.P_at = rows * self.n + cols  # flat positions: a 1-D scatter is 3x cheaper than a 2-D one
        rows, cols = self._pattern(pp.reduced_A.problem_data_index, (self.m_eq + self.m_in, self.n + 1))
        self.A_at = rows * (self.n + 1) + cols
        # cvxpy's QpSolver.apply negates the inequality block (F x <= g from -F x + g >= 0): done
        # once here, in the map's rows, instead of a stack and a negation every call
        self.RA = self.RA.multiply(np.where(rows >= self.m_eq, -1.0, 1.0)[:, None]).tocsr()
        lower, upper = data[cs.LOWER_BOUNDS], data[cs.UPPER_BOUNDS]
        if getattr(pp, "lb_tensor", None) is not None or getattr(pp, "ub_tensor", None) is not None:
            raise NotImplementedError("parametric variable bounds")  # not in this formulation
        self.lower = np.full(self.n, -np.inf) if lower is None else np.asarray(lower, dtype=float)
        self.upper = np.full(self.n, np.inf) if upper is None else np.asarray(upper, dtype=float)
        self.no_lower = np.full(self.m_in, -np.inf)
        self.sense = np.concatenate([np.zeros(self.n), np.full(self.m_eq, 5), np.zeros(self.m_in)]).astype(np.int32)
        self.z_at = pp.var_id_to_col[prob.z.id]
        self.w_at = pp.var_id_to_col[prob.w.id] if prob.w is not None else None
        self.p, self.m_w = prob.z.size, (prob.w.size if prob.w is not None else 0)
        self.model = None  # the level's daqp.Model, once set up

    def _daqp(self, H, f, A, upper, lower) -> tuple[np.ndarray | None, int]:
        """DAQP on this data: a kept daqp.Model, updated in place and started from its last
        working set; its first solve is cold, as daqp.solve's (``daqp_model.warm_or_fresh``)."""
        self.model, x, flag = daqp_model.warm_or_fresh(
            self.model, H, f, A, upper, lower,
            lambda: daqp_model.new_model(self.daqp, H, f, A, upper, lower, self.sense.copy(), self.settings),
            lambda flag: flag in (1, 2))
        return x, flag

    @staticmethod
    def _slot(pp, chain, param) -> tuple[slice, tuple | None]:
        """(columns of the parameter vector, entries of the value they take or None for all).

        A symmetric (PSD) parameter reaches the compiled program as a reduced parameter of its
        upper triangle (cvxpy's ``CvxAttr2Constr``); the entries are checked against cvxpy's
        own lowering once, here."""
        entries, pid = None, param.id
        if pid not in pp.param_id_to_col:
            from cvxpy.reductions.cvx_attr2constr import lower_value

            reduced = [r.param_id_map[pid][0] for r in chain.reductions if pid in getattr(r, "param_id_map", {})]
            if not reduced:
                raise NotImplementedError(f"parameter {param.name()} is not in the compiled program")
            pid, n = reduced[0], param.shape[-1]
            entries = np.triu_indices(n)
            probe = np.arange(n * n, dtype=float).reshape(n, n)
            if not np.array_equal(lower_value(param, probe + probe.T), (probe + probe.T)[entries]):
                raise NotImplementedError("a lowering of symmetric parameters other than the upper triangle")
        start = pp.param_id_to_col[pid]
        return slice(start, start + pp.param_id_to_size[pid]), entries

    @staticmethod
    def _pattern(index, shape) -> tuple[np.ndarray, np.ndarray]:
        if index is None:  # cvxpy keeps no pattern for empty data (a level without rows)
            if shape[0]:
                raise NotImplementedError("compiled data without a pattern")
            return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
        indices, indptr, found = index
        if tuple(int(v) for v in found) != shape:
            raise NotImplementedError(f"compiled data of shape {tuple(found)}, expected {shape}")
        cols = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
        rows = np.asarray(indices)
        if len(set(zip(rows.tolist(), cols.tolist()))) != len(rows):  # scattering would drop a sum
            raise NotImplementedError("repeated entries in the compiled pattern")
        return rows, cols

    def solve(self, values: dict) -> tuple[np.ndarray | None, np.ndarray | None, str]:
        vec = self.vec
        for name, at, entries in self.slots:
            vec[at] = values[name][entries] if entries is not None else np.ravel(values[name], order="F")
        H = np.zeros((self.n, self.n))
        H.ravel()[self.P_at] = self.RP @ vec
        M = np.zeros((self.m_eq + self.m_in, self.n + 1))
        M.ravel()[self.A_at] = self.RA @ vec
        f = (self.Q @ vec)[: self.n]
        e = self.m_eq
        A = np.ascontiguousarray(M[:, :-1])  # A x = b rows, then F x <= g (cvxpy's QpSolver.apply)
        rhs = -M[:, -1]
        upper = np.concatenate([self.upper, rhs])
        lower = np.concatenate([self.lower, rhs[:e], self.no_lower])
        x, flag = self._daqp(H, f, A, upper, lower)
        status = _DAQP_STATUS.get(flag, cp.SOLVER_ERROR)
        if status != cp.OPTIMAL or x is None:
            return None, None, status
        z = x[self.z_at:self.z_at + self.p].copy()
        w = x[self.w_at:self.w_at + self.m_w].copy() if self.w_at is not None else np.zeros(0)
        return z, w, status


class CvxpyBackend(CascadeBackend):
    """Level QPs formulated with cvxpy, compiled once per level and size (DPP).

    Options:
        fallback: Solver name, or list of names, tried in order when the solver fails
            (default: DAQP, Clarabel, OSQP without the primary: ``hqp.policy.DEFAULT_CHAIN``); None: none.
        accept_inaccurate: Accept cvxpy's ``optimal_inaccurate`` (logged) instead of raising.
        compiled_map: Evaluate cvxpy's compiled parameter map here and call DAQP directly
            (default True when DAQP is the primary solver; False: ``Problem.solve`` every time).
        solver_settings: Keyword arguments passed to the primary solver, over the policy's.
        band: Relative widening of the propagated inequality bounds (default 0).
    """

    name = "cvxpy"
    PROTOCOL = 2
    OPTIONS = ("fallback", "accept_inaccurate", "compiled_map", "solver_settings", "band")

    @classmethod
    def qp_solvers(cls) -> dict[str, str | None]:
        """cvxpy's QP solvers hqpbench has settings for: installed ones with their package's version."""
        from .plugins import package_version

        installed = set(_qp_solvers())
        known = sorted({s.upper() for s in policy.SETTINGS} | set(OTHER_SETTINGS))
        return {s: (package_version(s.lower()) or "installed") if s in installed else None for s in known}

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
        self._user_eps_prox = "eps_prox" in user  # then kept on every level (_settings_for)
        self._settings = {name: policy.settings_for(name.lower(), primary, user, OTHER_SETTINGS.get(name),
                                                    FORMULATION_SETTINGS.get(name.lower()))
                          for name in (self._solver, *self.fallbacks)}
        self._problems: dict[tuple, _LevelProblem] = {}
        self.compiled_map = bool(options.get("compiled_map", True)) and self._solver == "DAQP"
        self._maps: dict[tuple, _CompiledMap | None] = {}

    def _map(self, key: int, qp: LevelQP, prob: _LevelProblem) -> _CompiledMap | None:
        index = (key, *qp.dims, qp.rho > 0)  # the settings depend on rho > 0 (_settings_for)
        if index not in self._maps:
            prob.assign(qp)  # get_problem_data needs values to compile with
            try:
                self._maps[index] = _CompiledMap(prob, self._settings_for(self._solver, prob, qp.rho))
            except (NotImplementedError, KeyError, AttributeError, ImportError) as exc:  # another cvxpy's internals
                log.info("cvxpy compiled map unavailable (%s); using Problem.solve", exc)
                self._maps[index] = None
        return self._maps[index]

    def _settings_for(self, solver: str, prob: _LevelProblem, rho: float) -> dict:
        """A solver's settings for a level problem. A quadratic-form level with rho > 0 has a
        positive definite Hessian A'A + rho^2 I on z, and DAQP needs no proximal term there:
        with FORMULATION_SETTINGS' eps_prox 1e-4 (for the lifted form, whose Hessian on z is
        rho^2 I), the reach optima of 8 KUKA rho = 0.001 corpus stacks were 1e-11 to 2e-10 off
        their optimality conditions; without it, 5e-14 at most (``reference.kkt_gaps``). At
        rho = 0 the proximal term stays: without it Problem.solve's DAQP failed a random stack."""
        settings = self._settings[solver]
        if prob.quadratic_form and rho > 0 and solver == "DAQP" and not self._user_eps_prox:
            settings = {k: v for k, v in settings.items() if k != "eps_prox"}
        return settings

    def reset(self) -> None:
        # cvxpy keeps a solver's previous answer (OSQP warm start) next to the compiled map,
        # and each compiled map its DAQP model (the last working set)
        for prob in self._problems.values():
            prob.problem._solver_cache.clear()
        for fast in self._maps.values():
            if fast is not None:
                fast.model = None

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
        tried: list[str] = [failed] if failed else []  # failed names the solver already
        chain = ((self._solver,) if solvers == "primary" else self.fallbacks if solvers == "fallbacks"
                 else (self._solver, *self.fallbacks) if solvers == "all"
                 else tuple(s for s in self.fallbacks if s == solvers))  # one fallback by name (protocol 2)
        status = failed
        fast = self._map(key, qp, prob) if self.compiled_map and chain and chain[0] == self._solver else None
        if fast is not None:
            values = prob.values(qp)
            t1 = time.perf_counter()
            try:
                z, w, status = fast.solve(values)
            except (TypeError, ValueError, ArithmeticError) as exc:  # as for Problem.solve below
                z, status = None, f"solver_error: {type(exc).__name__}: {str(exc).splitlines()[0]}"
            if z is not None and w is not None:
                return LevelOutcome(z=z, w=np.maximum(w, 0.0), status="optimal", solver=self._solver, fallback=False,
                                    build_time=t1 - t0, solve_time=time.perf_counter() - t1)
            tried.append(f"{self._solver}: {status}")
            chain = chain[1:]  # the same data through Problem.solve would say the same
            if not chain:
                prob.assign(qp)
                raise LevelSolveError(key, name, "; ".join(tried), self._solver,
                                      {key_: np.array(p.value) for key_, p in prob.params.items()})
        t1 = time.perf_counter()
        for solver in chain:
            # an interior-point solver drifts along the flat directions of a rho = 0 level (its
            # optimal face may be unbounded): a regulariser far below every tolerance keeps it
            # at the face's least-norm point (the exact value moves by <= 1e-12 |z|^2)
            prob.assign(qp, max(qp.rho**2, INTERIOR_POINT_RHO2) if solver in INTERIOR_POINT else None)
            try:
                with c_output_silenced():  # HiGHS prints its banner from C, onto machine output
                    prob.problem.solve(solver=solver, **self._settings_for(solver, prob, qp.rho))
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
