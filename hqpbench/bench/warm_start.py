"""What a warm start costs in accuracy: the same stacks solved by a solver that keeps its
state from one stack to the next (as in a control loop) and by one reset before each.

For every configuration and source of the stack corpus (``bench.corpus``): the worst
difference in x (infinity norm), the worst relative difference in level values, and how many
inequality rows the two answers report differently (violated in one, not in the other, by
the one threshold of ``hqpbench.thresholds``). The recorded stacks are consecutive control
steps of each run, which is what a warm start is for; the random ones are unrelated to each
other, its hardest case.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import LevelSolveError
from ..hqp import HierarchicalSolver
from .corpus import CONFIGS, NO_INTERIOR, CorpusStack, random_stacks, recorded_stacks
from .machine import describe, machine
from .reference import algorithm1_literal

DIFFER = 1e-6  # a difference in x above this is looked at: does the stack's every set keep an interior?


def _without_interior(stack: CorpusStack, cache: dict) -> bool:
    """Whether a level below the first is solved in a set with no interior a solver can see
    (``reference.interior_margin`` below NO_INTERIOR), where a bound moved by the solver's
    tolerance moves the levels below by O(1): there a warm and a cold answer may differ."""
    key = id(stack)
    if key not in cache:
        try:
            _, _, margins = algorithm1_literal(stack.levels, with_margins=True)
            cache[key] = bool(np.min(margins[1:], initial=np.inf) < NO_INTERIOR)
        except Exception:  # noqa: BLE001 - the reference's Clarabel or classification failed: say unknown
            cache[key] = None
    return cache[key]


def compare(stacks: list[CorpusStack], configs=CONFIGS) -> list[dict]:
    """One row per (configuration, source)."""
    rows: dict = {}
    interior: dict = {}
    for name, kwargs in configs.items():
        warm, cold = HierarchicalSolver(**kwargs), HierarchicalSolver(**kwargs)
        for stack in stacks:
            row = rows.setdefault((name, stack.source), {"config": name, "source": stack.source, "stacks": 0,
                                                         "failed": 0, "worst_dx": 0.0, "worst_dvalue": 0.0,
                                                         "differ_no_interior": 0, "worst_dx_no_interior": 0.0,
                                                         "worst_dvalue_no_interior": 0.0,
                                                         "rows_reported_differently": 0, "rows": 0})
            row["stacks"] += 1
            cold.reset()
            try:
                a, b = warm.solve(stack.levels), cold.solve(stack.levels)
            except LevelSolveError:
                row["failed"] += 1
                warm.reset()
                continue
            dx = float(np.max(np.abs(a.x - b.x), initial=0.0))
            dv = float(np.max(np.abs(a.values - b.values) / np.maximum(1.0, np.abs(b.values)), initial=0.0))
            suffix = "_no_interior" if dx > DIFFER and _without_interior(stack, interior) else ""
            if suffix:
                row["differ_no_interior"] += 1
            row["worst_dx" + suffix] = max(row["worst_dx" + suffix], dx)
            row["worst_dvalue" + suffix] = max(row["worst_dvalue" + suffix], dv)
            for ra, rb in zip(a.levels, b.levels):
                row["rows"] += len(ra.satisfied) + len(ra.violated)
                row["rows_reported_differently"] += len(set(ra.violated.tolist()) ^ set(rb.violated.tolist()))
    return list(rows.values())


def run(steps: int = 40, every: int = 1, random_count: int = 200) -> dict:
    stacks = recorded_stacks(steps, every) + random_stacks(random_count)
    return {"benchmark": "warm start against cold", "machine": machine(), "steps": steps, "every": every,
            "random": random_count, "rows": compare(stacks)}


def format_report(result: dict) -> str:
    from .table import render

    headers = ["configuration", "source", "stacks", "failed", "worst |dx|", "worst dvalue", "no interior",
               "|dx| there", "dvalue there", "rows differ", "of rows"]
    rows = [[r["config"], r["source"], r["stacks"], r["failed"], r["worst_dx"], r["worst_dvalue"],
             r["differ_no_interior"], r["worst_dx_no_interior"], r["worst_dvalue_no_interior"],
             r["rows_reported_differently"], r["rows"]] for r in result["rows"]]
    lines = [f"warm start against a reset solver, {describe(result['machine'])}",
             render(headers, rows, ["s", "s", "d", "d", ".1e", ".1e", "d", ".1e", ".1e", "d", "d"]),
             "  dvalue: |value_warm - value_cold| / max(1, |value_cold|); no interior: stacks whose answers differ "
             f"by more than {DIFFER:g} in x and where a level is solved in a set without interior "
             f"(reference.interior_margin < {NO_INTERIOR:g}), counted apart; rows differ: inequality rows "
             "violated in one answer and not in the other (threshold 1e-7 max(1, |d|))"]
    return "\n".join(lines)


def docs_table(result: dict) -> str:
    """The Markdown table docs/solver.md shows, from a result file."""
    lines = [f"Measured {describe(result['machine'])}: `hqpbench bench warm --random {result['random']} "
             f"-o docs/data/warm_start.json`.", "",
             "| configuration | source | stacks | worst \\|dx\\| | worst value difference | stacks without interior "
             "| \\|dx\\| there | value difference there | rows reported differently |",
             "|---|---|---|---|---|---|---|---|---|"]
    for row in result["rows"]:
        lines.append(f"| {row['config']} | {row['source']} | {row['stacks']} | {row['worst_dx']:.1e} | "
                     f"{row['worst_dvalue']:.1e} | {row['differ_no_interior']} | {row['worst_dx_no_interior']:.1e} | "
                     f"{row['worst_dvalue_no_interior']:.1e} | {row['rows_reported_differently']} of {row['rows']} |")
    return "\n".join(lines)
