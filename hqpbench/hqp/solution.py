"""Results of a hierarchical solve: one report per level and the final point."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class LevelReport:
    """What one level achieved.

    Attributes:
        name: The level's name.
        value: Optimal task cost ``||A x* - b||^2 + ||w*||^2`` of the level QP (rho term excluded).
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

    name: str
    value: float
    equality_residual: np.ndarray
    slack: np.ndarray
    satisfied: np.ndarray
    violated: np.ndarray
    status: str
    build_time: float
    solve_time: float
    solver: str = ""
    fallback: bool = False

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
