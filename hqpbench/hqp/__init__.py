"""Hierarchical quadratic programming: strict priority between levels of equalities and
inequalities (Kanoun, Lamiroux & Wieber, T-RO 2011).

This package is a numerical library: it takes matrices and returns solutions, and
imports nothing of PyBullet, robots, tasks, YAML or click.
"""

from .level import Level
from .solution import LevelReport, Solution
from .solver import HierarchicalSolver, solve
from .stack import validate_stack

__all__ = ["HierarchicalSolver", "Level", "LevelReport", "Solution", "solve", "validate_stack"]
