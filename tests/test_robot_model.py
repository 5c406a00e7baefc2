"""The kinematic layer: Jacobians against finite differences and PyBullet, the half-sitting
pose against the published numbers, other robots, bad input."""

import numpy as np
import pybullet
import pytest
from finite_differences import FD_TOL, fd_angular_jacobian, fd_jacobian, random_configuration
from scipy.spatial.transform import Rotation

from hqpbench.exceptions import RobotModelError
from hqpbench.robot import RobotModel, load_robot


@pytest.fixture(scope="module")
def humanoid():
    model = load_robot("hrp2_standin")
    yield model
    model.close()


@pytest.fixture(scope="module", params=["panda", "kuka_iiwa"])
def manipulator(request):
    model = load_robot(request.param)
    yield model
    model.close()


def test_humanoid_has_the_paper_dimensions(humanoid):
    assert humanoid.nq == 6 + 28
    assert humanoid.joint_names[6:] == tuple(
        f"{limb}_JOINT{i}" for limb, n in (("RLEG", 6), ("LLEG", 6), ("CHEST", 2), ("HEAD", 2), ("RARM", 6),
                                            ("LARM", 6)) for i in range(n))
    finite = np.isfinite(humanoid.lower) & np.isfinite(humanoid.upper)
    assert finite.sum() == 28  # 56 joint-limit inequalities; the free-flyer has none
    assert humanoid.total_mass == pytest.approx(58.0, abs=1.0)


def test_half_sitting_waist_height_and_flat_symmetric_feet(humanoid):
    humanoid.update(humanoid.half_sitting())
    waist, _ = humanoid.frame_pose("waist")
    r_pos, r_rot = humanoid.frame_pose("r_sole")
    l_pos, l_rot = humanoid.frame_pose("l_sole")
    # 0.30 cos(0.453786) + 0.30 cos(0.418879) + 0.105, the published half-sitting height
    expected = 0.30 * np.cos(0.453786) + 0.30 * np.cos(0.872665 - 0.453786) + 0.105
    assert expected == pytest.approx(0.6487, abs=1e-4)
    assert waist[2] - r_pos[2] == pytest.approx(expected, abs=1e-6)
    assert r_pos[2] == pytest.approx(l_pos[2], abs=1e-7)
    np.testing.assert_allclose(r_rot, np.eye(3), atol=1e-6)  # flat
    np.testing.assert_allclose(l_rot, np.eye(3), atol=1e-6)
    np.testing.assert_allclose(r_pos * [1, -1, 1], l_pos, atol=1e-7)  # mirror images
    com = humanoid.com()
    assert abs(com[1]) < 1e-9
    # the CoM ground projection lies inside the right sole's polygon x-range (feet side by side)
    polygon = humanoid.description.soles["r_sole"]
    assert polygon[:, 0].min() < com[0] - r_pos[0] < polygon[:, 0].max()


def test_frame_jacobians_equal_finite_differences(humanoid):
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = random_configuration(humanoid, rng)
        humanoid.update(q)
        for name in ("r_hand", "l_hand", "r_sole", "camera", "head", "waist"):
            jac = humanoid.frame_jacobian(name)
            fd_lin = fd_jacobian(humanoid, q, lambda n=name: humanoid.frame_position(n))
            fd_ang = fd_angular_jacobian(humanoid, q, lambda n=name: humanoid.frame_pose(n)[1])
            np.testing.assert_allclose(jac[:3], fd_lin, atol=FD_TOL, err_msg=name)
            np.testing.assert_allclose(jac[3:], fd_ang, atol=FD_TOL, err_msg=name)


def test_poses_kept_for_a_configuration_are_handed_out_as_copies(humanoid):
    # frame poses and the CoM are computed once per configuration: what a caller does to the
    # arrays it gets must not reach the next caller
    humanoid.update(humanoid.half_sitting())
    pos, rot = humanoid.frame_pose("r_hand")
    com = humanoid.com()
    expected = pos.copy(), rot.copy(), com.copy()
    pos += 1.0
    rot[:] = 0.0
    com *= 2.0
    again = humanoid.frame_pose("r_hand")
    np.testing.assert_array_equal(again[0], expected[0])
    np.testing.assert_array_equal(again[1], expected[1])
    np.testing.assert_array_equal(humanoid.com(), expected[2])


def test_com_jacobian_equals_finite_differences(humanoid):
    rng = np.random.default_rng(1)
    for _ in range(3):
        q = random_configuration(humanoid, rng)
        humanoid.update(q)
        np.testing.assert_allclose(humanoid.com_jacobian(), fd_jacobian(humanoid, q, humanoid.com), atol=FD_TOL)


def test_com_is_the_mass_weighted_mean_of_pybullet_link_coms(humanoid):
    # second formulation: PyBullet's own CoM positions and masses (the world root weighs nothing)
    rng = np.random.default_rng(2)
    humanoid.update(random_configuration(humanoid, rng))
    pb, body, cid = pybullet, humanoid.body, humanoid.client
    total, moment = 0.0, np.zeros(3)
    for j in range(pb.getNumJoints(body, physicsClientId=cid)):
        mass = pb.getDynamicsInfo(body, j, physicsClientId=cid)[0]
        total += mass
        moment += mass * np.array(pb.getLinkState(body, j, computeForwardKinematics=1, physicsClientId=cid)[0])
    np.testing.assert_allclose(humanoid.com(), moment / total, atol=1e-6)


def test_jacobians_equal_pybullet_calculate_jacobian(humanoid):
    """The world root + six virtual joints make PyBullet's Jacobian world-frame, and its
    localPosition is measured from the URDF link frame (inertial rpy = 0)."""
    rng = np.random.default_rng(3)
    q = random_configuration(humanoid, rng)
    humanoid.update(q)
    points = (("RARM_LINK5", [0, 0, -0.12]), ("RLEG_LINK2", [0.01, 0.02, -0.15]), ("HEAD_LINK1", [0.1, 0, 0.17]))
    for link, local in points:
        pos, rot = humanoid.link_pose(link)
        ours = humanoid.point_jacobian(link, pos + rot @ local)
        lin, ang = pybullet.calculateJacobian(humanoid.body, humanoid.pybullet_link(link), local, q.tolist(),
                                              [0.0] * humanoid.nq, [0.0] * humanoid.nq,
                                              physicsClientId=humanoid.client)
        np.testing.assert_allclose(ours, np.array(lin), atol=1e-5, err_msg=link)
        np.testing.assert_allclose(humanoid.angular_jacobian(humanoid.link_row(link)), np.array(ang), atol=1e-5)


def test_free_flyer_coordinates_are_position_then_yaw_pitch_roll(humanoid):
    q = humanoid.neutral()
    q[:6] = [0.3, -0.2, 0.7, 0.4, -0.3, 0.2]
    humanoid.update(q)
    pos, rot = humanoid.frame_pose("waist")
    np.testing.assert_allclose(pos, [0.3, -0.2, 0.7], atol=1e-6)
    expected = Rotation.from_euler("ZYX", [0.4, -0.3, 0.2]).as_matrix()  # intrinsic z, y', x''
    np.testing.assert_allclose(rot, expected, atol=1e-6)


def test_manipulator_jacobians_equal_finite_differences(manipulator):
    rng = np.random.default_rng(4)
    assert manipulator.n_virtual == 0
    assert manipulator.nq >= 7  # redundant arms
    for _ in range(2):
        q = random_configuration(manipulator, rng)
        manipulator.update(q)
        local = np.array([0.02, -0.01, 0.05])
        for link in manipulator.link_names[1:]:
            pos, rot = manipulator.link_pose(link)
            jac = manipulator.point_jacobian(link, pos + rot @ local)

            def point(link=link, local=local):
                p, r = manipulator.link_pose(link)
                return p + r @ local

            np.testing.assert_allclose(jac, fd_jacobian(manipulator, q, point), atol=FD_TOL, err_msg=link)
        np.testing.assert_allclose(manipulator.com_jacobian(), fd_jacobian(manipulator, q, manipulator.com),
                                   atol=FD_TOL)


@pytest.mark.parametrize(("call", "expected"), [
    (lambda m: m.frame_pose("r_hnad"), r"unknown frame 'r_hnad'; did you mean 'r_hand'\? valid frames: .*r_hand"),
    (lambda m: m.link_pose("ARM"), r"unknown link 'ARM'; valid links: .*RARM_LINK5"),
    (lambda m: m.joint_index("KNEE"), r"unknown joint 'KNEE'; valid joints: .*RLEG_JOINT3"),
    (lambda m: m.update(np.zeros(33)), r"shape \(33,\); hrp2_standin expects \(34,\)"),
    (lambda m: m.update(np.full(34, np.nan)), r"base_tx is nan; expected a finite value"),
    (lambda m: m.update(m.configuration({"RLEG_JOINT3": 3.0})), r"RLEG_JOINT3 = 3 is outside its limits \[-0.0349"),
])
def test_bad_queries_are_refused_with_the_valid_names(humanoid, call, expected):
    with pytest.raises(RobotModelError, match=expected):
        call(humanoid)


def test_unknown_robot_lists_the_shipped_ones():
    with pytest.raises(RobotModelError, match="unknown robot|no robot file.*hrp2_standin"):
        load_robot("asimo")


def test_bare_urdf_can_be_loaded_with_a_free_flyer():
    import pybullet_data

    model = RobotModel.from_file(f"{pybullet_data.getDataPath()}/kuka_iiwa/model.urdf", floating=True)
    try:
        assert model.nq == 6 + 7
        q = random_configuration(model, np.random.default_rng(5))
        model.update(q)
        link = model.link_names[-1]
        jac = model.frame_jacobian(link)
        np.testing.assert_allclose(jac[:3], fd_jacobian(model, q, lambda: model.frame_position(link)), atol=FD_TOL)
    finally:
        model.close()


def test_link_states_are_float32_so_finite_differences_need_large_steps(humanoid):
    """PyBullet returns poses rounded to float32: a 1e-6 step would be all rounding noise."""
    rng = np.random.default_rng(6)
    q = random_configuration(humanoid, rng)
    humanoid.update(q)
    pos = np.array(pybullet.getLinkState(humanoid.body, humanoid.pybullet_link("RARM_LINK5"),
                                         computeForwardKinematics=1, physicsClientId=humanoid.client)[4])
    np.testing.assert_array_equal(pos, pos.astype(np.float32).astype(float))
    jac = humanoid.frame_jacobian("r_hand")[:3]
    coarse = fd_jacobian(humanoid, q, lambda: humanoid.frame_position("r_hand"), step=1e-3)
    fine = fd_jacobian(humanoid, q, lambda: humanoid.frame_position("r_hand"), step=1e-7)
    assert np.abs(coarse - jac).max() < FD_TOL < np.abs(fine - jac).max()


def test_humanoid_collision_shapes_are_plain_capsules(humanoid):
    """No meshes (PyBullet's 1 mm convex margin), no hulls, no compound links."""
    count = 0
    for link in humanoid.link_names[1:]:
        for shape in pybullet.getCollisionShapeData(humanoid.body, humanoid.pybullet_link(link),
                                                    physicsClientId=humanoid.client):
            count += 1
            assert shape[2] == pybullet.GEOM_CAPSULE, link
            assert link.endswith("_capsule")
            np.testing.assert_array_equal(shape[5], [0, 0, 0])
            np.testing.assert_array_equal(shape[6], [0, 0, 0, 1])
    assert count == 15  # waist, chest, head + thigh, shank, foot, upper arm, forearm, hand per side
