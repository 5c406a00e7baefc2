"""The paper's 2-D illustrations (Fig. 1, 3, 4), computed: every optimal set is the set of grid
points that hqpbench's solver keeps. ``plots.illustrations`` draws what this returns.

A point p belongs to the optimal set S of a stack exactly when appending the level ``x = p``
at the lowest priority returns x = p: the cascade then finds p inside S. Each stack is probed
on a grid that contains the sets' edges (x = 0, x = 1, y = 0 ...), so 1-D sets show as rows of
points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .hqp import HierarchicalSolver, Level

GRID = np.round(np.arange(-2.0, 3.0001, 0.1), 10)
MEMBER_TOL = 1e-6  # [same units as x] |x* - p| below this: p is in the optimal set
SQRT1_2 = np.sqrt(0.5)


@dataclass(frozen=True)
class Stack2D:
    name: str
    levels: tuple[Level, ...]


def optimal_set(levels, grid=GRID) -> np.ndarray:
    """(k, 2) grid points in the optimal set of the stack."""
    hqp = HierarchicalSolver(backend="direct", min_norm=False)
    inside = []
    for x in grid:
        for y in grid:
            p = np.array([x, y])
            sol = hqp.solve(list(levels) + [Level(A=np.eye(2), b=p, name="probe")])
            if np.linalg.norm(sol.x - p) <= MEMBER_TOL:
                inside.append(p)
    return np.array(inside).reshape(-1, 2)


def _ineq(rows, d, name):
    return Level(C=rows, d=d, name=name)


# the systems of the figures (x = first coordinate, y = second)
FIG1 = Stack2D("y >= x, y >= -x", (_ineq([[1, -1], [-1, -1]], [0, 0], "y >= x, y >= -x"),))
FIG3_P1 = Level(A=[[0, 1]], b=[0], name="P1: y = 0")
FIG3_P2 = _ineq([[0, -1], [-SQRT1_2, -SQRT1_2], [1, 0]], [-1, -SQRT1_2, 2], "P2: y >= 1, x + y >= 1, x <= 2")
EQ_A = Level(A=[[1, -1]], b=[0], name="y = x")
EQ_BC = Level(A=[[1, 0]], b=[0], name="x = 0")
INEQ = _ineq([[-1, 0], [0, -1]], [-1, 0], "x >= 1, y >= 0")
FIG4 = (  # (column tag, title, stack)
    ("a_equality_first", "(a) common solutions, equality first", (EQ_A, INEQ)),
    ("a_inequalities_first", "(a) common solutions, inequalities first", (INEQ, EQ_A)),
    ("b", "(b) equality > inequalities", (EQ_BC, INEQ)),
    ("c", "(c) inequalities > equality", (INEQ, EQ_BC)),
)


@dataclass(frozen=True)
class Illustrations:
    """What Fig. 1, 3 and 4 draw: solved sets and points, and the lines (a, b) of a x = b."""

    grid: np.ndarray
    fig1_set: np.ndarray  # (k, 2)
    fig3_set: np.ndarray
    fig3_points: dict  # label -> (x1, x2)
    fig3_costs: dict  # label -> level-2 value
    fig3_line: tuple  # (a, b) of P1
    fig4: tuple  # (tag, title, set (k, 2), (a, b) of the equality)


def compute() -> Illustrations:
    """Solve every stack of the figures (about 2600 small cascades per set)."""
    fig3_levels = (FIG3_P1, FIG3_P2)
    solution = HierarchicalSolver(backend="cvxpy").solve(list(fig3_levels)).x  # min-norm point of S
    points = {"M": np.array([0.0, 0.0]), "P": np.array([1.0, 0.0]), "solution": solution}
    fig4 = []
    for tag, title, levels in FIG4:
        eq = next(lv for lv in levels if lv.m_eq)
        fig4.append((tag, title, optimal_set(levels), (eq.A[0].copy(), float(eq.b[0]))))
    return Illustrations(
        grid=GRID, fig1_set=optimal_set(FIG1.levels), fig3_set=optimal_set(fig3_levels), fig3_points=points,
        fig3_costs={label: float(FIG3_P2.value(pt)) for label, pt in points.items()},
        fig3_line=(FIG3_P1.A[0].copy(), float(FIG3_P1.b[0])), fig4=tuple(fig4))
