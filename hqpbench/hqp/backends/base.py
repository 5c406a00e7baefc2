"""The boundary every cascade backend implements: solve one level QP in reduced coordinates.

The cascade (``solver.py``) eliminates the equalities kept from the levels above exactly, as
Algorithm 1 does: every x of the prior set is ``x = x0 + Z z`` with x0 the last optimum and Z an
orthonormal basis of the null space of those equalities. What reaches a backend is a QP in z
with inequality rows only::

    minimise   ||A z - b||^2 + ||w||^2 + rho^2 ||z||^2
    subject to G z <= g          (the inequalities kept from the levels above)
               C z - w <= d,  w >= 0

(x0 is orthogonal to Z, so ``rho^2 ||x0 + Z z||^2 = rho^2 ||z||^2 + const``). No
equality constraint ever reaches a solver: a propagated equality held as immutable beside
nearly dependent active inequalities is what made DAQP call feasible stacks infeasible.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from ..stack import StackShape


class LevelQP(NamedTuple):
    """One level QP in reduced coordinates z (dimension p); all arrays C-contiguous floats,
    some of them the level's own read-only rows: backends copy before they write (a
    NamedTuple: built once a level, where a frozen dataclass's __init__ cost 6 us)."""

    A: np.ndarray  # (m_eq, p)
    b: np.ndarray  # (m_eq,)
    C: np.ndarray  # (m_in, p)
    d: np.ndarray  # (m_in,)
    G: np.ndarray  # (m_prior, p)
    g: np.ndarray  # (m_prior,)
    rho: float
    q: np.ndarray  # (p,) linear term of rho^2 ||x0 + Z z||^2: 2 rho^2 Z' x0

    @property
    def dims(self) -> tuple[int, int, int, int]:
        """(p, m_eq, m_in, m_prior): what a compiled problem depends on."""
        return self.A.shape[1], self.A.shape[0], self.C.shape[0], self.G.shape[0]


class LevelOutcome(NamedTuple):
    """What a backend returns for one level QP (a NamedTuple: built four times a step, and
    ``_replace`` costs a tenth of ``dataclasses.replace``)."""

    z: np.ndarray  # (p,)
    w: np.ndarray  # (m_in,) optimal slack
    status: str  # "optimal" or "optimal_inaccurate"
    solver: str  # the solver whose answer this is
    fallback: bool  # True when the primary solver failed and a fallback answered
    build_time: float  # [s]
    solve_time: float  # [s]


class CascadeBackend(ABC):
    """Solves the level QPs of one stack shape, re-used across control steps.

    A backend is constructed once per stack shape (building and compiling whatever it can)
    and then called with new numbers every step; ``key`` (the level's index, or -1 for the
    min-norm step) lets it keep per-level state such as warm starts.
    """

    name: str = "abstract"
    #: the keyword options this backend reads (HierarchicalSolver refuses any other)
    OPTIONS: tuple[str, ...] = ("band",)
    #: the version of this protocol the backend implements (docs/plugins.md); a plugin whose
    #: PROTOCOL is not in hqpbench.hqp.backends.PROTOCOLS is left out with one line
    PROTOCOL: int = 1

    @classmethod
    def qp_solvers(cls) -> dict[str, str | None]:
        """The QP solvers this backend can use: name -> installed version, None if missing."""
        return {}

    def __init__(self, shape: StackShape, min_norm: bool, solver: str | None, options: dict):
        # shape and min_norm are the protocol's, for backends that compile per stack shape or
        # prepare the min-norm step; the base reads neither, so keeps neither
        self.options = dict(options)
        self.band = float(options.get("band", 0.0))

    @property
    @abstractmethod
    def solver(self) -> str:
        """Name of the primary QP solver."""

    #: names of the fallback solvers, in order (empty: none)
    fallbacks: tuple[str, ...] = ()

    def reset(self) -> None:  # noqa: B027 - optional: a stateless backend has nothing to forget
        """Forget per-level state (warm starts), keeping what was compiled: the next solve
        answers exactly as a freshly built backend would."""

    @abstractmethod
    def solve_qp(self, key: int, name: str, qp: LevelQP, solvers: str = "all",
                 failed: str | None = None) -> LevelOutcome:
        """Solve one level QP (or the min-norm step: A empty, rho = 1).

        Args:
            solvers: "primary" (the primary solver only), "fallbacks" (the fallbacks only, in
                order; ``failed`` says what the primary said, for the messages), "all", or
                (protocol 2) the name of one fallback, as ``fallbacks`` spells it: the cascade
                then calls each fallback alone and checks each answer
                (``hqp.certificate``) before it takes it.

        Raises:
            LevelSolveError: when no solver tried returns an optimal point; its message names
                every solver tried and what each said.
        """
