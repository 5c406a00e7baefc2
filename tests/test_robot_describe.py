"""``hqpbench describe``: starter descriptions of robots hqpbench does not ship, and the
experiment conveniences that make them usable (a position held, a com polygon over named soles,
collision names that mean the same on every robot)."""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet_data
import pytest
import yaml
from run_cli import hqpbench

from hqpbench.exceptions import TaskError
from hqpbench.experiment import load_experiment, run_experiment
from hqpbench.robot import CollisionWorld, RobotModel, load_robot
from hqpbench.robot.describe import describe, self_collision_pairs
from hqpbench.robot.description import load_description
from hqpbench.run_folder import RunFolder
from hqpbench.tasks import ComPolygonTask, PositionTask
from hqpbench.tasks.com_task import convex_hull, support_polygon

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(pybullet_data.getDataPath())
ROBOTS = ["xarm/xarm6_robot.urdf", "franka_panda/panda.urdf", "humanoid/humanoid.urdf"]


def _cli(*args, cwd=ROOT):
    return hqpbench(*args, cwd=cwd)


def _joined_by_a_joint(urdf: Path) -> set[frozenset]:
    """Link pairs that are parent and child of one URDF joint (read from the XML, not the model)."""
    text = urdf.read_bytes().rstrip(b"\0").decode()
    robot = ET.fromstring(text)
    return {frozenset((j.find("parent").get("link"), j.find("child").get("link"))) for j in robot.findall("joint")}


@pytest.mark.parametrize("rel", ROBOTS)
def test_described_robots_run_and_their_pairs_are_not_adjacent(tmp_path, rel):
    urdf = DATA / rel
    out = _cli("describe", str(urdf), "-o", str(tmp_path / "robot.yaml"), "--samples", "200")
    assert out.returncode == 0, out.stderr
    description = load_description(tmp_path / "robot.yaml")
    pairs = description.collision_pairs
    assert pairs, "every one of these robots has links that can meet"
    adjacent = _joined_by_a_joint(urdf)
    assert not [p for p in pairs if frozenset(p) in adjacent]
    links = {link.get("name") for link in ET.fromstring(urdf.read_bytes().rstrip(b"\0").decode()).findall("link")}
    assert set(description.frames) == links
    experiment = {
        "robot": "robot.yaml", "initial_posture": "neutral", "dt": 0.01, "steps": 5,
        "constraints": [{"type": "joint_limits", "gain": 0.5},
                        {"type": "collision", "gain": 0.5, "d_min": 0.01, "self_pairs": True}],
        "levels": [{"tasks": [{"type": "posture", "gain": 1.0, "reference": "neutral"}]}],
        "output": {"dir": str(tmp_path / "runs")},
    }
    (tmp_path / "exp.yaml").write_text(yaml.safe_dump(experiment))
    run = _cli("run", str(tmp_path / "exp.yaml"), "--quiet")
    assert run.returncode == 0, run.stdout + run.stderr
    assert "status: completed after 5 of 5 steps" in run.stdout


def test_pairs_are_reproducible_and_grow_with_d_min():
    with RobotModel.from_file(DATA / "xarm" / "xarm6_robot.urdf") as model:
        first = self_collision_pairs(model, samples=100, d_min=0.01, seed=3)
        again = self_collision_pairs(model, samples=100, d_min=0.01, seed=3)
        wider = self_collision_pairs(model, samples=100, d_min=0.2, seed=3)
    def near(reports):  # the pairs seen within d_min (kept, or dropped for the reference)
        return {(r.a, r.b) for r in reports if r.reason in ("kept", "near at the reference")}

    assert [(r.a, r.b, r.reason) for r in first] == [(r.a, r.b, r.reason) for r in again]
    np.testing.assert_array_equal([r.closest for r in first], [r.closest for r in again])
    assert near(first) <= near(wider) and near(first) != near(wider)
    # a kept pair was seen within d_min; a "never near" one never was
    assert all(r.closest <= 0.01 for r in first if r.reason == "kept")
    assert all(r.closest > 0.01 for r in first if r.reason == "never near")


def test_describe_prints_when_no_output_is_given():
    text, reports = describe(DATA / "xarm" / "xarm6_robot.urdf", samples=20)
    data = yaml.safe_load(text)
    assert data["base"] == "fixed" and Path(data["urdf"]).name == "xarm6_robot.urdf"
    assert len(data["collision_pairs"]) == sum(r.reason == "kept" for r in reports)


def test_a_robot_with_spherical_joints_reaches_a_target(tmp_path):
    """pybullet_data's humanoid (8 spherical joints, each three angles): the right wrist
    reaches a point 10 cm away, the left wrist holds its start (position with no target)."""
    with RobotModel.from_file(DATA / "humanoid" / "humanoid.urdf") as model:
        start_r, start_l = model.frame_position("right_wrist"), model.frame_position("left_wrist")
    target = start_r + [0.05, 0.05, 0.07]
    experiment = {
        "robot": str(DATA / "humanoid" / "humanoid.urdf"), "initial_posture": "neutral", "dt": 0.05, "steps": 200,
        "solver": {"backend": "direct"},
        "levels": [{"tasks": [{"type": "position", "name": "hold", "frame": "left_wrist", "gain": 1.0}]},
                   {"tasks": [{"type": "position", "name": "reach", "frame": "right_wrist",
                               "target": target.tolist(), "gain": 1.0}]}],
        "output": {"dir": str(tmp_path)},
    }
    (tmp_path / "exp.yaml").write_text(yaml.safe_dump(experiment))
    result = run_experiment(load_experiment(tmp_path / "exp.yaml"))
    assert result.status == "completed"
    q = RunFolder.open(result.path).q.data[-1, 1:]  # the time column first
    with RobotModel.from_file(DATA / "humanoid" / "humanoid.urdf") as model:
        model.update(q, check_limits=False)
        assert np.linalg.norm(model.frame_position("right_wrist") - target) < 1e-3
        assert np.linalg.norm(model.frame_position("left_wrist") - start_l) < 1e-6
        spherical = [model.joint_index(n) for names in model.expanded_joints.values() for n in names]
        assert np.abs(q[spherical]).max() > 0.01  # the spherical joints' angles moved to get there


def test_position_without_target_holds_where_the_frame_starts():
    model = load_robot("hrp2_standin")
    try:
        model.update(model.half_sitting())
        task = PositionTask(model, "r_hand", None, gain=1.0)
        start = model.frame_position("r_hand")
        assert np.allclose(task.error(), 0)
        q = model.half_sitting()
        q[model.joint_index("RARM_JOINT0")] += 0.1
        model.update(q)
        np.testing.assert_allclose(task.error(), model.frame_position("r_hand") - start)
    finally:
        model.close()


def _sole_corners(model, sole):
    """The sole rectangle mapped by its frame's pose (independent of support_polygon)."""
    pos, rot = model.frame_pose(sole)
    local = model.description.soles[sole]
    return (pos + np.c_[local, np.zeros(len(local))] @ rot.T)[:, :2]


def test_com_polygon_over_the_soles_a_task_names():
    model = load_robot("hrp2_standin")
    try:
        model.update(model.half_sitting())
        right, left = _sole_corners(model, "r_sole"), _sole_corners(model, "l_sole")
        np.testing.assert_allclose(support_polygon(model, ["r_sole"]), convex_hull(right))
        both = ComPolygonTask(model, gain=0.5)
        np.testing.assert_allclose(both.polygon, convex_hull(np.vstack([right, left])))
        # at half sitting the CoM is between the feet, so over one foot it is outside
        with pytest.raises(TaskError, match="outside the support polygon"):
            ComPolygonTask(model, gain=0.5, soles=["r_sole"])
    finally:
        model.close()


def test_com_task_soles_key_reaches_the_task(tmp_path):
    text = (ROOT / "experiments" / "scenario2.yaml").read_text()
    config = load_experiment(ROOT / "experiments" / "scenario2.yaml")
    assert config  # the shipped file loads
    bad = yaml.safe_load(text)
    bad["constraints"] = [{"type": "com", "gain": 0.5, "soles": ["no_such_sole"]}]
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(bad))
    out = _cli("validate", str(tmp_path / "bad.yaml"))
    assert out.returncode == 2 and "unknown sole 'no_such_sole'; valid soles: r_sole, l_sole" in out.stderr
    assert "Traceback" not in out.stderr


def test_a_link_names_the_one_shape_fixed_to_it():
    """On the shipped humanoid each capsule hangs on a fixed child link <link>_capsule; the
    link's own name means the same shape (same distances as the capsule's name)."""
    model = load_robot("hrp2_standin")
    world = CollisionWorld(model)
    try:
        model.update(model.half_sitting())
        by_link = world.closest_points([("RARM_LINK5", "CHEST_LINK1"), ("RLEG_LINK2", "LLEG_LINK2")])
        by_shape = world.closest_points([("RARM_LINK5_capsule", "CHEST_LINK1_capsule"),
                                         ("RLEG_LINK2_capsule", "LLEG_LINK2_capsule")])
        np.testing.assert_array_equal(by_link.distance, by_shape.distance)
        np.testing.assert_array_equal(by_link.gradient, by_shape.gradient)
        assert world.aliases["RARM_LINK5"] == "RARM_LINK5_capsule"
    finally:
        world.close()
        model.close()


def test_validate_lists_the_collision_names():
    out = _cli("validate", "scenario1_single_level")
    assert out.returncode == 0, out.stderr
    assert "collision names: links with geometry: BODY_capsule" in out.stdout
    assert "RARM_LINK5 = RARM_LINK5_capsule" in out.stdout
    assert "obstacles: upper_bar, lower_bar" in out.stdout
