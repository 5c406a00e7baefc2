"""The solver as a library: what a user's script relies on (keyword checks, the fallback
chain, the exported errors, active sets and multipliers, read-only results, shapes, types)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hqpbench.exceptions as exceptions
from hqpbench import hqp
from hqpbench.hqp import HierarchicalSolver, InvalidStackError, Level, LevelSolveError, SolverNotAvailableError

pytestmark = pytest.mark.usefixtures("both_cores")  # every test on both cores (conftest)

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("backend", ["direct", "cvxpy"])
@pytest.mark.parametrize("name", ["fallbak", "frobnicate", "warmstart"])
def test_a_misspelt_keyword_is_a_type_error_naming_the_valid_ones(backend, name):
    with pytest.raises(TypeError, match=f"unexpected keyword argument '{name}' for backend '{backend}'; valid: "
                                        "backend, solver, min_norm, violation_tol, band, .*fallback"):
        HierarchicalSolver(backend=backend, **{name: 3})
    with pytest.raises(TypeError, match=name):
        hqp.solve([Level(A=np.eye(2), b=[1, 2])], backend=backend, **{name: None})


def test_each_backend_takes_its_own_options():
    HierarchicalSolver(backend="direct", warm_start=False, soft_rows=False, fallback=None, solver_settings={})
    HierarchicalSolver(backend="cvxpy", accept_inaccurate=False, compiled_map=False, fallback="OSQP")
    with pytest.raises(TypeError, match="'warm_start' for backend 'cvxpy'"):
        HierarchicalSolver(backend="cvxpy", warm_start=False)


def _stack():
    """Level 1: x = (1, 2) wanted; level 2: x0 + x1 <= 0.5, in conflict with it."""
    return [Level(A=np.eye(2), b=[1.0, 2.0], name="a"), Level(C=[[1.0, 1.0]], d=[0.5], name="b")]


def test_any_primary_solver_gets_the_fallback_chain():
    """SCS (through cvxpy) fails on a level without inequality rows; the chain answers, and
    says who did (on main the level raised LevelSolveError)."""
    solver = HierarchicalSolver(backend="cvxpy", solver="SCS")
    sol = solver.solve(_stack())
    np.testing.assert_allclose(sol.x, [1.0, 2.0], atol=1e-6)
    assert solver.backend_for(hqp.stack.stack_shape(hqp.validate_stack(_stack()))).fallbacks == \
        ("DAQP", "CLARABEL", "OSQP")
    assert sol.levels[0].fallback and sol.levels[0].solver == "active-set"  # the cascade's own, first
    direct = HierarchicalSolver(backend="direct", solver="osqp")
    assert direct.backend_for(hqp.stack.stack_shape(hqp.validate_stack(_stack()))).fallbacks == ("daqp", "clarabel")
    with pytest.raises(LevelSolveError):  # and None means none
        HierarchicalSolver(backend="cvxpy", solver="SCS", fallback=None).solve(_stack())


def test_the_errors_are_exported_from_the_package():
    for name in ("HQPBenchError", "InvalidStackError", "LevelSolveError", "SolverNotAvailableError"):
        assert getattr(hqp, name) is getattr(exceptions, name)
        assert name in hqp.__all__
    with pytest.raises(SolverNotAvailableError):
        HierarchicalSolver(backend="nope")


def test_active_set_and_multipliers_in_closed_form():
    """min ||x - (1, 2)||^2 + w^2 s.t. x0 + x1 - w <= 0.5: by symmetry x = (1, 2) - t (1, 1)
    with w = 2.5 - 2t, and d/dt [2 t^2 + (2.5 - 2t)^2] = 0 gives t = 5/6: w = 5/6, lambda = 5/3."""
    levels = [Level(A=np.eye(2), b=[1.0, 2.0], C=[[1.0, 1.0], [1.0, 0.0]], d=[0.5, 5.0], name="one")]
    report = HierarchicalSolver(backend="direct").solve(levels).levels[0]
    np.testing.assert_allclose(report.optimum, [1 - 5 / 6, 2 - 5 / 6], atol=1e-9)
    np.testing.assert_allclose(report.multipliers, [5 / 3, 0.0], atol=1e-9)
    assert report.active.tolist() == [0]  # row 1 (x0 <= 5) is met strictly
    data = report.as_dict()
    assert data["active"] == [0] and data["multipliers"] == pytest.approx([5 / 3, 0.0], abs=1e-9)


def _total(level: Level, x: np.ndarray) -> float:
    return level.value(x) + level.rho ** 2 * float(x @ x)


@pytest.mark.parametrize("backend", ["direct", "cvxpy"])
def test_multipliers_are_the_sensitivity_of_the_level_cost_to_its_bounds(backend):
    """Finite differences of the level's optimal cost in d_i, the levels above held, against
    -lambda_i (a second formulation: only the cost, never the solver's duals)."""
    rng = np.random.default_rng(7)
    n = 6
    top = Level(A=rng.standard_normal((2, n)), b=rng.standard_normal(2), C=rng.standard_normal((3, n)),
                d=np.abs(rng.standard_normal(3)), name="top", rho=0.01)
    C, d = rng.standard_normal((5, n)), rng.standard_normal(5) - 1.0  # conflicting rows: some violated
    A, b = rng.standard_normal((1, n)), rng.standard_normal(1)
    below = Level(A=A, b=b, C=C, d=d, name="below", rho=0.01)
    solver = HierarchicalSolver(backend=backend, min_norm=False)
    report = solver.solve([top, below]).levels[1]
    assert (report.multipliers > 1e-3).sum() >= 2, "the case must have violated rows to test"
    h = 1e-5
    for i in range(len(d)):
        costs = []
        for sign in (1, -1):
            moved = Level(A=A, b=b, C=C, d=d + sign * h * np.eye(len(d))[i], name="below", rho=0.01)
            solver.reset()
            costs.append(_total(moved, solver.solve([top, moved]).levels[1].optimum))
        derivative = (costs[0] - costs[1]) / (2 * h)
        assert derivative == pytest.approx(-report.multipliers[i], abs=1e-4), i
        if report.multipliers[i] > 1e-6:  # a row with a multiplier binds (or is violated)
            assert i in report.active, i


def test_results_are_read_only():
    sol = HierarchicalSolver(backend="direct").solve(_stack())
    for arr in (sol.x, sol.levels[1].slack, sol.levels[1].multipliers, sol.levels[0].optimum):
        with pytest.raises(ValueError, match="read-only"):
            arr[...] = 0.0
    assert isinstance(sol.levels, tuple)
    with pytest.raises(AttributeError):
        sol.x = np.zeros(2)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"A": [1.0, 0.0], "b": [1.0]}, r"A must be a 2-D matrix \(rows, n\), got shape \(2,\): write one row as"),
    ({"A": np.eye(2), "b": np.ones((2, 1))}, r"b must be a vector of shape \(rows,\), got shape \(2, 1\)"),
    ({"C": [1.0, 1.0], "d": [1.0]}, "C must be a 2-D matrix"),
    ({"C": np.eye(2), "d": [[1.0], [2.0]]}, r"d must be a vector of shape \(rows,\), got shape \(2, 1\)"),
])
def test_shapes_are_checked_not_guessed(kwargs, message):
    with pytest.raises(InvalidStackError, match=message):
        Level(**kwargs)


def test_violation_tol_is_checked():
    with pytest.raises(InvalidStackError, match="violation_tol"):
        HierarchicalSolver(violation_tol=-1)


def test_violated_uses_the_documented_threshold():
    """c x - d > tol max(1, |d|): a row off by 0.5 tol is satisfied, by 2 tol violated."""
    tol = 1e-7
    for off, violated in ((0.5 * tol, []), (2 * tol, [0])):
        # x = 1 exactly (level 1); row x <= 1 - off at |d| ~ 1
        levels = [Level(A=[[1.0]], b=[1.0], name="pin"), Level(C=[[1.0]], d=[1.0 - off], name="row")]
        report = HierarchicalSolver(backend="direct", violation_tol=tol).solve(levels).levels[1]
        assert report.violated.tolist() == violated


def test_the_package_is_typed():
    assert (ROOT / "hqpbench" / "py.typed").is_file()
    out = subprocess.run([sys.executable, "-m", "mypy", "hqpbench/hqp"], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr


def test_solve_takes_a_stack_whose_levels_have_no_rows(tmp_path):
    path = tmp_path / "rowless.json"
    path.write_text(json.dumps({"n": 3, "levels": [{"name": "nothing"}, {"name": "still nothing", "rho": 0.1}]}))
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "solve", str(path), "--json"], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["x"] == [0.0, 0.0, 0.0]
    np.testing.assert_array_equal(hqp.solve([Level(name="empty")], n=2, backend="direct").x, [0.0, 0.0])


@pytest.mark.parametrize("backend", ["cvxpy", "direct", "compiled", "daqp-h"])
def test_a_solver_that_is_not_there_is_refused_when_the_solver_is_made(backend):
    """As docs/solver.md shows: at construction, not at the first solve; the message names the
    backend it came from."""
    with pytest.raises(SolverNotAvailableError, match="gurobi|GUROBI") as caught:
        HierarchicalSolver(backend=backend, solver="gurobi")
    assert backend in str(caught.value) or (backend == "cvxpy" and "cvxpy" in str(caught.value))
    with pytest.raises(SolverNotAvailableError):
        HierarchicalSolver(backend="direct", fallback=["nosuchsolver"])
