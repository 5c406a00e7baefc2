"""The cascade against answers worked out by hand and against independent formulations."""

import logging

import numpy as np
import pytest
from conftest import CONFIGS
from stacks import random_stack

from hqpbench.bench.reference import algorithm1_literal, level_cost, pinv_cascade
from hqpbench.exceptions import LevelSolveError, SolverNotAvailableError
from hqpbench.hqp import HierarchicalSolver, Level
from hqpbench.hqp import active_set as hqp_active_set

pytestmark = pytest.mark.usefixtures("both_cores")  # every test on both cores (conftest)

CONFIG_IDS = [f"{b}-{s}" for b, s in CONFIGS]


@pytest.fixture(params=list(CONFIGS), ids=CONFIG_IDS)
def config(request):
    backend, solver = request.param
    value_tol, x_tol = CONFIGS[request.param]
    return backend, solver, value_tol, x_tol


def make(config, **kw):
    backend, solver = config[:2]
    return HierarchicalSolver(backend=backend, solver=solver, **kw)


def test_analytic_equality_then_mixed_level(config):
    # hqp_numerics.md item 7: x1 = 1; then x1 + x2 = 0 and x2 <= -3 -> (1, -2)
    sol = make(config).solve([Level(A=[[1, 0]], b=[1]), Level(A=[[1, 1]], b=[0], C=[[0, 1]], d=[-3])])
    np.testing.assert_allclose(sol.x, [1.0, -2.0], atol=config[3])
    assert sol.levels[1].value == pytest.approx(2.0, rel=1e-6)  # residual 1, violation 1
    assert sol.levels[1].violated.tolist() == [0]
    np.testing.assert_allclose(sol.levels[1].slack, [1.0], atol=config[3])


def test_fig4a_common_solutions_priority_does_not_matter(config):
    eq = Level(A=[[1, 1]], b=[1], name="x + y = 1")
    ineq = Level(C=[[1, 0]], d=[0.25], name="x <= 1/4")
    a = make(config).solve([eq, ineq])
    b = make(config).solve([ineq, eq])
    # both orders: min-norm point of {x + y = 1, x <= 1/4} is (1/4, 3/4)
    np.testing.assert_allclose(a.x, [0.25, 0.75], atol=config[3])
    np.testing.assert_allclose(b.x, [0.25, 0.75], atol=config[3])
    assert a.values.max() < 1e-9 and b.values.max() < 1e-9


def test_fig4b_equality_over_inequality(config):
    # x = 0 first; then x >= 1 cannot hold (violated by 1), y >= 0 can
    eq = Level(A=[[1, 0]], b=[0])
    ineq = Level(C=[[-1, 0], [0, -1]], d=[-1, 0])
    sol = make(config).solve([eq, ineq])
    np.testing.assert_allclose(sol.x, [0.0, 0.0], atol=config[3])
    assert sol.levels[1].value == pytest.approx(1.0, rel=1e-6)
    assert sol.levels[1].violated.tolist() == [0]


def test_fig4c_inequality_over_equality(config):
    eq = Level(A=[[1, 0]], b=[0])
    ineq = Level(C=[[-1, 0], [0, -1]], d=[-1, 0])
    sol = make(config).solve([ineq, eq])
    # inside the polytope {x >= 1, y >= 0}, closest to the line x = 0: x = 1
    np.testing.assert_allclose(sol.x, [1.0, 0.0], atol=config[3])
    assert sol.levels[0].value < 1e-9
    assert sol.levels[1].value == pytest.approx(1.0, rel=1e-6)


def test_fig3_prefers_the_point_satisfying_more_inequalities(config):
    # P1: the line y = 0. P2: y >= 1, y >= 1 - x (unit rows), x <= 2. M = (0, 0) and
    # P = (1, 0) are both at Euclidean distance 1 from P2's set; M violates two rows,
    # every point of [1, 2] x {0} violates only y >= 1. Optimal set: x in [1, 2].
    s = 1 / np.sqrt(2)
    line = Level(A=[[0, 1]], b=[0])
    p2 = Level(C=[[0, -1], [-s, -s], [1, 0]], d=[-1, -s, 2])
    sol = make(config).solve([line, p2])
    np.testing.assert_allclose(sol.x, [1.0, 0.0], atol=config[3])  # min-norm point of the set
    assert sol.levels[1].violated.tolist() == [0]
    assert sol.levels[1].value == pytest.approx(1.0, rel=1e-6)
    assert p2.value(np.array([0.0, 0.0])) > sol.levels[1].value + 0.4  # M is worse
    no_min = make(config, min_norm=False).solve([line, p2])
    assert 1.0 - config[3] <= no_min.x[0] <= 2.0 + config[3]


@pytest.mark.parametrize("seed", range(40))
def test_equality_only_equals_recursive_pseudo_inverse(config, seed):
    levels = random_stack(1000 + seed, equality_only=True)
    sol = make(config).solve(levels)
    x_ref = pinv_cascade(levels)
    scale = max(1.0, np.abs(x_ref).max())
    assert np.abs(sol.x - x_ref).max() <= 1e-4 * scale
    for lv, r in zip(levels, sol.levels):
        ref = level_cost(lv, x_ref)
        assert abs(r.value - ref) <= config[2] * max(1.0, ref)


def test_damped_equality_levels_equal_closed_form(config):
    # eq. (49) with rho > 0 and equalities only: each level is a damped least squares in
    # the null space of the levels above (Nakamura & Hanafusa), in closed form
    rng = np.random.default_rng(7)
    n, rho = 6, 0.3
    levels = [Level(A=rng.standard_normal((2, n)), b=rng.standard_normal(2), rho=rho) for _ in range(3)]
    x, P = np.zeros(n), np.eye(n)
    for lv in levels:
        H = P @ (lv.A.T @ lv.A + rho**2 * np.eye(n)) @ P
        u = P @ np.linalg.pinv(H, rcond=1e-12) @ P @ (lv.A.T @ (lv.b - lv.A @ x) - rho**2 * x)
        x = x + u
        P = P - np.linalg.pinv(lv.A @ P, rcond=1e-12) @ (lv.A @ P)
    sol = make(config, min_norm=False).solve(levels)
    np.testing.assert_allclose(sol.x, x, atol=1e-5)


SEEDS = range(200)


@pytest.mark.parametrize("seed", SEEDS)
def test_random_stack_values_equal_lexicographic_optimum(config, seed):
    levels = random_stack(seed)
    _, ref_values = algorithm1_literal(levels)
    sol = make(config).solve(levels)
    tol = config[2]
    for k, (v, ref) in enumerate(zip(sol.values, ref_values)):
        assert abs(v - ref) <= tol * max(1.0, ref), f"level {k}: {v} vs {ref}"


@pytest.mark.parametrize("seed", range(0, 200, 5))
def test_adding_a_lower_level_never_changes_a_higher_one(config, seed):
    levels = random_stack(seed)
    extra = Level(A=np.ones((1, levels[0].n)), b=[10.0], C=-np.eye(levels[0].n), d=-np.ones(levels[0].n))
    short = make(config).solve(levels)
    longer = make(config).solve([*levels, extra])
    tol = config[2]
    for a, b in zip(short.values, longer.values):
        assert abs(a - b) <= tol * max(1.0, a)


@pytest.mark.parametrize("seed", range(0, 200, 4))
def test_final_point_keeps_every_level_optimal(config, seed):
    # the min-norm step must stay inside the last optimal set: every level's cost at the
    # final x equals its value at its own optimum
    levels = random_stack(seed)
    sol = make(config).solve(levels)
    for lv, r in zip(levels, sol.levels):
        assert lv.value(sol.x) <= r.value + config[2] * max(1.0, r.value) + 1e-7


def test_compiled_once_per_shape_and_reused():
    hqp = HierarchicalSolver(backend="cvxpy")
    a = random_stack(3)
    hqp.solve(a)
    backend = hqp.backend_for((a[0].n, tuple((lv.m_eq, lv.m_in) for lv in a)))
    moved = [Level(A=lv.A * 1.1, b=lv.b, C=lv.C, d=lv.d, rho=lv.rho) for lv in a]
    hqp.solve(moved)
    assert len(hqp._compiled) == 1
    assert hqp.backend_for((a[0].n, tuple((lv.m_eq, lv.m_in) for lv in a))) is backend


@pytest.mark.parametrize("backend, solver", [("cvxpy", "OSQP"), ("direct", "osqp")])
def test_other_solvers_are_selectable_and_solve_the_hand_case(backend, solver):
    sol = HierarchicalSolver(backend=backend, solver=solver, fallback=None).solve(
        [Level(A=[[1, 0]], b=[1]), Level(A=[[1, 1]], b=[0], C=[[0, 1]], d=[-3])])
    assert sol.solver.lower() == solver.lower()
    np.testing.assert_allclose(sol.x, [1.0, -2.0], atol=1e-5)


def test_both_backends_same_answer_on_hand_cases():
    stacks = [
        [Level(A=[[1, 0]], b=[1]), Level(A=[[1, 1]], b=[0], C=[[0, 1]], d=[-3])],
        [Level(C=[[-1, 0], [0, -1]], d=[-1, 0]), Level(A=[[1, 0]], b=[0])],
    ]
    for st in stacks:
        a = HierarchicalSolver(backend="cvxpy").solve(st)
        b = HierarchicalSolver(backend="direct").solve(st)
        np.testing.assert_allclose(a.x, b.x, atol=1e-5)


def test_unknown_backend_and_solver_list_the_valid_ones():
    with pytest.raises(SolverNotAvailableError, match="valid backends: compiled, cvxpy, daqp-h, direct"):
        HierarchicalSolver(backend="nope")
    with pytest.raises(SolverNotAvailableError, match="installed: .*CLARABEL"):
        HierarchicalSolver(backend="cvxpy", solver="NOPE").solve([Level(A=[[1.0]], b=[1.0])])
    with pytest.raises(SolverNotAvailableError, match="valid: clarabel, daqp, osqp"):
        HierarchicalSolver(backend="direct", solver="nope").solve([Level(A=[[1.0]], b=[1.0])])


@pytest.mark.parametrize("backend, solver", [("cvxpy", "OSQP"), ("direct", "daqp")])
def test_failed_level_raises_with_level_status_and_data(backend, solver, monkeypatch):
    hqp = HierarchicalSolver(backend=backend, solver=solver, fallback=None)
    levels = [Level(A=[[1.0, 0.0]], b=[1.0], name="top")]
    compiled = hqp.backend_for((2, ((1, 0),)))
    if backend == "cvxpy":
        # an iteration limit of 1 is a real failure of OSQP, not a mock
        compiled._settings["OSQP"] = {"max_iter": 1, "eps_abs": 1e-12, "eps_rel": 1e-12}
        compiled.accept_inaccurate = False
    else:
        compiled._impl.settings["iter_limit"] = 0
        levels = [Level(C=[[1.0, 0.0], [-1.0, 0.0], [0, 1], [0, -1]], d=[-1, -1, -1, -1], name="top")]
        hqp = HierarchicalSolver(backend=backend, solver=solver, fallback=None)
        compiled = hqp.backend_for((2, ((0, 4),)))
        compiled._impl.settings["iter_limit"] = 1
    with pytest.raises(LevelSolveError) as err:
        hqp.solve(levels)
    e = err.value
    assert e.level_index == 0 and e.level_name == "top"
    assert e.status and e.data
    assert "level 0 ('top')" in str(e)


@pytest.mark.parametrize("seed", range(0, 200, 10))
def test_direct_soft_rows_equal_explicit_slack_variables(seed):
    """DAQP's soft constraints (weight 1) are the level's slack term: same level values as the
    explicit (w, x) QP, two formulations of eq. (49)-(50)."""
    levels = random_stack(seed)
    soft = HierarchicalSolver(backend="direct", soft_rows=True).solve(levels)
    explicit = HierarchicalSolver(backend="direct", soft_rows=False).solve(levels)
    for a, b in zip(soft.values, explicit.values):
        assert abs(a - b) <= 1e-4 * max(1.0, b)


def test_a_broken_solver_interface_is_a_level_solve_error(monkeypatch):
    """A TypeError from inside cvxpy's solver interface (a version mismatch, as cvxpy 1.9 with
    proxsuite 0.8) is reported as the level's failure, after the fallback, never leaked."""
    import cvxpy as cp

    def broken(self, *args, **kwargs):
        raise TypeError("update(): incompatible function arguments\nsecond line")

    monkeypatch.setattr(cp.Problem, "solve", broken)
    with pytest.raises(LevelSolveError, match=r"level 0 \('a'\).*solver_error: TypeError: update\(\): incompatible "
                                              r"function arguments'$"):
        HierarchicalSolver(backend="cvxpy", compiled_map=False, fallback=None).solve(
            [Level(A=[[1.0, 0.0]], b=[1.0], name="a")])
    # with the fallbacks, the cascade's own active-set method answers (it needs no solver)
    sol = HierarchicalSolver(backend="cvxpy", compiled_map=False).solve([Level(A=[[1.0, 0.0]], b=[1.0], name="a")])
    assert sol.levels[0].solver == "active-set" and np.allclose(sol.x, [1.0, 0.0])
    monkeypatch.setattr(hqp_active_set, "solve", lambda qp: (None, None, "refused by the test"))
    # the compiled-map path calls DAQP itself (a kept daqp.Model): broken there, the fallbacks
    # (through cvxpy) say so too
    import daqp

    class BrokenModel:
        setup = broken

    monkeypatch.setattr(daqp, "Model", BrokenModel)
    with pytest.raises(LevelSolveError, match=r"DAQP: solver_error: TypeError: update\(\): incompatible function "
                                              r"arguments; active-set: refused by the test; "
                                              r"CLARABEL: solver_error: TypeError"):
        HierarchicalSolver(backend="cvxpy").solve([Level(A=[[1.0, 0.0]], b=[1.0], name="a")])


def test_a_failed_daqp_level_is_solved_by_the_fallbacks_in_order(caplog, monkeypatch):
    """DAQP stopped after one iteration is a real failure; Clarabel, the first fallback, then
    solves the level, and the answer is the hand-worked one. Without fallbacks it raises."""
    levels = [Level(A=[[1, 0]], b=[1], name="top"), Level(A=[[1, 1]], b=[0], C=[[0, 1]], d=[-3], name="low")]
    settings = {"iter_limit": 1}
    with pytest.raises(LevelSolveError, match="could not be solved by DAQP"):
        HierarchicalSolver(backend="cvxpy", solver="DAQP", fallback=None, solver_settings=settings).solve(levels)
    caplog.set_level(logging.WARNING, logger="hqpbench")
    sol = HierarchicalSolver(backend="cvxpy", solver="DAQP", solver_settings=settings).solve(levels)
    np.testing.assert_allclose(sol.x, [1.0, -2.0], atol=1e-9)  # the active-set method is exact
    assert "level 0 (top): DAQP: user_limit; active-set answered" in caplog.text
    assert "DAQP: DAQP:" not in caplog.text  # what the primary said, with its name once
    # without the active-set method, Clarabel answers, and its answer is checked before it is taken
    caplog.clear()
    monkeypatch.setattr(hqp_active_set, "solve", lambda qp: (None, None, "refused by the test"))
    sol = HierarchicalSolver(backend="cvxpy", solver="DAQP", solver_settings=settings).solve(levels)
    np.testing.assert_allclose(sol.x, [1.0, -2.0], atol=1e-6)
    assert "active-set: refused by the test; CLARABEL answered" in caplog.text


def test_when_every_fallback_fails_the_error_names_each_solver_and_its_status(monkeypatch):
    monkeypatch.setattr(hqp_active_set, "solve", lambda qp: (None, None, "refused by the test"))
    hqp = HierarchicalSolver(backend="cvxpy", solver="DAQP", fallback=["OSQP"],
                             solver_settings={"iter_limit": 1})
    compiled = hqp.backend_for((2, ((1, 0), (1, 1))))
    compiled._settings["OSQP"] = {"max_iter": 1, "eps_abs": 1e-12, "eps_rel": 1e-12}  # a real OSQP failure
    compiled.accept_inaccurate = False
    levels = [Level(A=[[1, 0]], b=[1], name="top"), Level(A=[[1, 1]], b=[0], C=[[0, 1]], d=[-3], name="low")]
    with pytest.raises(LevelSolveError) as err:
        hqp.solve(levels)
    assert err.value.status.startswith("DAQP: ") and "; active-set: refused by the test; OSQP: " in err.value.status


def test_fallbacks_can_be_named_and_must_be_installed():
    hqp = HierarchicalSolver(backend="cvxpy", solver="DAQP", fallback=["osqp"])
    backend = hqp.backend_for((1, ((1, 0),)))
    assert backend.fallbacks == ("OSQP",)
    with pytest.raises(SolverNotAvailableError, match="fallback solver 'NOPE' is not installed"):
        HierarchicalSolver(backend="cvxpy", fallback="nope").solve([Level(A=[[1.0]], b=[1.0])])


def test_both_backends_give_the_same_x_on_the_hrp2_sized_stack():
    """With rho > 0 below level 1 and the min-norm step the solution is unique, so the two
    formulations must give the same x, step after step (measured: 2e-11)."""
    from hqpbench.bench.solver_bench import hrp2_sized_stack

    cv, di = HierarchicalSolver(backend="cvxpy"), HierarchicalSolver(backend="direct")
    for step in range(0, 40, 4):
        levels = hrp2_sized_stack(0, step)
        np.testing.assert_allclose(cv.solve(levels).x, di.solve(levels).x, atol=1e-7)


def test_scaled_stacks_have_the_stated_sizes_and_are_solved_alike():
    """The stacks of ``hqpbench bench scaling``: per humanoid 34 variables, 12 equalities and 56
    joint-limit rows; both backends give the same x."""
    from hqpbench.bench.scaling import scaled_stack

    stack = scaled_stack(humanoids=2, collisions=100, levels=4)
    assert stack[0].n == 68 and stack[0].m_eq == 24 and stack[0].m_in == 112 + 100 and len(stack) == 4
    a = HierarchicalSolver(backend="cvxpy").solve(stack).x
    b = HierarchicalSolver(backend="direct").solve(stack).x
    np.testing.assert_allclose(a, b, atol=1e-7)
    # the largest collision study still leaves every level something to choose, so that it
    # times the levels' QPs and not a cascade pinned by its first level
    widest = HierarchicalSolver(backend="direct").solve(scaled_stack(collisions=300))
    assert all(r.solver == "daqp" for r in widest.levels), [r.solver for r in widest.levels]


def test_errors_with_their_own_arguments_survive_pickling():
    """A process pool sends a worker's exception back pickled; these two once failed to unpickle
    (their constructors take more than a message), which broke the pool instead of the run."""
    import pickle

    from hqpbench.exceptions import InputFileError, LevelSolveError

    for exc in (InputFileError("a.yaml", "levels[0].rho", "expected a number >= 0"),
                LevelSolveError(1, "gaze", "infeasible", "daqp", {"H": [1.0]})):
        again = pickle.loads(pickle.dumps(exc))
        assert type(again) is type(exc) and str(again) == str(exc) and vars(again) == vars(exc)


@pytest.mark.parametrize("backend", ["cvxpy", "direct"])
def test_a_row_violated_by_a_regularised_level_is_frozen_as_algorithm_1_says(backend):
    """Level 1: x1 = 0 and x2 <= -1 with rho = 0.5, so that (eq. 49) x2* minimises
    (x2 + 1)^2 + 0.25 x2^2: x2* = -0.8, the row violated by 0.2. Level 2 wants x2 = -3, which
    would reduce that violation. Algorithm 1 freezes the row (c x = c x*, lines 17-19): x2 stays
    -0.8 and level 2 is left (−0.8 + 3)^2 = 4.84. Keeping it as c x <= c x* instead would let
    level 2 reach 0."""
    levels = [Level(A=[[1.0, 0.0]], b=[0.0], C=[[0.0, 1.0]], d=[-1.0], rho=0.5, name="regularised"),
              Level(A=[[0.0, 1.0]], b=[-3.0], name="lower")]
    sol = HierarchicalSolver(backend=backend).solve(levels)
    np.testing.assert_allclose(sol.x, [0.0, -0.8], atol=1e-7)
    assert sol.values[1] == pytest.approx(2.2**2, rel=1e-7)
    ref = algorithm1_literal(levels)[1]
    np.testing.assert_allclose(sol.values, ref, rtol=1e-6)



def _low_rank_rows(rng, m, p, spread):
    """m x p rows with singular values 1 and log-uniform down to 10**-spread (numpy's SVD is the judge)."""
    U, _ = np.linalg.qr(rng.standard_normal((m, m)))
    V, _ = np.linalg.qr(rng.standard_normal((p, m)))
    s = np.sort(10.0 ** rng.uniform(-spread, 0.0, m))[::-1]
    s[0] = 1.0
    return (U * s) @ V.T


@pytest.mark.parametrize("spread", [4, 12, 18])
def test_split_rank_decides_the_svds_rank_and_returns_an_orthonormal_null_space(spread):
    # singular values spread across ZERO_ROW (1e-10): the pivoted-QR path must either certify
    # numpy's SVD rank or give way to the SVD, never decide another rank
    from hqpbench.hqp.solver import ZERO_ROW, split_rank

    rng = np.random.default_rng(spread)
    decided = []
    for _ in range(300):
        m = int(rng.integers(1, 14))
        p = int(rng.integers(m, 36))
        A = _low_rank_rows(rng, m, p, spread)
        scale = float(np.linalg.norm(A))
        tol = ZERO_ROW * max(1.0, scale)
        s = np.linalg.svd(A, compute_uv=False)
        rank = int(np.count_nonzero(s > tol))
        clean, null = split_rank(A, scale)
        assert null.shape == (p, p - rank)
        np.testing.assert_allclose(null.T @ null, np.eye(p - rank), atol=1e-12)
        assert np.abs(clean @ null).max(initial=0.0) < 1e-12
        # what is removed is below the threshold in every dropped direction
        assert np.linalg.norm(clean - A) <= np.sqrt(max(1, m - rank)) * tol + 1e-13
        if rank == m:
            assert np.array_equal(clean, A)
        decided.append(rank)
    assert min(decided) < max(decided)  # the sample has rank deficient and full rank cases alike


@pytest.mark.parametrize("min_norm", [True, False])
def test_solution_x_is_read_only_and_reports_describe_the_solves_x(min_norm):
    # the reports compute their residuals when read: they must still describe the solve's x
    A, b = np.array([[1.0, 0.0]]), np.array([1.0])
    C, d = np.array([[0.0, 1.0]]), np.array([-2.0])  # x1 <= -2
    sol = HierarchicalSolver(backend="direct", min_norm=min_norm).solve([Level(A=A, b=b, C=C, d=d, name="L")])
    expected_residual = A @ sol.x - b
    expected_violated = np.flatnonzero(C @ sol.x - d > 1e-7)
    value = float(np.sum((A @ sol.x - b) ** 2) + np.sum(np.maximum(C @ sol.x - d, 0.0) ** 2))
    with pytest.raises(ValueError, match="read-only"):
        sol.x[:] *= 10.0
    scaled = sol.x * 10.0  # what a control loop does instead (qdot * dt): a new array
    assert scaled is not sol.x
    with pytest.raises(AttributeError):  # dataclasses.FrozenInstanceError
        sol.x = scaled
    report = sol.levels[0]
    np.testing.assert_allclose(report.equality_residual, expected_residual, atol=1e-12)
    np.testing.assert_array_equal(report.violated, expected_violated)
    assert report.value == pytest.approx(value, abs=1e-12)


@pytest.mark.parametrize("backend", ["direct", "cvxpy"])
def test_a_level_qp_without_rows_keeps_the_linear_term_of_its_regularisation(backend):
    # the backend contract (base.LevelQP): minimise ||A z - b||^2 + rho^2 ||z||^2 + q'z, where
    # q = 2 rho^2 Z'x0 carries the part of rho^2 ||x0 + Z z||^2 that z changes; against the
    # normal equations (A'A + rho^2 I) z = A'b - q / 2
    from hqpbench.hqp.backends.base import LevelQP

    rng = np.random.default_rng(3)
    p, rho = 5, 0.5
    A, b, q = rng.standard_normal((2, p)), rng.standard_normal(2), rng.standard_normal(p)
    qp = LevelQP(A=A, b=b, C=np.zeros((0, p)), d=np.zeros(0), G=np.zeros((0, p)), g=np.zeros(0), rho=rho, q=q)
    solver = HierarchicalSolver(backend=backend)
    z = solver.backend_for((p, ((2, 0),))).solve_qp(1, "free", qp).z
    expected = np.linalg.solve(A.T @ A + rho**2 * np.eye(p), A.T @ b - q / 2)
    np.testing.assert_allclose(z, expected, atol=1e-9)


@pytest.mark.parametrize("backend", ["direct", "cvxpy"])
def test_a_warm_solver_answers_as_a_fresh_one_step_after_step(backend):
    # both backends keep DAQP's working set of each level from one control step to the next;
    # on well-posed stacks (the HRP-2-sized loop, recorded Panda and KUKA steps at rho = 0.1)
    # the answers are those of a solver that starts cold at every step
    from hqpbench.bench.corpus import SOURCES, recorded_stacks
    from hqpbench.bench.solver_bench import hrp2_sized_stack

    logging.getLogger("hqpbench").setLevel(logging.ERROR)
    arms = {k: v for k, v in SOURCES.items() if v[0] in ("panda", "kuka_iiwa")}
    stacks = [hrp2_sized_stack(0, step) for step in range(30)]
    stacks += [item.levels for item in recorded_stacks(4, 1, arms, rhos=(0.1,))]
    assert len(stacks) >= 60
    warm = HierarchicalSolver(backend=backend)
    for levels in stacks:
        a, b = warm.solve(levels), HierarchicalSolver(backend=backend).solve(levels)
        np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9 * max(1.0, np.abs(b.x).max()))
        np.testing.assert_allclose(a.values, b.values, rtol=1e-9, atol=1e-14)


class _NaNModel:
    """A warm daqp.Model gone wrong as measured on a Panda run: exit flag 1 and NaN in x."""

    def update(self, **_):
        return 0

    def solve(self):
        return np.full(1, np.nan), 0.0, 1, {}


@pytest.mark.parametrize("backend", ["direct", "cvxpy"])
def test_a_warm_start_that_returns_nan_is_solved_again_from_a_fresh_model(backend, both_cores):
    from hqpbench.bench.solver_bench import hrp2_sized_stack

    if both_cores == "compiled" and backend == "direct":
        pytest.skip("breaks the Python path's daqp.Model objects, which the compiled core does not use")

    hqp = HierarchicalSolver(backend=backend)
    hqp.solve(hrp2_sized_stack(0, 0))
    compiled = next(iter(hqp._compiled.values()))
    if backend == "direct":
        stores = [compiled._impl.models, compiled._impl.plain]
        broken = sum(len(s) for s in stores)
        for store in stores:
            for key, (_, shape) in list(store.items()):
                store[key] = (_NaNModel(), shape)
    else:
        maps = [m for m in compiled._maps.values() if m is not None and m.model is not None]
        broken = len(maps)
        for fast in maps:
            fast.model = _NaNModel()
    assert broken >= 3  # every level of the stack had a warm model to break
    levels = hrp2_sized_stack(0, 1)
    sol, fresh = hqp.solve(levels), HierarchicalSolver(backend=backend).solve(levels)
    assert sol.fallbacks == 0
    np.testing.assert_allclose(sol.x, fresh.x, rtol=0, atol=1e-9 * max(1.0, np.abs(fresh.x).max()))
