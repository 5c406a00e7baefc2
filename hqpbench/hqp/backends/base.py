"""The boundary every cascade backend implements: solve one level QP inside a prior set."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..level import Level
from ..stack import StackShape


@dataclass(frozen=True)
class PriorSet:
    """The optimal set S_k of the levels above, in fixed-structure form.

    ``|E x - e| <= e_tol`` stacks every equality row of the levels above (``e_tol`` is
    zero unless a band is configured), ``G x <= g`` every inequality row, with
    ``g = d + w*`` (a violated row is kept at its attained value), band included: the same shape at every
    control step, whatever rows are violated.
    """

    E: np.ndarray  # (sum m_eq above, n)
    e: np.ndarray  # (sum m_eq above,)
    e_tol: np.ndarray  # (sum m_eq above,) half-width of the band, >= 0
    G: np.ndarray  # (sum m_in above, n)
    g: np.ndarray  # (sum m_in above,)


@dataclass(frozen=True)
class LevelOutcome:
    """What a backend returns for one level QP."""

    x: np.ndarray  # (n,)
    w: np.ndarray  # (m_in,) optimal slack
    status: str  # "optimal" or "optimal_inaccurate"
    build_time: float  # [s]
    solve_time: float  # [s]


class CascadeBackend(ABC):
    """Solves the level QPs of one stack shape, re-used across control steps.

    A backend is constructed once per stack shape (building and compiling whatever
    it can) and then called with new numbers every step.
    """

    name: str = "abstract"
    #: relative band on propagated right-hand sides used when the user sets none
    default_band: float = 0.0

    def __init__(self, shape: StackShape, min_norm: bool, solver: str | None, options: dict):
        self.shape = shape
        self.min_norm = min_norm
        self.options = dict(options)
        self.band = float(options.get("band", self.default_band))

    @property
    @abstractmethod
    def solver(self) -> str:
        """Name of the QP solver in use."""

    @abstractmethod
    def solve_level(self, k: int, level: Level, prior: PriorSet) -> LevelOutcome:
        """Solve level k: eq. (49)-(50) restricted to the prior set.

        Raises:
            LevelSolveError: when the QP solver does not return an optimal point.
        """

    @abstractmethod
    def solve_min_norm(self, prior: PriorSet) -> LevelOutcome:
        """Return the minimal-norm point of the prior set (the last optimal set)."""
