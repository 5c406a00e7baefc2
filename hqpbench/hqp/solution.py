"""Results of a hierarchical solve: one report per level and the final point."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..thresholds import active_rows, violated_rows


def _read_only(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


class LevelReport:
    """What one level achieved.

    The residuals are computed from the level's rows on first access, not during the solve:
    a control loop that reads only ``value`` does not pay for the rest (about 60 us a step on
    the HRP-2-sized stack).

    Attributes:
        name: The level's name.
        value: Optimal task cost ``||A x* - b||^2 + ||w*||^2`` of the level QP (rho term excluded).
        optimum: The level's optimum x* itself, shape (n,).
        equality_residual: ``A x - b`` at the final point, shape (m_eq,).
        slack: Optimal slack ``w* = max(0, C x* - d)`` at the level's optimum x*, shape (m_in,).
        satisfied: Indices of inequality rows with ``c x <= d`` (within tolerance) at the final point.
        violated: Indices of inequality rows with ``c x - d > tol max(1, |d|)`` at the final
            point, tol the solver's ``violation_tol`` (1e-7 by default): the one threshold for
            "violated" in reports, run folders and the viewer.
        active: Indices of the level's inequality rows active at its optimum x*: met with
            equality or violated, ``c x* - d >= -tol max(1, |d|)``.
        multipliers: Lagrange multipliers of the level's own inequality rows in its QP,
            shape (m_in,): ``lambda = 2 w*`` (from stationarity in w of the slack form;
            zero for rows met strictly, >= 0 always). Their meaning: the level's optimal
            cost ``||A x - b||^2 + ||w||^2 + rho^2 ||x||^2`` falls by ``lambda_i`` per unit
            of ``d_i`` (its derivative in d_i is ``-lambda_i``, rows of the levels above
            held). The multipliers of the rows kept from the levels above are not reported.
        status: Normalised solver status (``"optimal"`` or ``"optimal_inaccurate"``).
        solver: The solver whose answer this is (``"none"`` when no free direction was left).
        fallback: True when the primary solver failed and ``solver`` is a fallback.
        build_time: Seconds spent writing the level's numbers into its QP.
        solve_time: Seconds spent in the QP solve (cvxpy path included for that backend).
    """

    __slots__ = ("name", "status", "solver", "fallback", "build_time", "solve_time", "_level", "_x_opt", "_x",
                 "_tol", "_value", "_slack", "_excess")

    def __init__(self, level, x_opt: np.ndarray, x: np.ndarray, violation_tol: float, status: str,
                 build_time: float, solve_time: float, solver: str = "", fallback: bool = False):
        self.name, self.status, self.solver, self.fallback = level.name, status, solver, fallback
        self.build_time, self.solve_time = build_time, solve_time
        self._level, self._x_opt, self._x, self._tol = level, x_opt, x, violation_tol
        self._value: float | None = None
        self._slack: np.ndarray | None = None
        self._excess: np.ndarray | None = None

    @property
    def optimum(self) -> np.ndarray:
        """The level's own optimum x_k* (the final x is the last level's, or the min-norm
        point of its optimal set), read-only."""
        x = self._x_opt.view()
        x.flags.writeable = False
        return x

    @property
    def value(self) -> float:
        if self._value is None:
            self._value = self._level.value(self._x_opt)
        return float(self._value)

    @property
    def slack(self) -> np.ndarray:
        slack = self._slack
        if slack is None:
            slack = self._slack = _read_only(np.maximum(0.0, self._level.C @ self._x_opt - self._level.d))
        return slack

    @property
    def active(self) -> np.ndarray:
        return np.flatnonzero(active_rows(self._level.C @ self._x_opt, self._level.d, self._tol))

    @property
    def multipliers(self) -> np.ndarray:
        return _read_only(2.0 * self.slack)

    @property
    def equality_residual(self) -> np.ndarray:
        return self._level.A @ self._x - self._level.b

    def _beyond(self) -> np.ndarray:
        excess = self._excess
        if excess is None:
            excess = self._excess = violated_rows(self._level.C @ self._x, self._level.d, self._tol)
        return excess

    @property
    def satisfied(self) -> np.ndarray:
        return np.flatnonzero(~self._beyond())

    @property
    def violated(self) -> np.ndarray:
        return np.flatnonzero(self._beyond())

    def __repr__(self) -> str:
        return (f"LevelReport(name={self.name!r}, value={self.value:.6g}, status={self.status!r}, "
                f"solver={self.solver!r})")

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "value": self.value,
            "equality_residual": self.equality_residual.tolist(),
            "slack": self.slack.tolist(),
            "satisfied": self.satisfied.tolist(),
            "violated": self.violated.tolist(),
            "active": self.active.tolist(),
            "multipliers": self.multipliers.tolist(),
            "status": self.status,
            "solver": self.solver,
            "fallback": self.fallback,
            "build_time": self.build_time,
            "solve_time": self.solve_time,
        }


@dataclass(frozen=True)
class Solution:
    """The point chosen by the cascade and every level's report (read-only: ``x`` cannot be
    changed in place, ``levels`` is a tuple; copy ``x`` to scale it).

    Attributes:
        x: The solution, shape (n,): the minimal-norm point of the last optimal set when
            the min-norm step ran, else the last level's optimum.
        levels: One report per level, by decreasing priority.
        backend: Backend name.
        solver: QP solver name.
        min_norm_time: Seconds spent in the final min-norm step (0 when skipped).
    """

    x: np.ndarray
    levels: tuple[LevelReport, ...]
    backend: str
    solver: str
    min_norm_time: float = 0.0

    def __post_init__(self) -> None:
        x = self.x
        if not (isinstance(x, np.ndarray) and x.dtype == float and not x.flags.writeable):
            x = np.array(x, dtype=float)  # a copy: the caller's array stays theirs
            x.setflags(write=False)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "levels", tuple(self.levels))

    @property
    def total_time(self) -> float:
        return self.min_norm_time + sum(r.build_time + r.solve_time for r in self.levels)

    @property
    def fallbacks(self) -> int:
        """Levels answered by a fallback solver (the primary failed)."""
        return sum(r.fallback for r in self.levels)

    @property
    def values(self) -> np.ndarray:
        return np.array([r.value for r in self.levels])

    def as_dict(self) -> dict:
        return {
            "x": self.x.tolist(),
            "backend": self.backend,
            "solver": self.solver,
            "levels": [r.as_dict() for r in self.levels],
            "fallbacks": self.fallbacks,
            "min_norm_time": self.min_norm_time,
            "total_time": self.total_time,
        }
