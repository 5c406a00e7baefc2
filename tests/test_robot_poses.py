"""World poses of collision shapes and frames (what a run folder records for its readers), against
PyBullet's own link states and transform composition; the rotation vector against scipy."""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet
import pytest
from finite_differences import random_configuration
from scipy.spatial.transform import Rotation

from hqpbench.robot import load_robot
from hqpbench.robot.poses import PoseRecorder
from hqpbench.robot.rotations import rotation_vector


def _same_rotation(q1, q2, tol=2e-6):
    return min(np.abs(np.asarray(q1) - q2).max(), np.abs(np.asarray(q1) + q2).max()) < tol  # q and -q


def test_humanoid_shapes_sit_where_pybullet_puts_its_collision_shapes():
    """Every capsule of the stand-in has an identity collision origin on a massless link, so
    PyBullet's world frame of the link (getLinkState [0], [1]) is the shape's pose."""
    model = load_robot("hrp2_standin")
    try:
        shapes = model.collision_shapes
        assert len(shapes) == 15 and {s.type for s in shapes} == {"capsule"}
        recorder = PoseRecorder.for_shapes(model, list(shapes))
        rng = np.random.default_rng(3)
        for _ in range(5):
            model.update(random_configuration(model, rng), check_limits=False)
            poses = recorder.poses()
            for shape, pose in zip(shapes, poses):
                state = pybullet.getLinkState(model.body, model.pybullet_link(shape.link), computeForwardKinematics=1,
                                              physicsClientId=model.client)
                np.testing.assert_allclose(pose[:3], state[0], atol=1e-6)
                assert _same_rotation(pose[3:], state[1]), shape.name
    finally:
        model.close()


def test_manipulator_shapes_compose_the_urdf_collision_origin_like_pybullet():
    model = load_robot("panda")
    try:
        tree = ET.parse(model.description.urdf).getroot()
        origins = {}
        for link in tree.iter("link"):
            for i, collision in enumerate(link.findall("collision")):
                origin = collision.find("origin")
                xyz = [float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()]
                rpy = [float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
                origins[f"{link.get('name')}#{i}"] = (xyz, pybullet.getQuaternionFromEuler(rpy))
        shapes = model.collision_shapes
        assert {s.name for s in shapes} == set(origins) and len(shapes) > 5
        recorder = PoseRecorder.for_shapes(model, list(shapes))
        model.update(random_configuration(model, np.random.default_rng(5)), check_limits=False)
        for shape, pose in zip(shapes, recorder.poses()):
            if shape.link == model.link_names[0]:
                link_pos, link_quat = (0, 0, 0), (0, 0, 0, 1)  # the fixed base sits at the origin
            else:
                state = pybullet.getLinkState(model.body, model.pybullet_link(shape.link), computeForwardKinematics=1,
                                              physicsClientId=model.client)
                link_pos, link_quat = state[4], state[5]  # the URDF link frame
            pos, quat = pybullet.multiplyTransforms(link_pos, link_quat, *origins[shape.name])
            np.testing.assert_allclose(pose[:3], pos, atol=1e-6)
            assert _same_rotation(pose[3:], quat), shape.name
    finally:
        model.close()


def test_frame_poses_equal_the_models_frame_pose():
    model = load_robot("hrp2_standin")
    try:
        frames = ["r_hand", model.description.camera.frame]
        model.update(random_configuration(model, np.random.default_rng(7)), check_limits=False)
        for name, pose in zip(frames, PoseRecorder.for_frames(model, frames).poses()):
            pos, rot = model.frame_pose(name)
            np.testing.assert_allclose(pose[:3], pos, atol=1e-12)
            np.testing.assert_allclose(Rotation.from_quat(pose[3:]).as_matrix(), rot, atol=1e-9)
    finally:
        model.close()


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-4, 0.7, 2.0, np.pi - 1e-7, np.pi])
def test_rotation_vector_equals_scipys(angle):
    rng = np.random.default_rng(11)
    for _ in range(50):
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        rot = Rotation.from_rotvec(angle * axis).as_matrix()
        ours, scipys = rotation_vector(rot), Rotation.from_matrix(rot).as_rotvec()
        if angle > 3.0:  # at pi, v and -v are the same rotation
            scipys = scipys if np.linalg.norm(ours - scipys) < np.linalg.norm(ours + scipys) else -scipys
        np.testing.assert_allclose(ours, scipys, atol=1e-7 if angle > 3.0 else 1e-12)


def test_package_mesh_addresses_resolve_to_the_files_pybullet_loads():
    """The Panda names its meshes package://meshes/collision/linkN.obj: each one is found beside
    the URDF (the viewer and the snapshots draw them), as PyBullet finds it."""
    import pybullet_data

    from hqpbench.robot.collision_shapes import collision_shapes

    urdf = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"
    shapes = [s for s in collision_shapes(ET.parse(urdf).getroot(), urdf.parent) if s.type == "mesh"]
    assert len(shapes) >= 8
    for shape in shapes:
        assert shape.mesh is not None and Path(shape.mesh).is_file(), shape.name
        assert Path(shape.mesh).parent == urdf.parent / "meshes" / "collision"
