"""How the solve cost grows: variables (1, 2, 4 humanoids' worth of joints in one stack),
collision rows (33, 100, 300) and levels (2 to 8), for the backends and DAQP's own
hierarchical solve, on stacks shaped like the HRP-2 one (``solver_bench.hrp2_sized_stack``):
per humanoid 12 equalities (feet, CoM) and 56 joint-limit rows in level 1, collision rows
shared, then task levels of 3 equalities each. The growth rate is the slope of a least-squares
line through log(cost) against log(size).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from ..hqp import HierarchicalSolver, Level
from .solver_bench import _unit_rows, daqp_hierarchical


def scaled_stack(humanoids: int = 1, collisions: int = 33, levels: int = 3, seed: int = 0, step: int = 0):
    rng = np.random.default_rng(seed)
    n = 34 * humanoids
    joints = 28 * humanoids
    A1 = _unit_rows(rng, 12 * humanoids, n)
    limits = np.zeros((2 * joints, n))
    for h in range(humanoids):
        for i in range(28):
            limits[2 * (28 * h + i), 34 * h + 6 + i] = 1.0
            limits[2 * (28 * h + i) + 1, 34 * h + 6 + i] = -1.0
    C1 = np.vstack([limits, _unit_rows(rng, collisions, n)])
    drift = 0.01 * np.sin(0.1 * step)
    stack = [Level(A=A1, b=0.01 * rng.standard_normal(A1.shape[0]) + drift, C=C1,
                   d=np.concatenate([rng.uniform(0.02, 0.3, 2 * joints), rng.uniform(-0.02, 0.2, min(collisions, 33)),
                                     # rows beyond the first 33 hold at x = 0: violated rows are frozen
                                     # (Algorithm 1), and 30 of them among 300 left the levels below
                                     # no free direction at all
                                     rng.uniform(0.01, 0.2, max(collisions - 33, 0))]),
                   name="constraints", rho=0.0)]
    for k in range(levels - 1):
        stack.append(Level(A=_unit_rows(rng, 3, n), b=(0.2 - 0.05 * k) * np.ones(3) + drift, name=f"task {k + 1}",
                           rho=0.1))
    return stack


def _slope(sizes, costs) -> float:
    return float(np.polyfit(np.log(sizes), np.log(costs), 1)[0])


STUDIES = {
    "variables": ("n", [dict(humanoids=h) for h in (1, 2, 4)], lambda kw: 34 * kw["humanoids"]),
    "collision rows": ("rows", [dict(collisions=c) for c in (33, 100, 300)], lambda kw: kw["collisions"]),
    "levels": ("levels", [dict(levels=k) for k in (2, 4, 6, 8)], lambda kw: kw["levels"]),
}
METHODS = ("cvxpy", "direct", "compiled", "DAQP hierarchical")


def _interleaved(solves: dict, stacks) -> dict[str, float]:
    """Median ms per method, the methods taking turns on each stack (a machine whose speed
    drifts then slows them alike: timed one after the other, the ratio at n = 136 moved from
    1.1x to 1.6x between two runs)."""
    for solve in solves.values():
        solve(stacks[0])  # compile, warm up
    samples: dict[str, list[float]] = {name: [] for name in solves}
    for st in stacks:
        for name, solve in solves.items():
            t0 = time.perf_counter()
            solve(st)
            samples[name].append(time.perf_counter() - t0)
    return {name: 1e3 * statistics.median(v) for name, v in samples.items()}


def run_scaling(repeats: int = 30, methods=METHODS) -> dict:
    out = {}
    for study, (label, variants, size_of) in STUDIES.items():
        rows = []
        for kw in variants:
            stacks = [scaled_stack(step=s, **kw) for s in range(repeats)]
            solves = {m: daqp_hierarchical if m == "DAQP hierarchical" else HierarchicalSolver(backend=m).solve
                      for m in methods}
            rows.append({label: size_of(kw), **_interleaved(solves, stacks)})
        sizes = [r[label] for r in rows]
        out[study] = {"size": label, "rows": rows,
                      "exponent": {m: _slope(sizes, [r[m] for r in rows]) for m in methods}}
    return out


def format_report(result: dict) -> str:
    lines = ["solve cost per control step [ms] (median), HRP-2-shaped stacks; exponent: slope of log(cost) "
             "against log(size)"]
    for study, data in result.items():
        label = data["size"]
        methods = [m for m in data["rows"][0] if m != label]
        lines.append(f"\n{study}:")
        lines.append(f"  {label:>8}" + "".join(f"{m:>20}" for m in methods))
        for row in data["rows"]:
            lines.append(f"  {row[label]:>8}" + "".join(f"{row[m]:>20.3f}" for m in methods))
        lines.append(f"  {'exponent':>8}" + "".join(f"{data['exponent'][m]:>20.2f}" for m in methods))
    widest = result.get("variables", {}).get("rows", [{}])[-1]
    hier = widest.get("DAQP hierarchical")
    if hier:
        lines.append(f"\nat n = {widest['n']}, over DAQP's hierarchical solve: "
                     + ", ".join(f"{m} {widest[m] / hier:.2f}x" for m in ("cvxpy", "direct", "compiled") if m in widest)
                     + " (floor for compiled: 1.5x)")
    return "\n".join(lines)


def plot(result: dict, path) -> None:
    """One panel per study, log-log, each method a line."""
    from matplotlib.ticker import NullFormatter

    from ..plots.style import COLUMN_WIDTH, pyplot

    plt = pyplot()
    fig, axes = plt.subplots(1, len(result), figsize=(2 * COLUMN_WIDTH, 2.8))
    for ax, (study, data) in zip(axes, result.items()):
        label = data["size"]
        sizes = [r[label] for r in data["rows"]]
        for method in (m for m in data["rows"][0] if m != label):
            ax.loglog(sizes, [r[method] for r in data["rows"]], "o-",
                      label=f"{method} (x^{data['exponent'][method]:.2f})")
        ax.set_xticks(sizes, [str(v) for v in sizes])
        ax.xaxis.set_minor_formatter(NullFormatter())  # log axes label minor ticks too, overlapping
        ax.set_xlabel(label)
        ax.set_title(study)
        ax.legend(fontsize=5, loc="upper center", bbox_to_anchor=(0.5, -0.3))
    axes[0].set_ylabel("solve per step [ms]")
    fig.tight_layout()
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)


def docs_table(doc: dict) -> str:
    """docs/benchmarks.md's scaling table, from a file ``bench scaling -o`` wrote."""
    from .machine import describe
    from .table import markdown

    rows = []
    for study, data in doc["result"].items():
        label = data["size"]
        methods = [m for m in data["rows"][0] if m != label]
        sizes = ", ".join(str(r[label]) for r in data["rows"])
        costs = " / ".join(", ".join(f"{r[m]:.2f}" for r in data["rows"]) for m in methods)
        exponents = " / ".join(f"{data['exponent'][m]:.2f}" for m in methods)
        rows.append([study, sizes, costs, exponents])
    methods = " / ".join(m for m in doc["result"]["variables"]["rows"][0] if m != "n")
    return "\n".join([f"`{doc['command']}` ({describe(doc['machine'])}), medians:", "",
                      markdown(["study", "sizes", f"{methods} [ms]", f"exponent ({methods})"], rows)])
