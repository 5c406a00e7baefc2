"""The paper's 2-D illustrations (Fig. 1, 3, 4), computed: every optimal set drawn here is the
set of grid points that hqpbench's solver keeps.

A point p belongs to the optimal set S of a stack exactly when appending the level ``x = p``
at the lowest priority returns x = p: the cascade then finds p inside S. Each stack is probed
on a grid that contains the sets' edges (x = 0, x = 1, y = 0 ...), so 1-D sets show as rows of
points.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..hqp import HierarchicalSolver, Level
from .style import COLUMN_WIDTH, TEXT_WIDTH, pyplot, save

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


def _frame(ax):
    ax.set_xlim(GRID[0], GRID[-1])
    ax.set_ylim(GRID[0], GRID[-1])
    ax.set_aspect("equal")
    ax.axhline(0, color="0.6", lw=0.5)
    ax.axvline(0, color="0.6", lw=0.5)
    ax.set_xlabel("$x_1$")
    ax.set_ylabel("$x_2$")


def _line(ax, level: Level, **kw):
    """The line a x = b of a one-row equality level."""
    a, b = level.A[0], level.b[0]
    s = np.linspace(GRID[0], GRID[-1], 2)
    if abs(a[1]) > 1e-12:
        ax.plot(s, (b - a[0] * s) / a[1], **kw)
    else:
        ax.plot([b / a[0]] * 2, [GRID[0], GRID[-1]], **kw)


def fig1(out_dir: Path, formats) -> list[Path]:
    plt = pyplot()
    pts = optimal_set(FIG1.levels)
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH * 0.6, COLUMN_WIDTH * 0.6))
    ax.scatter(pts[:, 0], pts[:, 1], s=2, color="C0", label="feasible set (solved)")
    s = np.linspace(GRID[0], GRID[-1], 2)
    ax.plot(s, s, "k-", lw=0.8)
    ax.plot(s, -s, "k--", lw=0.8)
    _frame(ax)
    ax.set_title(r"$x_2 \geq x_1,\ x_2 \geq -x_1$")
    fig.tight_layout()
    return save(fig, out_dir, "fig1_polytope", formats, {"x1": pts[:, 0], "x2": pts[:, 1]})


def fig3(out_dir: Path, formats) -> list[Path]:
    plt = pyplot()
    levels = (FIG3_P1, FIG3_P2)
    pts = optimal_set(levels)
    solution = HierarchicalSolver(backend="cvxpy").solve(list(levels)).x  # min-norm point of S
    m_point, p_point = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    cost = {label: FIG3_P2.value(pt) for label, pt in (("M", m_point), ("P", p_point))}
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH * 0.75, COLUMN_WIDTH * 0.75))
    s = np.linspace(GRID[0], GRID[-1], 50)
    feasible = (s[None, :] >= 1) & (s[None, :] >= 1 - s[:, None]) & (s[:, None] <= 2)  # P2's set, for shading
    ax.contourf(s, s, feasible.T, levels=[0.5, 1.5], colors=["C1"], alpha=0.25)
    _line(ax, FIG3_P1, color="k", lw=0.8)
    ax.scatter(pts[:, 0], pts[:, 1], s=5, color="C0", zorder=3, label="optimal set (solved)")
    for label, pt in (("M", m_point), ("P", p_point)):
        ax.plot(*pt, "o", color="C3" if label == "M" else "C2", zorder=4)
        ax.annotate(f"{label}: cost {cost[label]:.2f}", pt, xytext=(4, 6), textcoords="offset points", fontsize=7)
    ax.plot(*solution, "x", color="k", zorder=5, label="hqpbench solution")
    _frame(ax)
    ax.legend(loc="upper left", fontsize=6)
    ax.set_title(r"$P_1: x_2 = 0$ > $P_2$ (shaded)")
    fig.tight_layout()
    columns = {"set_x1": pts[:, 0], "set_x2": pts[:, 1], "point": np.array(["M", "P", "solution"]),
               "point_x1": np.array([m_point[0], p_point[0], solution[0]]),
               "point_x2": np.array([m_point[1], p_point[1], solution[1]]),
               "level2_cost": np.array([cost["M"], cost["P"], FIG3_P2.value(solution)])}
    return save(fig, out_dir, "fig3_points_m_p", formats, columns)


def fig4(out_dir: Path, formats) -> list[Path]:
    plt = pyplot()
    fig, axes = plt.subplots(1, 4, figsize=(TEXT_WIDTH, 2.3))
    columns = {}
    s = np.linspace(GRID[0], GRID[-1], 50)
    region = (s[:, None] >= 1) & (s[None, :] >= 0)  # x >= 1, y >= 0, for shading
    for ax, (tag, title, levels) in zip(axes, FIG4):
        pts = optimal_set(levels)
        ax.contourf(s, s, region.T, levels=[0.5, 1.5], colors=["C1"], alpha=0.25)
        eq = next(lv for lv in levels if lv.m_eq)
        _line(ax, eq, color="k", lw=0.8)
        ax.scatter(pts[:, 0], pts[:, 1], s=3, color="C0", zorder=3)
        _frame(ax)
        ax.set_title(title, fontsize=6)
        columns[f"{tag}:x1"] = pts[:, 0]
        columns[f"{tag}:x2"] = pts[:, 1]
    fig.tight_layout()
    return save(fig, out_dir, "fig4_optimal_sets", formats, columns)
