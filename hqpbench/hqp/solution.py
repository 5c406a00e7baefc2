"""Results of a hierarchical solve: one report per level and the final point."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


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
        violated: Indices of inequality rows with ``c x > d`` beyond tolerance at the final point.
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
        self._value = self._slack = self._excess = None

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
        return self._value

    @property
    def slack(self) -> np.ndarray:
        if self._slack is None:
            self._slack = np.maximum(0.0, self._level.C @ self._x_opt - self._level.d)
        return self._slack

    @property
    def equality_residual(self) -> np.ndarray:
        return self._level.A @ self._x - self._level.b

    def _beyond(self) -> np.ndarray:
        if self._excess is None:
            d = self._level.d
            self._excess = self._level.C @ self._x - d > self._tol * np.maximum(1.0, np.abs(d))
        return self._excess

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
            "status": self.status,
            "solver": self.solver,
            "fallback": self.fallback,
            "build_time": self.build_time,
            "solve_time": self.solve_time,
        }


@dataclass(frozen=True)
class Solution:
    """The point chosen by the cascade and every level's report.

    Attributes:
        x: The solution, shape (n,): the minimal-norm point of the last optimal set when
            the min-norm step ran, else the last level's optimum.
        levels: One report per level, by decreasing priority.
        backend: Backend name.
        solver: QP solver name.
        min_norm_time: Seconds spent in the final min-norm step (0 when skipped).
    """

    x: np.ndarray
    levels: list[LevelReport]
    backend: str
    solver: str
    min_norm_time: float = 0.0
    extra: dict = field(default_factory=dict)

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
