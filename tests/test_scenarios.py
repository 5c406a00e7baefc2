"""The paper's outcomes on the shipped experiments, read back from the run folders only."""

import json
from pathlib import Path

import numpy as np
import pytest

from hqpbench.experiment import load_experiment, run_experiment
from hqpbench.robot import CollisionWorld, Obstacle, load_robot
from hqpbench.run_folder import RunFolder, read_csv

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


def _rotation(quat):
    x, y, z, w = quat
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def gaze_angle(path) -> np.ndarray:
    """[deg] per state, between the camera's optical axis and the direction of the gaze target,
    from the recorded camera pose (not the gaze task's own residual)."""
    run = RunFolder.open(path)
    gaze = run.scene.gaze[0]
    names, frames = run.poses("frames")
    camera = frames[:, names.index(gaze["camera"])]
    target = np.asarray(gaze["target"])
    out = []
    for pose in camera:
        axis = _rotation(pose[3:]) @ np.asarray(gaze["axis"])
        to_target = (target - pose[:3]) / np.linalg.norm(target - pose[:3])
        out.append(np.degrees(np.arccos(np.clip(axis @ to_target, -1.0, 1.0))))
    return np.array(out)


def head_bar_distance(path) -> np.ndarray:
    """[m] per state, recomputed from the stored q with the robot layer (not the run's pairs)."""
    config = load_experiment(Path(path) / "config.yaml")
    _, q = read_csv(Path(path) / "q.csv")
    robot = load_robot("hrp2_standin")
    bar = next(o for o in config.obstacles if o["name"] == "upper_bar")
    world = CollisionWorld(robot, (Obstacle(**bar),))
    try:
        out = []
        for row in q[:, 1:]:
            robot.update(row, check_limits=False)
            out.append(world.closest_points([("HEAD_LINK1_capsule", "upper_bar")]).distance[0])
        return np.array(out)
    finally:
        world.close()
        robot.close()


def test_single_level_completes_neither_task(single_level):
    result, res = single_level
    assert res["reaching"][-1] > 3 * REACHED  # measured: 6.2 cm short
    assert gaze_angle(result.path)[-1] > 1.0  # measured: 1.5 degrees off
    # a trade-off posture: both have stopped moving
    assert abs(res["reaching"][-1] - res["reaching"][-200]) < 2e-3


def test_prioritized_reaching_converges_and_gaze_gives_way(prioritized, single_level):
    result, res = prioritized
    assert res["reaching"][-1] < REACHED
    assert res["reaching"][-1] < single_level[1]["reaching"][-1] / 5
    angle = gaze_angle(result.path)
    k_min = int(np.argmin(angle))
    assert 0 < k_min < len(angle) - 100
    assert angle[-1] > 10.0  # measured: 16 degrees at 20 s


def test_prioritized_gaze_is_acquired_then_deviates_as_the_head_meets_the_upper_bar(prioritized):
    """The paper's Scenario 1: the gaze is acquired (within 1 degree) while the head is still
    far from the upper bar; it deviates once the bar's velocity damper holds the head back, and
    the head ends at d_min from the bar."""
    result, _ = prioritized
    angle, distance = gaze_angle(result.path), head_bar_distance(result.path)
    d_min = 0.01
    acquired = np.flatnonzero(angle < 1.0)
    assert acquired.size and distance[acquired].max() > 0.1  # measured: 0.77 degree, 16 cm away
    deviated = acquired[0] + int(np.argmax(angle[acquired[0]:] > 10.0))
    assert angle[deviated] > 10.0 and distance[deviated] < d_min + 0.02  # measured: 2.3 cm at 13.3 s
    assert distance.min() >= d_min - 1e-4  # never closer than d_min
    assert distance[-1] == pytest.approx(d_min, abs=1e-3)


def test_without_the_upper_bar_the_gaze_stays_on_the_object(prioritized, tmp_path):
    """The ablation: the same run with the upper bar out of the head's way. The gaze ends within
    3 degrees (measured 1.8) instead of 16: the bar, not a joint limit, makes it deviate."""
    ablation = _path(tmp_path, "variants/scenario1_no_upper_bar")
    angle = gaze_angle(ablation)
    assert angle[-1] < 3.0 and gaze_angle(prioritized[0].path)[-1] > 3 * angle[-1]


def test_the_com_held_as_the_paper_says_is_what_the_scenario_was_placed_for(tmp_path):
    """The earlier relaxation (CoM inside the support polygon, variants/*_com_polygon) lets the
    robot lean out: its placement reaches the object only because of it, and stalls with the
    CoM held."""
    relaxed = RunFolder.open(_path(tmp_path, "variants/scenario1_prioritized_com_polygon"))
    held = RunFolder.open(_path(tmp_path, "variants/scenario1_prioritized_com_polygon",
                                [("constraints[4].mode", "point")]))
    assert relaxed.tasks["reaching"][-1] < REACHED
    assert held.tasks["reaching"][-1] > 5 * REACHED  # measured: 9.6 cm short


def test_the_potential_field_foil_fails_to_reach_where_the_inequality_succeeds(prioritized, tmp_path):
    """The paper's Section I: collision avoidance as a repulsive field (an equality task at the
    top level) instead of an inequality. It prescribes the separation speed of every pair inside
    d_act, so a pair that meets it is held there; the reach stalls (measured: 14 to 17 cm short
    depending on round-off, against 6 mm for the hierarchy with inequalities)."""
    foil = RunFolder.open(_path(tmp_path, "variants/scenario1_potential_field"))
    hqp = prioritized[1]
    assert foil.tasks["reaching"][-1] > 10 * hqp["reaching"][-1] and foil.tasks["reaching"][-1] > 5 * REACHED
    names, pairs = foil.pairs()
    d_act = next(t for t in foil.config["constraints"] if t["type"] == "repulsion")["d_act"]
    held = [n for i, n in enumerate(names) if "bar" in n and (pairs[-200:, i, 0] < d_act + 1e-3).all()]
    assert held  # a link held at the field's edge by a bar for the last 2 s
    assert (pairs[:, :, 0] > 0).all()  # it does avoid collisions: that is not where it fails


def _path(tmp_path, name, overrides=()):
    config = load_experiment(ROOT / "experiments" / f"{name}.yaml", list(overrides))
    result = run_experiment(config, out_dir=tmp_path / name.replace("/", "_"), backend="direct")
    assert result.status == "completed"
    return result.path


@pytest.mark.parametrize("fixture", ["prioritized", "single_level", "scenario2"])
def test_no_constraint_is_violated_at_any_step(fixture, request):
    _, res = request.getfixturevalue(fixture)
    assert res["collision"].max() <= COLLISION_TOL
    assert res["joint_limits"].max() <= LIMIT_TOL
    assert res["com"].max() <= 1e-4  # [m] the ground projection held as an equality (measured: 11 um)
    assert max(res["right foot"].max(), res["left foot"].max()) < 1e-3  # [m, rad] feet held


def test_scenario2_vision_field_holds_until_the_conflict_then_yields(scenario2):
    result, res = scenario2
    vision, attractor = res["vision field"], res["attractor"]
    enter = int(np.argmax(vision > 1e-6))
    assert enter > 300  # held for the first seconds, while the hand approaches (measured: 8.7 s)
    assert np.all(vision[:enter] <= 1e-6)
    assert vision[-1] > 0.1  # the hand is deep inside the field at the end (on its axis: 0.14)
    # level 1 converges while the hand is inside the field: to the object itself
    run = RunFolder.open(result.path)
    target = np.asarray(run.scene.targets[0]["position"])
    names, frames = run.poses("frames")
    hand = frames[:, names.index("r_hand"), :3]
    assert np.linalg.norm(hand[-1] - target) < 1e-3  # [m] measured: 0.01 mm
    assert np.linalg.norm(hand[enter] - target) > 0.02  # entered well before arriving
    assert attractor[-1] < 1e-6 * attractor[0]
    assert res["gaze"][-1] < GAZE_DONE


@pytest.mark.parametrize("ablation", ["scenario2_no_gaze", "scenario2_no_attractor"])
def test_scenario2_enters_the_field_only_with_both_the_gaze_and_the_attractor(scenario2, ablation, tmp_path):
    """Where the entry comes from: the gaze brings the object into the field, and the
    attractor's conflict with the field pulls the hand in. Without either level the hand stays
    out of the field for the whole run; without the gaze the hand still reaches the object."""
    run = RunFolder.open(_path(tmp_path, f"variants/{ablation}"))
    assert run.tasks["vision field"].max() <= 1e-6
    assert scenario2[1]["vision field"].max() > 0.1
    if ablation == "scenario2_no_gaze":
        target = np.asarray(run.scene.targets[0]["position"])
        names, frames = run.poses("frames")
        assert np.linalg.norm(frames[-1, names.index("r_hand"), :3] - target) < 1e-3


def test_run_folder_is_self_describing(prioritized):
    result, _ = prioritized
    manifest = json.loads((result.path / "manifest.json").read_text())
    assert manifest["status"] == "completed" and manifest["steps_completed"] == 2000
    assert manifest["format_version"] == 3 and manifest["packages"]["pybullet"]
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
