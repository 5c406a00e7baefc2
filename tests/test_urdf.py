"""URDFs as users bring them: every pybullet_data robot, and the odd files of ROS exports."""

from pathlib import Path

import numpy as np
import pybullet
import pybullet_data
import pytest
import urdf_corpus
from finite_differences import FD_TOL, fd_angular_jacobian, fd_jacobian
from scipy.spatial.transform import Rotation

from hqpbench.exceptions import InputFileError
from hqpbench.robot import RobotModel
from hqpbench.robot import urdf as urdf_io

DATA = Path(pybullet_data.getDataPath())


def test_every_pybullet_data_robot_loads_with_all_its_degrees_of_freedom():
    rows = urdf_corpus.outcomes()
    assert len(rows) >= 40  # 43 with pybullet 3.2.7
    for rel, dof, _, outcome in rows:
        assert outcome == f"loads, nq = {dof}", rel
    assert urdf_corpus.documented() == urdf_corpus.table(rows), "python tests/urdf_corpus.py, into docs/robots.md"


def _euler_quaternion(angles):
    # R = Rz Ry Rx (intrinsic z, y', x''), PyBullet's (x, y, z, w)
    return Rotation.from_euler("ZYX", angles).as_quat().tolist()


def test_spherical_joints_are_three_angles_that_pybullet_agrees_with():
    """humanoid.urdf: 8 spherical and 4 revolute joints, 28 columns; the world poses equal
    PyBullet's own spherical joints set to the quaternion of Rz Ry Rx (a second formulation)."""
    path = DATA / "humanoid" / "humanoid.urdf"
    model = RobotModel.from_file(path)
    try:
        assert model.nq == 28
        assert len(model.expanded_joints) == 8
        rng = np.random.default_rng(0)
        q = rng.uniform(-0.6, 0.6, model.nq)
        q = np.clip(q, model.lower, model.upper)
        model.update(q)
        cid = pybullet.connect(pybullet.DIRECT)
        try:
            body = pybullet.loadURDF(str(path), useFixedBase=True, physicsClientId=cid)
            for j in range(pybullet.getNumJoints(body, physicsClientId=cid)):
                info = pybullet.getJointInfo(body, j, physicsClientId=cid)
                name = info[1].decode()
                if info[2] == pybullet.JOINT_SPHERICAL:
                    cols = [model.joint_index(n) for n in model.expanded_joints[name]]
                    pybullet.resetJointStateMultiDof(body, j, _euler_quaternion(q[cols]), physicsClientId=cid)
                elif info[2] == pybullet.JOINT_REVOLUTE:
                    pybullet.resetJointState(body, j, q[model.joint_index(name)], physicsClientId=cid)
            for j in range(pybullet.getNumJoints(body, physicsClientId=cid)):
                link = pybullet.getJointInfo(body, j, physicsClientId=cid)[12].decode()
                state = pybullet.getLinkState(body, j, computeForwardKinematics=1, physicsClientId=cid)
                pos, rot = model.link_pose(link)
                np.testing.assert_allclose(pos, state[4], atol=1e-5, err_msg=link)
                expected = np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3)
                np.testing.assert_allclose(rot, expected, atol=1e-5, err_msg=link)
        finally:
            pybullet.disconnect(cid)
        # and the Jacobians of a link below two spherical joints are the finite differences
        link = "right_wrist"
        jac = model.frame_jacobian(link)
        np.testing.assert_allclose(jac[:3], fd_jacobian(model, q, lambda: model.frame_position(link)), atol=FD_TOL)
        np.testing.assert_allclose(jac[3:], fd_angular_jacobian(model, q, lambda: model.frame_pose(link)[1]),
                                   atol=FD_TOL)
    finally:
        model.close()


_LINK = '<link name="{0}"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/>' \
        '</inertial>{1}</link>'
_BOX = '<collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision>'


def _urdf(joints: str, links=("base", "a", "b"), extra: str = "", geometry=_BOX) -> str:
    body = "".join(_LINK.format(name, "" if name == "base" else geometry) for name in links)
    return f'<?xml version="1.0"?>\n<robot name="t">{body}{joints}{extra}</robot>\n'


def _joint(name, kind, parent, child, axis="0 0 1", extra=""):
    limit = '<limit lower="-1" upper="1" effort="1" velocity="1"/>' if kind in ("revolute", "prismatic") else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 0.3" rpy="0.1 0.2 0.3"/><axis xyz="{axis}"/>{limit}{extra}</joint>')


def _load(tmp_path, text, name="robot.urdf", **kwargs):
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return RobotModel.from_file(path, **kwargs)


def test_transmissions_do_not_count_as_joints(tmp_path):
    # ROS exports carry <transmission><joint name=...>, which has no parent or child
    transmission = ('<transmission name="t1"><type>transmission_interface/SimpleTransmission</type>'
                    '<joint name="j1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>'
                    '<actuator name="m1"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>')
    joints = _joint("j1", "revolute", "base", "a") + _joint("j2", "revolute", "a", "b")
    with _load(tmp_path, _urdf(joints, extra=transmission)) as model:
        assert model.joint_names == ("j1", "j2")


@pytest.mark.parametrize("wrap", [
    lambda t: b"\xef\xbb\xbf" + t,  # a byte-order mark
    lambda t: t + b"\x00",  # a trailing NUL (humanoid.urdf)
    lambda t: b"\n  " + t,  # blanks before the declaration (biped2d_pybullet.urdf)
])
def test_what_pybullet_reads_past_is_read_past(tmp_path, wrap):
    joints = _joint("j1", "revolute", "base", "a") + _joint("j2", "prismatic", "a", "b")
    with _load(tmp_path, wrap(_urdf(joints).encode())) as model:
        assert model.joint_names == ("j1", "j2")


def test_planar_and_floating_joints_are_chains_of_scalar_joints(tmp_path):
    joints = _joint("p", "planar", "base", "a", axis="0 1 1") + _joint("f", "floating", "a", "b")
    with _load(tmp_path, _urdf(joints)) as model:
        assert model.joint_names == ("p_tx", "p_ty", "p_rz", "f_tx", "f_ty", "f_tz", "f_rz", "f_ry", "f_rx")
        q = np.random.default_rng(1).uniform(-0.5, 0.5, model.nq)
        model.update(q)
        # the planar joint moves its child in the plane normal to its axis (in the joint frame)
        origin_rot = Rotation.from_euler("xyz", [0.1, 0.2, 0.3]).as_matrix()
        normal = origin_rot @ (np.array([0, 1, 1]) / np.sqrt(2))
        a0, _ = model.link_pose("a")
        model.update(np.r_[q[:3] * 0, q[3:]])
        a_rest, _ = model.link_pose("a")
        assert abs((a0 - a_rest) @ normal) < 1e-6
        assert np.linalg.norm(a0 - a_rest) == pytest.approx(np.linalg.norm(q[:2]), abs=1e-6)
        model.update(q)
        for link in ("a", "b"):
            jac = model.frame_jacobian(link)
            np.testing.assert_allclose(jac[:3], fd_jacobian(model, q, lambda n=link: model.frame_position(n)),
                                       atol=FD_TOL)
            np.testing.assert_allclose(jac[3:], fd_angular_jacobian(model, q, lambda n=link: model.frame_pose(n)[1]),
                                       atol=FD_TOL)


def test_mimic_joints_are_independent_columns_and_listed(tmp_path):
    joints = _joint("j1", "revolute", "base", "a") + _joint(
        "j2", "revolute", "a", "b", extra='<mimic joint="j1" multiplier="-2" offset="0.1"/>')
    with _load(tmp_path, _urdf(joints)) as model:
        assert model.joint_names == ("j1", "j2")
        assert model.mimic_joints == {"j2": ("j1", -2.0, 0.1)}


def test_package_and_relative_mesh_paths_survive_the_rewritten_copy(tmp_path):
    # the copy PyBullet loads (a free-flyer added) lives elsewhere: its mesh paths must still resolve
    pkg = tmp_path / "my_robot"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "urdf").mkdir()
    cube = (DATA / "cube.obj").read_text()
    (pkg / "meshes" / "a.obj").write_text(cube)
    mesh = '<collision><geometry><mesh filename="{}" scale="0.1 0.1 0.1"/></geometry></collision>'
    body = (_LINK.format("base", "") + _LINK.format("a", mesh.format("package://my_robot/meshes/a.obj"))
            + _LINK.format("b", mesh.format("../meshes/a.obj")))
    joints = _joint("j1", "revolute", "base", "a") + _joint("j2", "revolute", "a", "b")
    path = pkg / "urdf" / "robot.urdf"
    path.write_text(f'<robot name="t">{body}{joints}</robot>')
    with RobotModel.from_file(path, floating=True) as model:
        for link in ("a", "b"):
            shapes = pybullet.getCollisionShapeData(model.body, model.pybullet_link(link), physicsClientId=model.client)
            assert len(shapes) == 1 and shapes[0][2] == pybullet.GEOM_MESH, link
        assert [Path(s.mesh).name for s in model.collision_shapes] == ["a.obj", "a.obj"]


def test_a_root_link_without_geometry_loads_fixed_and_floating(tmp_path):
    joints = _joint("j1", "continuous", "base", "a") + _joint("j2", "revolute", "a", "b")
    for floating in (False, True):
        with _load(tmp_path, _urdf(joints), floating=floating) as model:
            assert model.nq == 2 + 6 * floating
            assert np.isinf(model.upper[model.joint_index("j1")])  # continuous: no limits


@pytest.mark.parametrize(("text", "message"), [
    (_urdf(_joint("j1", "revolute", "base", "a") + _joint("j2", "helical", "a", "b")), "unknown joint type 'helical'"),
    (_urdf(_joint("j1", "revolute", "base", "a")), "expected one root link"),
    (_urdf(_joint("j1", "revolute", "base", "a") + _joint("j2", "revolute", "a", "b", axis="0 0 0")),
     "axis '0 0 0' is not a non-zero 3-vector"),
    ("<robot name='t'><link name='a'/>", "cannot read the URDF"),
    ("<sdf/>", "the root element is <sdf>, expected <robot>"),
])
def test_broken_urdfs_are_refused_in_one_line_naming_the_file(tmp_path, text, message):
    with pytest.raises(InputFileError, match=message) as info:
        _load(tmp_path, text)
    assert "robot.urdf" in str(info.value) and "\n" not in str(info.value)


def test_structure_keeps_the_original_file_when_nothing_is_rewritten(tmp_path):
    path = tmp_path / "r.urdf"
    path.write_text(_urdf(_joint("j1", "revolute", "base", "a") + _joint("j2", "revolute", "a", "b")))
    assert urdf_io.load(path).load_path == path
    rewritten = urdf_io.load(path, floating=True)
    assert rewritten.load_path != path and rewritten.load_path.is_file()
    rewritten.discard()
    assert not rewritten.load_path.exists()
