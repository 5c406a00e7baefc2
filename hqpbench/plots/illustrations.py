"""The paper's 2-D illustrations (Fig. 1, 3, 4), drawn from the sets ``hqpbench.illustration_sets``
computed (this module never solves)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .style import COLUMN_WIDTH, TEXT_WIDTH, pyplot, save

LIMITS = (-2.0, 3.0)


def _frame(ax):
    ax.set_xlim(LIMITS[0], LIMITS[1])
    ax.set_ylim(LIMITS[0], LIMITS[1])
    ax.set_aspect("equal")
    ax.axhline(0, color="0.6", lw=0.5)
    ax.axvline(0, color="0.6", lw=0.5)
    ax.set_xlabel("$x_1$")
    ax.set_ylabel("$x_2$")


def _line(ax, line, **kw):
    """The line a x = b."""
    a, b = line
    s = np.linspace(LIMITS[0], LIMITS[1], 2)
    if abs(a[1]) > 1e-12:
        ax.plot(s, (b - a[0] * s) / a[1], **kw)
    else:
        ax.plot([b / a[0]] * 2, [LIMITS[0], LIMITS[1]], **kw)


def fig1(data, out_dir: Path, formats) -> list[Path]:
    plt = pyplot()
    pts = data.fig1_set
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH * 0.6, COLUMN_WIDTH * 0.6))
    ax.scatter(pts[:, 0], pts[:, 1], s=2, color="C0", label="feasible set (solved)")
    s = np.linspace(LIMITS[0], LIMITS[1], 2)
    ax.plot(s, s, "k-", lw=0.8)
    ax.plot(s, -s, "k--", lw=0.8)
    _frame(ax)
    ax.set_title(r"$x_2 \geq x_1,\ x_2 \geq -x_1$")
    fig.tight_layout()
    return save(fig, out_dir, "fig1_polytope", formats, {"x1": pts[:, 0], "x2": pts[:, 1]})


def fig3(data, out_dir: Path, formats) -> list[Path]:
    plt = pyplot()
    pts = data.fig3_set
    solution = data.fig3_points["solution"]
    m_point, p_point = data.fig3_points["M"], data.fig3_points["P"]
    cost = data.fig3_costs
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH * 0.75, COLUMN_WIDTH * 0.75))
    s = np.linspace(LIMITS[0], LIMITS[1], 50)
    feasible = (s[None, :] >= 1) & (s[None, :] >= 1 - s[:, None]) & (s[:, None] <= 2)  # P2's set, for shading
    ax.contourf(s, s, feasible.T, levels=[0.5, 1.5], colors=["C1"], alpha=0.25)
    _line(ax, data.fig3_line, color="k", lw=0.8)
    ax.scatter(pts[:, 0], pts[:, 1], s=5, color="C0", zorder=3, label="optimal set (solved)")
    # M (0, 0) and P (1, 0) are 1 apart on the same line: M's label goes below-left, P's above-right
    placement = {"M": ((-6, -12), "right"), "P": ((6, 8), "left")}
    for label, pt in (("M", m_point), ("P", p_point)):
        ax.plot(*pt, "o", color="C3" if label == "M" else "C2", zorder=4)
        offset, align = placement[label]
        ax.annotate(f"{label}: cost {cost[label]:.2f}", pt, xytext=offset, textcoords="offset points", fontsize=7,
                    ha=align)
    ax.plot(*solution, "x", color="k", zorder=5, label="hqpbench solution")
    _frame(ax)
    ax.legend(loc="upper left", fontsize=6)
    ax.set_title(r"$P_1: x_2 = 0$ > $P_2$ (shaded)")
    fig.tight_layout()
    columns = {"set_x1": pts[:, 0], "set_x2": pts[:, 1], "point": np.array(["M", "P", "solution"]),
               "point_x1": np.array([m_point[0], p_point[0], solution[0]]),
               "point_x2": np.array([m_point[1], p_point[1], solution[1]]),
               "level2_cost": np.array([cost["M"], cost["P"], cost["solution"]])}
    return save(fig, out_dir, "fig3_points_m_p", formats, columns)


def fig4(data, out_dir: Path, formats) -> list[Path]:
    plt = pyplot()
    fig, axes = plt.subplots(1, 4, figsize=(TEXT_WIDTH, 2.3))
    columns = {}
    s = np.linspace(LIMITS[0], LIMITS[1], 50)
    region = (s[:, None] >= 1) & (s[None, :] >= 0)  # x >= 1, y >= 0, for shading
    for ax, (tag, title, pts, line) in zip(axes, data.fig4):
        ax.contourf(s, s, region.T, levels=[0.5, 1.5], colors=["C1"], alpha=0.25)
        # dashed and above the axes lines: in (b) and (c) the equality x1 = 0 lies on the x2 axis
        _line(ax, line, color="C3", lw=1.2, ls="--", zorder=4, label="equality")
        ax.scatter(pts[:, 0], pts[:, 1], s=3, color="C0", zorder=3, label="optimal set (solved)")
        _frame(ax)
        ax.set_title(title, fontsize=6)
        columns[f"{tag}:x1"] = pts[:, 0]
        columns[f"{tag}:x2"] = pts[:, 1]
    from matplotlib.patches import Patch

    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles + [Patch(color="C1", alpha=0.25)], labels + ["inequalities: x1 >= 1, x2 >= 0"],
               loc="lower center", ncol=3, fontsize=6, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return save(fig, out_dir, "fig4_optimal_sets", formats, columns)
