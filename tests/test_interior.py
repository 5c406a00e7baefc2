"""hqp.interior: which levels were solved in a set without interior, read from the optima.
Closed-form stacks where the answer is known by hand, then a run whose summary and CLI say it."""

import json

import numpy as np
import pytest
from run_cli import hqpbench

from hqpbench.hqp import HierarchicalSolver, Level
from hqpbench.hqp.interior import sets_without_interior

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def _flagged(levels):
    sol = HierarchicalSolver(backend="direct").solve(levels)
    return sets_without_interior(levels, [r.optimum for r in sol.levels])


def test_a_level_pressing_on_two_rows_at_once_leaves_the_next_no_interior():
    """x1 + x2 <= 1 and x1 - x2 <= 1; the level above wants x1 = 5, so at its optimum x1 = 1 and
    both rows pin x2 = 0 (neither is an equality): the level wanting x2 = 1 has no room."""
    C = np.array([[1.0, 1.0, 0.0], [1.0, -1.0, 0.0]])
    levels = [Level(C=C, d=np.ones(2), name="constraints"),
              Level(A=np.array([[1.0, 0.0, 0.0]]), b=np.array([5.0]), name="reach"),
              Level(A=np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), b=np.array([1.0, 1.0]), name="posture")]
    assert _flagged(levels) == [2]
    # the level above asks for x1 = 0.5 instead: both rows have room, the set has an interior
    levels[1] = Level(A=np.array([[1.0, 0.0, 0.0]]), b=np.array([0.5]), name="reach")
    assert _flagged(levels) == []


def test_rows_that_pin_a_direction_by_themselves_are_found_below_the_first_level():
    """-1 <= x1 <= -1 written as two inequalities: every level below has x1 fixed, which no
    single row says; bounds with room (-1 <= x1 <= 1) leave an interior."""
    pinned = Level(C=np.array([[1.0, 0.0], [-1.0, 0.0]]), d=np.array([-1.0, 1.0]), name="limits")
    task = Level(A=np.array([[1.0, 1.0]]), b=np.array([3.0]), name="task")
    assert _flagged([pinned, task]) == [1]
    room = Level(C=np.array([[1.0, 0.0], [-1.0, 0.0]]), d=np.array([1.0, 1.0]), name="limits")
    assert _flagged([room, task]) == []


def test_a_level_without_rows_of_its_own_is_not_reported():
    C = np.array([[1.0, 1.0], [1.0, -1.0]])
    levels = [Level(C=C, d=np.ones(2), name="constraints"),
              Level(A=np.array([[1.0, 0.0]]), b=np.array([5.0]), name="reach"),
              Level(A=np.zeros((0, 2)), b=np.zeros(0), name="empty")]
    assert _flagged(levels) == []


@pytest.mark.parametrize("rho, flagged", [(0.0, True), (0.01, False)])
def test_the_kuka_run_says_where_its_posture_level_had_no_interior(tmp_path, rho, flagged):
    """The shipped KUKA sphere at rho = 0: the reach level presses the arm on its constraints
    and the posture level below has no interior at some steps (measured: 27 of 300); with
    rho = 0.01 on the task levels none (measured: 0 of 300)."""
    out = hqpbench("run", ROOT / "experiments" / "corpus" / "kuka_sphere.yaml", "--quiet", "-o", "runs",
                   "--set", "steps=120", "--set", f"levels[0].rho={rho}", "--set", f"levels[1].rho={rho}", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    summary = json.loads((next((tmp_path / "runs").iterdir()) / "summary.json").read_text())
    posture = summary["no_interior"]["posture"]
    assert (posture["steps"] > 0) is flagged and summary["no_interior"]["reach"]["steps"] == 0
    assert ("levels in a set without interior" in out.stdout) is flagged
    if flagged:
        assert f"posture at {posture['steps']} of 120 steps (first {posture['first_step']})" in out.stdout


def test_validate_says_when_the_first_step_has_a_set_without_interior(tmp_path):
    """The shipped xArm6 reach at rho = 0: its reach level presses the arm on its speed bounds
    from the first step, and the orientation level below has no interior (as its run says);
    with rho = 0.01 on the task levels, validate says nothing of it."""
    plain = hqpbench("validate", "xarm6_reach", cwd=tmp_path)
    assert plain.returncode == 0, plain.stderr
    assert plain.stdout.strip().splitlines()[-1].startswith(
        "warning: at the first step, level(s) orientation are solved in a set without interior")
    damped = hqpbench("validate", "xarm6_reach", "--set", "levels[0].rho=0.01", "--set", "levels[1].rho=0.01",
                      cwd=tmp_path)
    assert damped.returncode == 0 and "without interior" not in damped.stdout
