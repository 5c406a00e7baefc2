"""Hierarchical quadratic programming: strict priority between levels of equalities and
inequalities (Kanoun, Lamiroux & Wieber, T-RO 2011).

This package is a numerical library: it takes matrices and returns solutions, and
imports nothing of PyBullet, robots, tasks, YAML or click. Its errors are the classes below,
all subclasses of :class:`~hqpbench.exceptions.HQPBenchError` (defined in
``hqpbench.exceptions``, re-exported here): ``InvalidStackError`` for a level or stack that
is malformed, ``LevelSolveError`` when no solver answers a level QP (its ``level_index``, ``level_name`` and
``status`` say which and why), ``SolverNotAvailableError`` for a backend or solver that is
not installed.
"""

from ..exceptions import HQPBenchError, InvalidStackError, LevelSolveError, SolverNotAvailableError
from ..thresholds import VIOLATION_TOL, active_rows, violated_rows
from .level import Level
from .solution import LevelReport, Solution
from .solver import HierarchicalSolver, solve
from .stack import validate_stack

__all__ = ["HQPBenchError", "HierarchicalSolver", "InvalidStackError", "Level", "LevelReport", "LevelSolveError",
           "Solution", "SolverNotAvailableError", "VIOLATION_TOL", "active_rows", "solve", "validate_stack",
           "violated_rows"]
