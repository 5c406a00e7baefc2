"""A sample of the stack corpus (``hqpbench bench corpus``): real stacks recorded from runs of
three robots and random hard ones. Every configuration answers every stack (no failure, even
where DAQP alone used to call a feasible stack infeasible), and agrees with the independent
reference where that reference is reliable."""

import logging

import numpy as np
import pytest

from hqpbench.bench.corpus import SOURCES, evaluate, random_stacks, recorded_stacks
from hqpbench.exceptions import LevelSolveError
from hqpbench.experiment import load_experiment, run_experiment
from hqpbench.experiment.shipped import experiments_dir
from hqpbench.hqp import HierarchicalSolver
from hqpbench.run_folder import RunFolder


@pytest.fixture(scope="module")
def sample():
    logging.getLogger("hqpbench").setLevel(logging.ERROR)
    panda = {k: v for k, v in SOURCES.items() if "panda" in k}
    kuka = {k: v for k, v in SOURCES.items() if "kuka" in k}
    hrp2 = {"scenario1_prioritized.yaml": (SOURCES["scenario1_prioritized.yaml"][0], [])}
    return (recorded_stacks(12, 1, panda) + recorded_stacks(10, 2, kuka) + recorded_stacks(12, 3, hrp2)
            + random_stacks(100, seed=7))


def test_the_sample_is_several_hundred_stacks_of_every_kind(sample):
    kinds = {s.source for s in sample}
    assert kinds == {"panda", "kuka_iiwa", "hrp2_standin", "random"} and len(sample) >= 300


def test_no_configuration_fails_on_any_stack(sample):
    result = evaluate(sample, reference=False)
    failures = {(r["config"], r["source"], r["rho"]): r["failures"] for r in result["rows"] if r["failures"]}
    assert failures == {}


def test_both_formulations_give_the_same_level_values(sample):
    """cvxpy's canonical form and the direct dense QP are two formulations of each level."""
    cvxpy, direct = HierarchicalSolver(backend="cvxpy"), HierarchicalSolver(backend="direct")
    worst = 0.0
    for stack in sample:
        if stack.source == "kuka_iiwa" and stack.rho == 0:
            continue  # ill-conditioned at rho = 0 (README, "Stack corpus"): values depend on round-off
        a, b = cvxpy.solve(stack.levels).values, direct.solve(stack.levels).values
        worst = max(worst, float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))))
    assert worst <= 1e-6


def test_real_robot_stacks_equal_the_reference(sample):
    """Against Algorithm 1 as printed (threshold classification, fresh Clarabel problems), on the
    humanoid and Panda stacks where it is reliable."""
    real = [s for s in sample if s.source in ("hrp2_standin", "panda")]
    result = evaluate(real)
    worst = {(r["config"], r["source"], r["rho"]): r["worst_error"] for r in result["rows"]}
    assert max(worst.values()) <= 1e-6, worst


def test_recorded_stacks_are_the_stacks_that_were_solved(tmp_path, monkeypatch):
    seen = []
    original = HierarchicalSolver.solve

    def spy(self, levels, n=None):
        seen.append([(lv.A.copy(), lv.b.copy(), lv.C.copy(), lv.d.copy()) for lv in levels])
        return original(self, levels, n)

    monkeypatch.setattr(HierarchicalSolver, "solve", spy)
    config = load_experiment(experiments_dir() / "corpus" / "panda_sphere.yaml", [("steps", 6)])
    result = run_experiment(config, out_dir=tmp_path, backend="direct", record_stacks=True)
    n, steps = RunFolder.open(result.path).stacks()
    assert n == 9 and len(steps) == len(seen) == 6
    for recorded, solved in zip(steps, seen):
        for level, arrays in zip(recorded, solved):
            for key, value in zip("AbCd", arrays):
                np.testing.assert_array_equal(level[key], value)


def test_the_reported_panda_stack_is_solved_by_daqp_itself(tmp_path):
    """The user's report: collision gain 0.5, DAQP said infeasible at step 140 and OSQP hit its
    iteration limit. Now no level needs a fallback."""
    config = load_experiment(experiments_dir() / "corpus" / "panda_sphere.yaml", [("constraints[1].gain", 0.5)])
    for backend in ("direct", "cvxpy"):
        result = run_experiment(config, out_dir=tmp_path / backend, backend=backend)
        assert result.status == "completed"
        assert sum(result.summary["fallbacks"].values()) == 0, result.summary["fallbacks"]
    with pytest.raises(LevelSolveError):  # the failure is real without the fallbacks when forced
        HierarchicalSolver(backend="direct", fallback=None, solver_settings={"iter_limit": 1}).solve(
            random_stacks(1, seed=3)[0].levels)
