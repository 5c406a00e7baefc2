"""bench accuracy: the seeded stacks are the solver tests' own, and every configuration's row
says what solving them gives, against the reference computed here."""

import json

import numpy as np
from run_cli import hqpbench

from hqpbench.bench.accuracy import seeded_stack
from hqpbench.bench.reference import algorithm1_literal
from hqpbench.hqp import HierarchicalSolver


def test_a_seed_is_always_the_same_stack_and_seeds_differ():
    a, b, c = seeded_stack(7), seeded_stack(7), seeded_stack(8)
    assert len(a) == len(b) and all(np.array_equal(x.A, y.A) and np.array_equal(x.d, y.d) for x, y in zip(a, b))
    assert len(a) != len(c) or any(x.A.shape != y.A.shape or not np.allclose(x.A, y.A) for x, y in zip(a, c))


def test_the_command_writes_each_configurations_worst_error(tmp_path):
    out = hqpbench("bench", "accuracy", "--stacks", "4", "-o", str(tmp_path / "acc.json"), timeout=600)
    assert out.returncode == 0, out.stderr
    doc = json.loads((tmp_path / "acc.json").read_text())
    assert doc["command"].startswith("hqpbench bench accuracy --stacks 4") and doc["machine"]["date"]
    rows = {(r["backend"], r["solver"]): r for r in doc["result"]["rows"]}
    assert len(rows) == 6 and rows[("direct", "daqp")]["default"] and rows[("cvxpy", "DAQP")]["default"]
    # the direct backend with DAQP, recomputed here against the reference
    worst = 0.0
    for seed in range(4):
        levels = seeded_stack(seed)
        ref = algorithm1_literal(levels)[1]
        values = HierarchicalSolver(backend="direct", solver="daqp", fallback=None).solve(levels).values
        worst = max(worst, max(abs(v - r) / max(1.0, abs(r)) for v, r in zip(values, ref)))
    assert rows[("direct", "daqp")]["failures"] == 0
    assert rows[("direct", "daqp")]["worst_error"] == worst and worst < 1e-6
    assert all(isinstance(r["level_ms_median"], float) for r in rows.values() if r["failures"] < 4)
