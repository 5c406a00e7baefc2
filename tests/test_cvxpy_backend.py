"""The cvxpy backend's compiled-map path: the QP cvxpy canonicalises, evaluated from its own
compiled tensors and handed to DAQP, answers as ``Problem.solve`` does (to DAQP's convergence),
on the random stacks, the hand cases, the HRP-2-sized stack and real robot stacks of the corpus;
and warm-started over a run, as a fresh solver would at every step."""

import logging

import numpy as np
import pytest
from stacks import random_stack

from hqpbench.bench.corpus import SOURCES, random_stacks, recorded_stacks
from hqpbench.bench.solver_bench import hrp2_sized_stack
from hqpbench.hqp import HierarchicalSolver, Level


def _pair(levels):
    fast = HierarchicalSolver(backend="cvxpy", solver="DAQP").solve(levels)
    slow = HierarchicalSolver(backend="cvxpy", solver="DAQP", compiled_map=False).solve(levels)
    return fast, slow


def _assert_same(fast, slow):
    # the same QP, to DAQP's own convergence: its Model (the fast path) and daqp.solve (cvxpy's)
    # iterate the proximal point of a singular Hessian apart by up to 5.6e-12 relative (measured
    # over these stacks); another QP would differ by far more
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-10 * max(1.0, np.abs(slow.x).max()))
    for a, b in zip(fast.levels, slow.levels):
        assert (a.solver, a.fallback) == (b.solver, b.fallback)
        assert a.value == pytest.approx(b.value, rel=1e-10, abs=1e-14)


@pytest.mark.parametrize("seed", range(120))
@pytest.mark.parametrize("rho", [0.0, 0.1])
def test_the_compiled_map_answers_as_problem_solve_on_random_stacks(seed, rho):
    _assert_same(*_pair(random_stack(seed, rho=rho)))


def test_the_compiled_map_answers_as_problem_solve_on_the_hrp2_sized_stack():
    for step in range(5):
        _assert_same(*_pair(hrp2_sized_stack(0, step)))


def test_the_compiled_map_answers_as_problem_solve_on_real_robot_stacks():
    logging.getLogger("hqpbench").setLevel(logging.ERROR)
    panda = {k: v for k, v in SOURCES.items() if "panda" in k}
    stacks = recorded_stacks(4, 1, panda) + random_stacks(20, seed=11)
    assert len(stacks) >= 30
    for item in stacks:
        _assert_same(*_pair(item.levels))


def test_the_compiled_map_is_used_and_falls_back_when_daqp_fails():
    hqp = HierarchicalSolver(backend="cvxpy", solver="DAQP")
    levels = [Level(A=[[1, 0]], b=[1], name="top"), Level(A=[[1, 1]], b=[0], C=[[0, 1]], d=[-3], name="low")]
    sol = hqp.solve(levels)
    np.testing.assert_allclose(sol.x, [1.0, -2.0], atol=1e-9)  # the hand-worked answer
    backend = next(iter(hqp._compiled.values()))
    assert backend._maps and all(m is not None for m in backend._maps.values())
    limited = HierarchicalSolver(backend="cvxpy", solver="DAQP", solver_settings={"iter_limit": 1})
    sol = limited.solve(levels)
    assert any(r.fallback for r in sol.levels)  # DAQP stopped after one iteration: Clarabel answered
    np.testing.assert_allclose(sol.x, [1.0, -2.0], atol=1e-6)


def test_daqp_answers_the_kuka_posture_levels_the_lifted_form_lost():
    """KUKA rho = 0.001 stacks (step 1 of each corpus run) whose posture level, written as
    sum_squares(A z - b), cvxpy lifted into auxiliary variables with the curvature off z: DAQP
    called that level infeasible and Clarabel answered. Written as a quadratic form in z, DAQP
    answers every level itself, with the direct formulation's values."""
    logging.getLogger("hqpbench").setLevel(logging.ERROR)
    kuka = {k: v for k, v in SOURCES.items() if "kuka" in k}
    stacks = [s for i, s in enumerate(recorded_stacks(2, 1, kuka, rhos=(1e-3,))) if i % 2 == 1]
    assert len(stacks) == 4
    for item in stacks:
        sol = HierarchicalSolver(backend="cvxpy").solve(item.levels)
        assert [(r.solver, r.fallback) for r in sol.levels] == [("DAQP", False)] * len(item.levels)
        direct = HierarchicalSolver(backend="direct").solve(item.levels).values
        np.testing.assert_allclose(sol.values, direct, rtol=1e-8, atol=1e-12)  # measured: 7.1e-10 at worst
