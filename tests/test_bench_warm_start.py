"""bench warm: the warm-against-cold comparison counts what it says it counts."""

import json
import subprocess
import sys

import numpy as np

from hqpbench.bench.corpus import random_stacks
from hqpbench.bench.warm_start import compare, docs_table


def test_rows_counted_are_the_stacks_inequality_rows():
    stacks = random_stacks(12, seed=3)
    rows = compare(stacks, configs={"direct": {"backend": "direct"}})
    assert [r["source"] for r in rows] == ["random"]
    row = rows[0]
    assert row["stacks"] == 12 and row["failed"] == 0
    assert row["rows"] == sum(lv.m_in for st in stacks for lv in st.levels)
    assert 0.0 <= row["worst_dx"] < 1e-6  # unrelated small stacks: the warm start changes nothing visible


def test_a_warm_solver_that_differs_is_measured():
    """Two solves of one stack after a different one: the warm answer differs from the cold by
    exactly what the row reports (computed here with two fresh solvers)."""
    from hqpbench.hqp import HierarchicalSolver

    stacks = random_stacks(30, seed=5)
    rows = compare(stacks, configs={"direct": {"backend": "direct"}})
    warm = HierarchicalSolver(backend="direct")
    worst = 0.0
    for stack in stacks:
        a = warm.solve(stack.levels).x
        b = HierarchicalSolver(backend="direct").solve(stack.levels).x
        worst = max(worst, float(np.abs(a - b).max()))
    measured = max(rows[0]["worst_dx"], rows[0]["worst_dx_no_interior"])
    assert measured == worst  # the same deterministic solves: a reset solver answers as a new one


def test_the_command_writes_its_file_with_date_and_machine(tmp_path):
    out = tmp_path / "warm.json"
    run = subprocess.run([sys.executable, "-m", "hqpbench.cli", "bench", "warm", "--steps", "2", "--random", "3",
                          "-o", str(out)], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr
    result = json.loads(out.read_text())
    assert {"date", "cpu", "cores", "python", "packages"} <= set(result["machine"])
    assert {r["source"] for r in result["rows"]} == {"hrp2_standin", "panda", "kuka_iiwa", "random"}
    assert docs_table(result).count("\n| ") == len(result["rows"]) + 1  # header and one line a row
