"""The paper's outcomes on the shipped experiments, read back from the run folders only."""

import json
from pathlib import Path

import numpy as np
import pytest

from hqpbench.experiment import load_experiment, run_experiment
from hqpbench.robot import CollisionWorld, Obstacle, load_robot
from hqpbench.run_folder import read_csv

ROOT = Path(__file__).resolve().parents[1]
REACHED = 0.01  # [m] the reaching task is completed below 1 cm (the criterion)
GAZE_DONE = 5e-3  # [m^2] |ov x op_t| with |ov| = 1 m: about 0.3 degrees at the object's distance
COLLISION_TOL = 1e-4  # [m] allowed ||max(0, d_min - d)|| at any step
LIMIT_TOL = 1e-4  # [rad] allowed ||max(0, q - q_max, q_min - q)|| at any step


def _run(tmp_path_factory, name):
    config = load_experiment(ROOT / "experiments" / f"{name}.yaml")
    result = run_experiment(config, out_dir=tmp_path_factory.mktemp(name))
    assert result.status == "completed"
    header, data = read_csv(result.path / "tasks.csv")
    return result, dict(zip(header, data.T))


@pytest.fixture(scope="module")
def prioritized(tmp_path_factory):
    return _run(tmp_path_factory, "scenario1_prioritized")


@pytest.fixture(scope="module")
def single_level(tmp_path_factory):
    return _run(tmp_path_factory, "scenario1_single_level")


@pytest.fixture(scope="module")
def scenario2(tmp_path_factory):
    return _run(tmp_path_factory, "scenario2")


def test_single_level_completes_neither_task(single_level):
    _, res = single_level
    assert res["reaching"][-1] > REACHED
    assert res["gaze"][-1] > GAZE_DONE
    # a trade-off posture: both have stopped moving
    assert abs(res["reaching"][-1] - res["reaching"][-200]) < 2e-3


def test_prioritized_reaching_converges_and_gaze_gives_way(prioritized, single_level):
    result, res = prioritized
    assert res["reaching"][-1] < REACHED
    assert res["reaching"][-1] < single_level[1]["reaching"][-1] / 5
    k_min = int(np.argmin(res["gaze"]))
    assert 0 < k_min < len(res["gaze"]) - 100
    assert res["gaze"][-1] > 3 * res["gaze"][k_min]  # the gaze error grows after its minimum


def test_prioritized_gaze_grows_once_the_head_meets_the_upper_bar(prioritized):
    """Recomputed from the stored q with the robot layer: the head-bar distance reaches d_min
    near the gaze minimum and stays there while the gaze error grows."""
    result, res = prioritized
    config = load_experiment(result.path / "config.yaml")
    _, q = read_csv(result.path / "q.csv")
    robot = load_robot("hrp2_standin")
    bar = next(o for o in config.obstacles if o["name"] == "upper_bar")
    world = CollisionWorld(robot, (Obstacle(**bar),))
    try:
        def head_distance(k):
            robot.update(q[k, 1:], check_limits=False)
            return world.closest_points([("HEAD_LINK1_capsule", "upper_bar")]).distance[0]

        d_min = 0.01
        k_min = int(np.argmin(res["gaze"]))
        assert head_distance(0) > 0.1
        assert head_distance(len(q) - 1) == pytest.approx(d_min, abs=2e-3)
        blocked = next(k for k in range(0, len(q), 20) if head_distance(k) < d_min + 0.01)
        assert abs(blocked - k_min) < 300  # blocked within 3 s of the gaze minimum
    finally:
        world.close()
        robot.close()


@pytest.mark.parametrize("fixture", ["prioritized", "single_level", "scenario2"])
def test_no_constraint_is_violated_at_any_step(fixture, request):
    _, res = request.getfixturevalue(fixture)
    assert res["collision"].max() <= COLLISION_TOL
    assert res["joint_limits"].max() <= LIMIT_TOL
    assert res["com"].max() <= 1e-6
    assert max(res["right foot"].max(), res["left foot"].max()) < 1e-3  # [m, rad] feet held


def test_scenario2_vision_field_holds_until_the_conflict_then_yields(scenario2):
    _, res = scenario2
    vision, attractor = res["vision field"], res["attractor"]
    enter = int(np.argmax(vision > 1e-6))
    assert enter > 300  # held for the first seconds, while the hand approaches
    assert np.all(vision[:enter] <= 1e-6)
    assert vision[-1] > 0.05  # the hand is well inside the field at the end
    # level 1 still converges while the hand is inside the field
    assert attractor[-1] < 0.01 * attractor[0]
    assert attractor[-1] < attractor[enter] / 5
    assert np.all(np.diff(attractor[enter:]) <= 1e-9)
    assert res["gaze"][-1] < GAZE_DONE


def test_run_folder_is_self_describing(prioritized):
    result, _ = prioritized
    manifest = json.loads((result.path / "manifest.json").read_text())
    assert manifest["status"] == "completed" and manifest["steps_completed"] == 2000
    assert manifest["format_version"] == 2 and manifest["packages"]["pybullet"]
    assert {t["task"] for t in manifest["tasks"]} >= {"reaching", "gaze", "collision", "joint_limits"}
    table = {t["task"]: t for t in manifest["tasks"]}
    assert table["collision"]["inequality_rows"] == 33 and table["joint_limits"]["inequality_rows"] == 56
    header, q = read_csv(result.path / "q.csv")
    assert header[0] == "t" and header[1:] == manifest["joints"] and len(q) == 2001
    stream = np.fromfile(result.path / "series" / "q.bin", dtype="<f8").reshape(len(q), -1)
    np.testing.assert_array_equal(stream, q[:, 1:])  # the CSV and the raw stream hold the same numbers
    _, qdot = read_csv(result.path / "qdot.csv")
    np.testing.assert_allclose(q[1:, 1:], q[:-1, 1:] + 0.01 * qdot[:, 1:], atol=1e-12)  # q <- q + qdot dt
    levels_header, levels = read_csv(result.path / "levels.csv")
    total = levels_header.index("saturated:total")
    assert levels[:, total].max() > 0


@pytest.mark.parametrize("name", ["scenario1_prioritized", "scenario2"])
def test_both_backends_drive_the_robot_the_same_way(tmp_path, name):
    """Two formulations of the same level QPs, solved by two kinds of solver (cvxpy + Clarabel's
    interior point, dense + DAQP's active set with soft rows): 300 closed-loop steps stay within
    1e-5 rad of each other (measured: 2e-7 and 8e-7)."""
    q = {}
    for backend, solver in (("cvxpy", "CLARABEL"), ("direct", "daqp")):
        config = load_experiment(ROOT / "experiments" / f"{name}.yaml", [("steps", 300), ("solver.solver", solver)])
        result = run_experiment(config, out_dir=tmp_path / backend, backend=backend)
        q[backend] = read_csv(result.path / "q.csv")[1][:, 1:]
    assert np.abs(q["cvxpy"] - q["direct"]).max() < 1e-5
