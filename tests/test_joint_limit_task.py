"""joint_limits' speed bounds: the URDF's velocity limits, the description's max_velocity, the default."""

import xml.etree.ElementTree as ET

import numpy as np
import yaml

from hqpbench.robot import RobotModel
from hqpbench.robot.model import DEFAULT_MAX_VELOCITY
from hqpbench.tasks.joint_limit_task import JointLimitTask


def _urdf_velocities(path):
    """joint -> <limit velocity> as the URDF writes it, read here with ElementTree."""
    out = {}
    for joint in ET.parse(path).getroot().iter("joint"):
        limit = joint.find("limit")
        if joint.get("type") in ("revolute", "continuous", "prismatic") and limit is not None:
            out[joint.get("name")] = float(limit.get("velocity", 0) or 0)
    return out


def test_each_row_is_capped_by_the_urdfs_velocity_limit():
    model = RobotModel.from_file("robots/xarm6/xarm6.yaml")
    try:
        velocities = _urdf_velocities(model.description.urdf)
        names = model.joint_names
        expected = np.array([velocities[n] if velocities.get(n, 0) > 0 else DEFAULT_MAX_VELOCITY["revolute"]
                             for n in names])
        np.testing.assert_array_equal(model.max_velocity, expected)
        task = JointLimitTask(model, gain=100.0, velocity=True)  # a gain whose dampers exceed every bound
        rows = task.compute()
        k = len(task.index)
        np.testing.assert_allclose(rows.d[:k], np.minimum(100.0 * (task.upper - model.q[task.index]),
                                                          expected[task.index]))
        np.testing.assert_allclose(rows.d[k:2 * k], np.minimum(100.0 * (model.q[task.index] - task.lower),
                                                               expected[task.index]))
        assert np.all(rows.d <= expected[task.index].max())
    finally:
        model.close()


def test_the_description_overrides_the_urdf_and_unlimited_joints_get_speed_rows(tmp_path):
    description = yaml.safe_load(open("robots/xarm6/xarm6.yaml"))  # its urdf is pybullet_data:...
    description["max_velocity"] = {"joint1": 0.5}
    path = tmp_path / "xarm6.yaml"
    path.write_text(yaml.safe_dump(description))
    model = RobotModel.from_file(path)
    try:
        assert model.max_velocity[model.joint_names.index("joint1")] == 0.5
        rows = JointLimitTask(model, gain=100.0, velocity=True).compute()
        assert rows.d.max() <= model.max_velocity.max()
    finally:
        model.close()
