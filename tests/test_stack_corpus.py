"""A sample of the stack corpus (``hqpbench bench corpus``): real stacks recorded from runs of
three robots and random hard ones. Every configuration answers every stack (no failure, even
where DAQP alone used to call a feasible stack infeasible), and agrees with the independent
reference where that reference is reliable."""

import logging

import numpy as np
import pytest
from cvxpy.error import SolverError

from hqpbench.bench.corpus import (
    NO_INTERIOR,
    SOURCES,
    evaluate,
    lexicographically_worse,
    random_stacks,
    recorded_stacks,
    second_opinion,
)
from hqpbench.bench.reference import algorithm1_literal, algorithm1_polished, kkt_certified, kkt_gaps
from hqpbench.exceptions import LevelSolveError
from hqpbench.experiment import load_experiment, run_experiment
from hqpbench.experiment.shipped import experiments_dir
from hqpbench.hqp import HierarchicalSolver, Level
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
            continue  # ill-conditioned at rho = 0 (docs/cascade.md, "Stack corpus"): values depend on round-off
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


def _definitional_last_value(levels):
    """The last level's value where every level above is met exactly: its rows as hard
    constraints (no propagation at all), Clarabel at 1e-12."""
    import cvxpy as cp

    x = cp.Variable(levels[0].n)
    cons = []
    for lv in levels[:-1]:
        cons += ([lv.A @ x == lv.b] if lv.m_eq else []) + ([lv.C @ x <= lv.d] if lv.m_in else [])
    last = levels[-1]
    cost = last.rho**2 * cp.sum_squares(x) + cp.sum_squares(last.A @ x - last.b)
    if last.m_in:
        cost = cost + cp.sum_squares(cp.pos(last.C @ x - last.d))
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver="CLARABEL", tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    return prob.value


def test_where_kuka_stacks_disagree_with_the_reference_the_reference_cannot_be_trusted(sample):
    """The KUKA stacks are the ones where hqpbench and the reference differ by more than 1e-6.
    On each such stack the difference is explained by an independent computation:
    - either the reference solves a level in a set with no interior (an LP), where a bound
      moved by the solvers' tolerance moves the levels below by O(1);
    - or every level above the last is met exactly, and the last level's value computed
      with no propagation at all equals hqpbench's to 1e-6 and not the reference's."""
    from hqpbench.bench.corpus import NO_INTERIOR
    from hqpbench.bench.reference import algorithm1_literal

    hqp = HierarchicalSolver(backend="direct")
    kinds = {"no interior": 0, "reference off": 0, "agree": 0}
    for stack in (s for s in sample if s.source == "kuka_iiwa"):
        try:
            _, ref, margins = algorithm1_literal(stack.levels, with_margins=True)
        except AssertionError:
            continue  # the reference's own classification failed
        values = hqp.solve(stack.levels).values
        err = np.max(np.abs(values - ref) / np.maximum(1.0, np.abs(ref)))
        if err <= 1e-6:
            kinds["agree"] += 1
        elif np.min(margins[1:]) < NO_INTERIOR:
            kinds["no interior"] += 1
        else:
            assert np.all(values[:-1] <= 1e-12), (values, ref, margins)
            exact = _definitional_last_value(stack.levels)
            assert abs(values[-1] - exact) <= 1e-6 * max(1.0, abs(exact)) < abs(ref[-1] - exact), (values, ref, exact)
            kinds["reference off"] += 1
    assert kinds["agree"] and kinds["no interior"], kinds  # the sample holds both kinds


def test_on_well_posed_kuka_stacks_the_reference_is_the_one_that_is_off():
    """Step 28 of each KUKA run: the reach is met exactly, the posture level's set has an
    interior, and hqpbench differs from the reference by about 1e-5. The last level computed
    with the levels above as hard constraints (no propagation) sides with hqpbench."""
    from hqpbench.bench.corpus import NO_INTERIOR
    from hqpbench.bench.reference import algorithm1_literal

    kuka = {k: v for k, v in SOURCES.items() if "kuka" in k}
    stacks = recorded_stacks(29, 1, kuka, rhos=(0.0,))[28::29]
    assert len(stacks) == 4
    for stack in stacks:
        _, ref, margins = algorithm1_literal(stack.levels, with_margins=True)
        # a solver of its own each: the four come from four runs, and a warm start from another
        # run's step moves the reach optimum by 1e-9, and this posture value by 4e-7 (measured)
        values = HierarchicalSolver(backend="direct").solve(stack.levels).values
        assert np.min(margins[1:]) >= NO_INTERIOR and np.all(values[:-1] <= 1e-12)
        exact = _definitional_last_value(stack.levels)
        assert abs(values[-1] - exact) <= 1e-7 * abs(exact)
        assert abs(ref[-1] - exact) > 1e-6 * abs(exact)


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


def test_where_the_reference_disagrees_on_a_set_with_interior_a_polished_reference_never_sides_with_it(sample):
    """The second reference (every QP by OSQP and polished, kept only where certified) decides
    the stacks on which hqpbench and the first reference disagree by more than 1e-6 although
    every set has an interior: it must agree with hqpbench wherever it is certified, and be
    certified somewhere in the sample."""
    direct = HierarchicalSolver(backend="direct")
    verdicts = []
    for stack in sample:
        try:
            _, values, margins = algorithm1_literal(stack.levels, with_margins=True)
        except (AssertionError, SolverError):
            continue  # the first reference's classification failed: not compared (as in the corpus)
        if np.min(margins[1:], initial=np.inf) < NO_INTERIOR:
            continue
        ours = direct.solve(stack.levels).values
        if np.max(np.abs(ours - values) / np.maximum(1.0, np.abs(values))) > 1e-6:
            verdicts.append(second_opinion(ours, stack))
    assert "contradicted" not in verdicts, verdicts
    assert "settled" in verdicts, verdicts


def test_the_optimality_conditions_accept_the_closed_form_cascade_and_nothing_near_it():
    # level 1: x3 <= -1, met exactly by x1* = (0, 0, -1); level 2 in {x3 <= -1}:
    # (x1 + x2 + x3 - 1)^2 + 0.25 ||x||^2, whose optimum by hand is (8/9, 8/9, -1), with
    # multiplier 17/18 > 0 on the active row
    levels = [Level(C=[[0.0, 0.0, 1.0]], d=[-1.0], name="bound"),
              Level(A=[[1.0, 1.0, 1.0]], b=[1.0], rho=0.5, name="sum")]
    x1, x2 = np.array([0.0, 0.0, -1.0]), np.array([8 / 9, 8 / 9, -1.0])
    assert max(max(gap) for gap in kkt_gaps(levels, [x1, x2])) <= 1e-15
    assert kkt_certified(levels, [x1, x2])
    # feasible but not optimal; infeasible; on the bound where the multiplier would be negative
    assert kkt_gaps(levels, [x1, x2 + [1e-4, -1e-4, 0.0]])[1][0] > 1e-5
    assert kkt_gaps(levels, [x1, x2 + [0.0, 0.0, 1e-4]])[1][1] > 0.99e-4
    pulled = [levels[0], Level(A=[[1.0, 1.0, 1.0]], b=[-10.0], rho=0.5, name="sum")]
    x_free = np.full(3, -30.0 / 9.75)  # its optimum, inside the bound: (3t + 10) 6 + 0.5 t = 0
    assert kkt_certified(pulled, [x1, x_free])
    assert not kkt_certified(pulled, [x1, np.array([x_free[0], x_free[1], -1.0])])


def test_where_no_reference_is_accurate_enough_the_optimality_conditions_certify_hqpbench():
    """KUKA at rho = 0.001, step 1 of each run: the sets have an interior, hqpbench and the first
    reference differ by more than 1e-6, and the polished second reference certifies no level.
    Without any solver, the optimality conditions of Algorithm 1's sets hold at hqpbench's
    level optima, and do not hold at the first reference's (its interior point stops short of
    the reach level's active rows, and the posture level moves with that set)."""
    logging.getLogger("hqpbench").setLevel(logging.ERROR)
    kuka = {k: v for k, v in SOURCES.items() if "kuka" in k}
    stacks = recorded_stacks(2, 1, kuka, rhos=(0.001,))[1::2]
    assert len(stacks) == 4
    for stack in stacks:
        _, ref, margins = algorithm1_literal(stack.levels, with_margins=True)
        sol = HierarchicalSolver(backend="direct").solve(stack.levels)
        assert np.max(np.abs(sol.values - ref) / np.maximum(1.0, np.abs(ref))) > 1e-6
        assert np.min(margins[1:]) >= NO_INTERIOR
        assert algorithm1_polished(stack.levels, min_norm=False) is None
        assert kkt_certified(stack.levels, [r.optimum for r in sol.levels])
        ref_optima = [algorithm1_literal(stack.levels[:k + 1], min_norm=False)[0] for k in range(len(stack.levels))]
        assert not kkt_certified(stack.levels, ref_optima)


def test_the_lexicographic_order_is_decided_by_the_highest_level_that_differs():
    # two levels on x in R^2: level 1 wants x0 = 0, level 2 wants x1 = 3
    levels = [Level(A=[[1.0, 0.0]], b=[0.0], name="top"), Level(A=[[0.0, 1.0]], b=[3.0], name="below")]
    tiny_above, far_below = np.array([1e-5, 3.0]), np.array([0.0, 0.0])  # costs (1e-10, 0) and (0, 9)
    assert lexicographically_worse(levels, tiny_above, far_below)
    assert not lexicographically_worse(levels, far_below, tiny_above)
    below_tie = np.array([1e-7, 3.0])  # a top cost of 1e-14, below TIE: level 2 decides
    assert lexicographically_worse(levels, far_below, below_tie)
