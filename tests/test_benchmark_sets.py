"""The shipped sets: rebuilt from their seeds they are the shipped arrays, and every certified
reference passes an optimality check written here independently of the certificate's code
(its own sets, multipliers found by a linear program instead of NNLS)."""

import numpy as np
import pytest
from scipy.optimize import linprog

from hqpbench.benchmark.problem import load_set, read_index
from hqpbench.benchmark.sets import compare

MET = 1e-7  # relative room of a row counted as met when handing a set down (Algorithm 1's threshold)


def _set_below(levels, optima, n):
    E, e, G, g = [], [], [], []
    for lv, x in zip(levels, optima):
        E += list(lv.A)
        e += list(lv.A @ x)
        for c, dj in zip(lv.C, lv.d):
            if c @ x <= dj + MET * max(1.0, abs(dj)):
                G.append(c)
                g.append(dj)
            else:
                E.append(c)
                e.append(c @ x)
    return (np.array(E).reshape(-1, n), np.array(e), np.array(G).reshape(-1, n), np.array(g))


def optimality_gap(levels, optima) -> float:
    """The worst, over levels, of the infeasibility of each optimum in its set and of the least
    infinity-norm of grad + E'mu + G_active'lam with lam >= 0 (an LP), relative to the size of the
    gradient's terms (at least 1)."""
    n = levels[0].A.shape[1]
    worst = 0.0
    for k, (lv, x) in enumerate(zip(levels, optima)):
        E, e, G, g = _set_below(levels[:k], optima[:k], n)
        infeasible = max(np.max(np.abs(E @ x - e), initial=0.0), np.max(G @ x - g, initial=0.0))
        r, v = lv.A @ x - lv.b, np.maximum(0.0, lv.C @ x - lv.d)
        if lv.rho == 0.0 and r @ r + v @ v <= 1e-20:
            worst = max(worst, infeasible)
            continue
        grad = 2.0 * (lv.A.T @ r + lv.C.T @ v + lv.rho**2 * x)
        size = 2.0 * (np.abs(r) @ np.linalg.norm(lv.A, axis=1) + v @ np.linalg.norm(lv.C, axis=1)
                      + lv.rho**2 * np.linalg.norm(x))
        active = G[(g - G @ x) <= 1e-9 * np.maximum(1.0, np.abs(g))]
        M = np.hstack([E.T, -E.T, active.T])  # mu+ , mu-, lam: all >= 0
        m = M.shape[1]
        # min t  s.t.  -t <= grad + M y <= t,  y >= 0, t >= 0
        c = np.zeros(m + 1)
        c[-1] = 1.0
        A_ub = np.vstack([np.hstack([M, -np.ones((n, 1))]), np.hstack([-M, -np.ones((n, 1))])])
        b_ub = np.concatenate([-grad, grad])
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=[(0, None)] * (m + 1), method="highs")
        assert res.status == 0, res.message
        worst = max(worst, infeasible, res.x[-1] / max(1.0, size))
    return worst


@pytest.mark.parametrize("name", ["closed_form", "adversarial", "robots", "scale"])
def test_every_certified_reference_passes_an_independent_optimality_check(name):
    problems = load_set(name)
    certified = [p for p in problems if p.certified]
    # the scale set's largest stacks defeat every candidate on 2 of 6 (listed in docs/benchmark.md)
    assert len(certified) >= (0.6 if name == "scale" else 0.75) * len(problems)
    for p in certified:
        # two formulations agreeing certify the values, not the conditions at 1e-9: a looser check
        limit = 1e-7 if p.certificate in ("kkt", "closed form") else 1e-4
        assert optimality_gap(p.levels, p.optima) <= limit, p.name
        values = [float(np.sum((lv.A @ o - lv.b) ** 2) + np.sum(np.maximum(0, lv.C @ o - lv.d) ** 2))
                  for lv, o in zip(p.levels, p.optima)]
        assert np.allclose(values, p.values, rtol=1e-9, atol=1e-12), p.name
    for p in problems:
        assert p.certified or "uncertified" in p.tags


def test_the_check_rejects_a_moved_optimum():
    for p in load_set("closed_form")[:8]:
        moved = p.optima.copy()
        moved[-1] = moved[-1] + 1e-3
        assert optimality_gap(p.levels, moved) > 1e-5, p.name


def test_the_closed_forms_are_the_cascades_answer():
    """The closed forms against Algorithm 1 as printed (a solver, not a formula)."""
    from hqpbench.bench.reference import algorithm1_literal

    for p in load_set("closed_form"):
        x, values = algorithm1_literal(p.levels)
        assert np.allclose(values, p.values, rtol=1e-6, atol=1e-8), p.name
        assert np.allclose(x, p.x, atol=1e-5), p.name


@pytest.mark.parametrize("name", ["closed_form", "adversarial"])
def test_a_rebuilt_set_has_the_shipped_arrays(name, tmp_path):
    lines = compare(name, tmp_path / name)
    assert not [line for line in lines if "arrays differ" in line or "only in" in line or "apart" in line], lines
    assert len(read_index(tmp_path / name)["problems"]) == len(read_index(name)["problems"])


def test_the_robot_sequences_are_consecutive_steps():
    index = read_index("robots")
    for source in ("scenario1", "scenario2", "panda", "kuka"):
        steps = [e["step"] for e in index["problems"] if e["sequence"] == source]
        assert steps == list(range(len(steps))) and len(steps) >= 20


def test_an_uncertified_candidate_is_named_with_the_condition_it_fails_and_by_how_much():
    """x1 <= 1 on top, the task x = (2, 0) below: the task's optimum is (1, 0). A point that
    stops short, (0.5, 0), leaves the gradient 2 (x - b) = (-3, 0) unbalanced (no row active); a
    point beyond, (1.25, 0), breaks the row kept from above by 0.25."""
    from hqpbench.benchmark.sets import _failed_condition
    from hqpbench.hqp import Level

    levels = (Level(C=np.array([[1.0, 0.0]]), d=np.array([1.0]), name="limits"),
              Level(A=np.eye(2), b=np.array([2.0, 0.0]), name="reach"))
    top = np.zeros(2)
    assert _failed_condition(levels, [top, np.array([1.0, 0.0])]) == "passes"
    short = _failed_condition(levels, [top, np.array([0.5, 0.0])])
    assert short.startswith("level 1 (reach): stationarity ") and short.endswith("> 1e-09")
    assert float(short.split("stationarity ")[1].split(" >")[0]) > 0.1
    beyond = _failed_condition(levels, [top, np.array([1.25, 0.0])])
    assert beyond.startswith("level 1 (reach): ") and "> 1e-09" in beyond
