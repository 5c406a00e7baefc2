"""The cascade of Algorithm 1: one QP per level, each inside the optimal set above it."""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence

import numpy as np

from ..exceptions import InvalidStackError
from .backends import get_backend_class
from .backends.base import CascadeBackend, PriorSet
from .level import Level
from .solution import LevelReport, Solution
from .stack import StackShape, stack_shape, validate_stack

log = logging.getLogger(__name__)

DEFAULT_BACKEND = "cvxpy"


class HierarchicalSolver:
    """Solves stacks of levels by strict priority (Kanoun et al. 2011, eq. 39-41, 49-50).

    The optimal set of level k is propagated exactly as Propositions 4.1/4.2 state, in
    the fixed-structure form ``A_k x = A_k x*``, ``C_k x <= d_k + w*`` (violated rows
    thus keep ``c x <= c x*``, which with the level's optimality is ``c x = c x*``).
    Before each level the right-hand sides are re-anchored at the last optimum x*, so
    that the prior set contains x* exactly and solver round-off cannot make it empty.

    One backend instance is compiled per stack shape and reused, so calling
    :meth:`solve` every control step with new numbers only re-solves.

    Args:
        backend: ``"cvxpy"`` (DPP problems) or ``"direct"`` (QP data to the solver's API).
        solver: QP solver name for that backend; the backend's default when omitted.
        min_norm: Finish with the minimal-norm point of the last optimal set.
        violation_tol: Rows with ``c x - d`` above this at the final x are reported violated.
        band: Relative half-width of the band around propagated right-hand sides
            (a band tolerates round-off in dependent rows); None takes the backend's measured default.
        options: Backend options (see each backend).
    """

    def __init__(self, backend: str = DEFAULT_BACKEND, solver: str | None = None,
                 min_norm: bool = True, violation_tol: float = 1e-7, band: float | None = None,
                 **options):
        self.backend_name = backend
        self._backend_class = get_backend_class(backend)
        self.solver_name = solver
        self.min_norm = bool(min_norm)
        self.violation_tol = float(violation_tol)
        if band is not None:
            if isinstance(band, bool) or not isinstance(band, (int, float)) or not band >= 0:
                raise InvalidStackError(f"band={band!r} must be a number >= 0")
            options["band"] = float(band)
        self.options = options
        self._compiled: dict[StackShape, CascadeBackend] = {}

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

    def solve(self, levels: Sequence[Level], n: int | None = None) -> Solution:
        """Solve a stack of levels (highest priority first).

        Raises:
            InvalidStackError: for an empty or inconsistent stack.
            LevelSolveError: when a level QP cannot be solved.
        """
        levels = validate_stack(levels, n)
        backend = self.backend_for(stack_shape(levels))
        band = backend.band
        n = levels[0].n
        x = np.zeros(n)
        E, G, g = np.zeros((0, n)), np.zeros((0, n)), np.zeros(0)
        outcomes = []
        for k, level in enumerate(levels):
            out = backend.solve_level(k, level, self._prior(E, G, g, x, band))
            outcomes.append(out)
            x = out.x
            E = np.vstack([E, level.A])
            G = np.vstack([G, level.C])
            # the slack x* implies, not the solver's w: an interior-point w is only accurate
            # to the square root of its tolerance, and would loosen S_k+1 by as much
            g = np.concatenate([g, np.maximum(level.d, level.C @ x)])
        min_norm_time = 0.0
        if self.min_norm:
            out = backend.solve_min_norm(self._prior(E, G, g, x, band))
            x = out.x
            min_norm_time = out.build_time + out.solve_time
        reports = [self._report(level, out, x) for level, out in zip(levels, outcomes)]
        return Solution(x=x, levels=reports, backend=backend.name, solver=backend.solver,
                        min_norm_time=min_norm_time)

    @staticmethod
    def _prior(E, G, g, x, band) -> PriorSet:
        """S_k anchored at the last optimum x*, so that x* lies in it despite round-off."""
        e = E @ x
        g = np.maximum(g, G @ x)
        return PriorSet(E=E, e=e, e_tol=band * np.maximum(1.0, np.abs(e)), G=G,
                        g=g + band * np.maximum(1.0, np.abs(g)))

    def _report(self, level: Level, out, x: np.ndarray) -> LevelReport:
        r_opt = level.A @ out.x - level.b
        w_opt = np.maximum(0.0, level.C @ out.x - level.d)
        excess = level.C @ x - level.d
        tol = self.violation_tol * np.maximum(1.0, np.abs(level.d))
        violated = np.flatnonzero(excess > tol)
        satisfied = np.flatnonzero(excess <= tol)
        return LevelReport(
            name=level.name,
            value=float(r_opt @ r_opt + w_opt @ w_opt),
            equality_residual=level.A @ x - level.b,
            slack=w_opt,
            satisfied=satisfied,
            violated=violated,
            status=out.status,
            build_time=out.build_time,
            solve_time=out.solve_time,
        )


def solve(levels: Sequence[Level], **kwargs) -> Solution:
    """One-shot convenience: build a :class:`HierarchicalSolver` and solve once."""
    return HierarchicalSolver(**kwargs).solve(levels)
