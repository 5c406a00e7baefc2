"""Scores computed by hand: level values, verdicts at each tier, shifted geometric means and
performance profiles."""

import math

import numpy as np
import pytest

from hqpbench.benchmark.problem import Problem
from hqpbench.benchmark.scoring import TIERS, errors, performance_profile, shifted_geometric_mean, summarize, verdict
from hqpbench.hqp import Level

# level 1: x1 = 1; level 2: x1 + x2 = 0 and x2 <= -3; the cascade gives (1, -2), values (0, 2)
LEVELS = (Level(A=[[1.0, 0.0]], b=[1.0], name="x1 = 1"), Level(A=[[1.0, 1.0]], b=[0.0], C=[[0.0, 1.0]], d=[-3.0]))
PROBLEM = Problem("analytic", LEVELS, np.array([1.0, -2.0]), np.array([0.0, 2.0]), None, "closed form")


def row(x, seconds=1e-3, status="solved", solver="s", problem="analytic", solves="hqp"):
    return {"set": "t", "problem": problem, "solver": solver, "mode": "cold", "status": status, "seconds": seconds,
            "x": None if x is None else list(x), "solves": solves}


def test_errors_are_the_level_values_and_the_first_levels_rows_at_x():
    x = np.array([1.0 + 1e-4, -2.0])  # level 1 off by 1e-4; level 2: (x1 + x2)^2 + (x2 + 3)^2
    err, hard = errors(row(x), PROBLEM)
    v2 = (1e-4 - 1.0) ** 2 + 1.0
    assert err == pytest.approx(abs(v2 - 2.0) / 2.0, rel=1e-9)
    assert hard == pytest.approx(1e-4, rel=1e-9)


def test_verdicts_follow_the_tiers():
    x = np.array([1.0 + 1e-5, -2.0])  # errors about 1e-5
    assert verdict(row(x), PROBLEM, TIERS["low"]) == "success"
    assert verdict(row(x), PROBLEM, TIERS["default"]) == "inaccurate"
    assert verdict(row(None, status="timeout"), PROBLEM, TIERS["low"]) == "timeout"
    uncertified = Problem("u", LEVELS, None, None, None, "none")
    assert verdict(row([1.0, -2.0]), uncertified, 1e-3) == "uncertified"
    ridge = Problem("r", (Level(A=[[1.0, 0.0]], b=[1.0], rho=0.1), LEVELS[1]), np.zeros(2), np.zeros(2), None, "kkt")
    assert verdict(row([1.0, -2.0], solves="rho = 0 only"), ridge, 1e-3) == "different problem"


def test_the_shifted_geometric_mean_by_hand():
    values = [1e-3, 4e-3, 16e-3]
    s = 1e-3
    expected = math.exp((math.log(2e-3) + math.log(5e-3) + math.log(17e-3)) / 3) - s
    assert shifted_geometric_mean(values, s) == pytest.approx(expected, rel=1e-12)
    assert shifted_geometric_mean([7.0, 7.0], 1.0) == pytest.approx(7.0)


def test_a_solver_twice_as_slow_has_the_profile_shifted_by_log_2():
    rng = np.random.default_rng(0)
    fast = list(rng.uniform(1e-4, 1e-2, 50))
    other = list(np.array(fast) * rng.uniform(0.5, 4.0, 50))
    taus = np.logspace(0, 3, 40, base=2.0)
    base = performance_profile({"fast": fast, "other": other}, taus)
    doubled = performance_profile({"fast": [2 * t for t in fast], "other": other, "ref": fast}, taus)
    halved = performance_profile({"fast": fast, "other": other, "ref": fast}, taus / 2.0)
    # against the unchanged solvers, "fast" twice as slow at tau reaches what it reached at tau / 2
    assert doubled["fast"] == pytest.approx(halved["fast"])
    assert base["fast"][0] >= base["other"][0]
    failed = performance_profile({"a": [1.0, math.inf], "b": [2.0, 1.0]}, [1.0, 2.0])
    assert failed == {"a": [0.5, 0.5], "b": [0.5, 1.0]}


def test_the_summary_of_a_fake_solver_with_known_errors_and_times():
    problems = {("t", "analytic"): PROBLEM}
    rows = [row([1.0, -2.0], seconds=2e-3, solver="exact"),
            row([1.0 + 1e-5, -2.0], seconds=1e-3, solver="rough"),
            row(None, seconds=None, status="crashed", solver="broken")]
    lines = {line["solver"]: line for line in summarize(rows, problems, "default", time_limit=1.0)}
    assert lines["exact"]["success_high"] == 1.0 and lines["rough"]["success_low"] == 1.0
    assert lines["rough"]["success_default"] == 0.0 and lines["broken"]["success_low"] == 0.0
    assert lines["broken"]["n_crashed"] == 1
    # the rough answer fails the default tier: its time counts at the limit
    assert lines["rough"]["sgm_time"] == pytest.approx(1.0)
    assert lines["exact"]["sgm_time"] == pytest.approx(2e-3)
    assert lines["exact"]["sgm_time_rel"] == 1.0 and lines["rough"]["sgm_time_rel"] == pytest.approx(1.0 / 2e-3)


def test_a_point_better_below_but_off_within_the_tier_above_is_traded():
    # level 2 gives up 1e-7 (within the default tier) and level 3 gains 1: traded, not a success
    levels = (Level(C=[[1.0, 0.0, 0.0]], d=[1.0]), Level(A=[[0.0, 1.0, 0.0]], b=[1.0]),
              Level(A=[[0.0, 0.0, 1.0]], b=[2.0]))
    p = Problem("t", levels, np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 4.0]), None, "kkt")
    better_below = [0.0, 1.0 + 3e-4, 1.0]  # level 2: (3e-4)^2 = 9e-8; level 3: 1
    assert verdict(row(better_below), p, TIERS["default"]) == "traded"
    assert verdict(row(better_below), p, TIERS["low"]) == "traded"
    worse_below = [0.0, 1.0, -0.5]  # level 3: 6.25, worse than 4
    assert verdict(row(worse_below), p, TIERS["default"]) == "inaccurate"
    off_above = [0.0, 1.1, 1.0]  # level 2 off by 0.01, beyond the tier: inaccurate whatever comes below
    assert verdict(row(off_above), p, TIERS["default"]) == "inaccurate"


def test_daqps_hierarchical_solve_is_the_reference_where_no_level_trades():
    """DAQP's hierarchical solve on the rho = 0 closed forms whose rows are independent: the
    certified values within 1e-6; on a stack with rho > 0 it solves another problem."""
    from hqpbench.benchmark.entrants import DaqpHierarchical
    from hqpbench.benchmark.problem import load_set
    from hqpbench.benchmark.scoring import level_values

    checked = 0
    for p in load_set("closed_form"):
        if any(lv.rho for lv in p.levels):
            assert verdict(row(DaqpHierarchical().solve(p.levels), solves=DaqpHierarchical.solves), p,
                           TIERS["default"]) == "different problem"
        elif "dependent" not in p.tags:
            values = level_values(p.levels, DaqpHierarchical().solve(p.levels))
            assert np.allclose(values, p.values, rtol=1e-6, atol=1e-6), p.name
            checked += 1
    assert checked >= 12
