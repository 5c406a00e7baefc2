"""Every task's rows against finite differences of its own f(q) or g(q), and the paper's
bounds and clamps against closed forms."""

import numpy as np
import pytest
from finite_differences import FD_TOL, fd_jacobian, random_configuration

from hqpbench.exceptions import RobotModelError, TaskError
from hqpbench.robot import CollisionWorld, Obstacle, load_robot
from hqpbench.tasks import (
    AttractorTask,
    CollisionTask,
    ComPointTask,
    ComPolygonTask,
    GazeTask,
    JointLimitTask,
    OrientationTask,
    PoseTask,
    PositionTask,
    PostureTask,
    RepulsionTask,
    TaskLevel,
    VisionFieldTask,
    bounded,
    build_levels,
    convex_hull,
)

GAIN = 0.5


@pytest.fixture(scope="module")
def robot():
    model = load_robot("hrp2_standin")
    yield model
    model.close()


@pytest.fixture(scope="module")
def world(robot):
    w = CollisionWorld(robot, (Obstacle("bar", "capsule", position=(0.35, 0, 1.1), rpy=(np.pi / 2, 0, 0),
                                        radius=0.02, length=1.5),))
    yield w
    w.close()


def _tasks(robot, world):
    robot.update(robot.half_sitting())
    target = np.array([0.5, -0.3, 0.9])
    return [
        PositionTask(robot, "r_hand", target, GAIN),
        OrientationTask(robot, "r_hand", [0.3, -0.2, 0.1], GAIN),
        PoseTask(robot, "l_sole", position=[0.01, 0.07, 0.02], orientation=[0.05, 0, 0.1], gain=GAIN),
        GazeTask(robot, target, GAIN),
        AttractorTask(robot, "r_hand", target, GAIN),
        VisionFieldTask(robot, "r_hand", 0.14, GAIN),
        CollisionTask(world, list(robot.description.collision_pairs) + [("HEAD_LINK1_capsule", "bar")], GAIN),
        RepulsionTask(world, list(robot.description.collision_pairs) + [("HEAD_LINK1_capsule", "bar")], GAIN,
                      d_act=0.3),
        JointLimitTask(robot, GAIN),
        ComPolygonTask(robot, GAIN),
        ComPointTask(robot, GAIN, target=[0.02, 0.01]),
        PostureTask(robot, robot.half_sitting(), GAIN),
    ]


def test_rows_are_the_jacobian_of_the_task_function(robot, world):
    """A = df/dq (C = dg/dq) by central differences; orientation rows are the angular Jacobian,
    the derivative of log(R R_t^T) only at the target, so they are checked separately."""
    rng = np.random.default_rng(0)
    tasks = [t for t in _tasks(robot, world) if not isinstance(t, (OrientationTask, PoseTask))]
    for _ in range(2):
        q = random_configuration(robot, rng, margin=0.2)
        q[:6] = robot.half_sitting()[:6]
        robot.update(q)
        for task in tasks:
            rows = task.compute()
            jac = rows.A if task.kind == "equality" else rows.C
            fd = fd_jacobian(robot, q, task.error)
            np.testing.assert_allclose(jac, fd, atol=FD_TOL * max(1.0, np.abs(fd).max()), err_msg=task.name)


def test_right_hand_sides_are_minus_gain_times_the_error(robot, world):
    for task in _tasks(robot, world):
        rows = task.compute()
        if isinstance(task, (AttractorTask, VisionFieldTask)):
            continue  # their clamps are tested below
        rhs = rows.b if task.kind == "equality" else rows.d
        np.testing.assert_allclose(rhs, -GAIN * task.error(), atol=1e-12, err_msg=task.name)


def test_orientation_rows_are_the_angular_jacobian_and_vanish_at_the_target(robot):
    robot.update(robot.half_sitting())
    task = OrientationTask(robot, "r_hand", None, GAIN)  # holds the current orientation
    rows = task.compute()
    np.testing.assert_allclose(rows.A, robot.frame_jacobian("r_hand")[3:])
    np.testing.assert_allclose(rows.b, 0.0, atol=1e-6)
    pose = PoseTask(robot, "r_sole", gain=GAIN)
    assert pose.residual() == pytest.approx(0.0, abs=1e-6)


def test_reaching_feedback_is_bounded_in_norm(robot):
    robot.update(robot.half_sitting())
    far = PositionTask(robot, "r_hand", [2.0, -1.0, 1.0], GAIN, max_speed=0.2)
    assert np.linalg.norm(far.compute().b) == pytest.approx(0.2)
    direction = -far.error() / np.linalg.norm(far.error())
    np.testing.assert_allclose(far.compute().b / 0.2, direction)
    near_target = robot.frame_position("r_hand") + [0.01, 0, 0]
    near = PositionTask(robot, "r_hand", near_target, GAIN, max_speed=0.2)
    np.testing.assert_allclose(near.compute().b, [GAIN * 0.01, 0, 0], atol=1e-9)
    np.testing.assert_allclose(bounded(np.array([3.0, 4.0]), 1.0), [0.6, 0.8])


def test_gaze_error_vanishes_when_looking_at_the_target(robot):
    robot.update(robot.half_sitting())
    o, rot = robot.frame_pose("camera")
    ahead = o + 0.8 * rot @ robot.description.camera.axis
    gaze = GazeTask(robot, ahead, GAIN, max_rate=4e-4)
    assert gaze.residual() == pytest.approx(0.0, abs=1e-6)
    behind = GazeTask(robot, o - 0.8 * rot @ robot.description.camera.axis, GAIN)
    assert behind.residual() == pytest.approx(0.8, abs=1e-6)  # looking away is not a solution of (51)
    assert behind.measures()[0] == pytest.approx(0.8, abs=1e-6)  # and a run records it so
    assert np.linalg.norm(behind.error()) == pytest.approx(0.0, abs=1e-9)  # where ov x op_t vanishes
    off = GazeTask(robot, o + [0.8, 0.4, -0.2], GAIN, max_rate=4e-4)
    np.testing.assert_allclose(off.error(), np.cross(rot @ robot.description.camera.axis, [0.8, 0.4, -0.2]),
                               atol=1e-12)
    assert np.linalg.norm(off.compute().b) == pytest.approx(4e-4)


def test_attractor_feedback_is_clipped_to_its_bounds(robot):
    robot.update(robot.half_sitting())
    hand = robot.frame_position("r_hand")
    for offset, expected in ((1.0, 1e-3), (0.3, GAIN * 0.5 * 0.02 * 0.09), (0.01, 2.5e-5)):
        task = AttractorTask(robot, "r_hand", hand + [offset, 0, 0], GAIN, stiffness=0.02, lower=2.5e-5, upper=1e-3)
        assert task.error()[0] == pytest.approx(0.5 * 0.02 * offset**2)
        assert task.compute().b[0] == pytest.approx(-expected)


def test_vision_field_clamp_and_extent(robot):
    robot.update(robot.configuration({"RARM_JOINT0": -1.3}, base=robot.half_sitting()))  # hand ahead
    o, rot = robot.frame_pose("camera")
    axis = rot @ robot.description.camera.axis
    hand = robot.frame_position("r_hand")
    s = (hand - o) @ axis
    d = np.linalg.norm(hand - o - s * axis)
    assert s > 0
    outside = VisionFieldTask(robot, "r_hand", radius=d - 0.1, gain=GAIN, epsilon=5e-5)
    assert outside.compute().d[0] == pytest.approx(GAIN * 0.1)
    assert outside.residual() == 0.0
    inside = VisionFieldTask(robot, "r_hand", radius=d + 0.1, gain=GAIN, epsilon=5e-5)
    assert inside.compute().d[0] == pytest.approx(-5e-5)  # max(-eps, lambda (d - r)), eq. (56)
    assert inside.residual() == pytest.approx(0.1)
    short = VisionFieldTask(robot, "r_hand", radius=d + 0.1, gain=GAIN, length=s / 2)  # hand beyond its end
    assert short.residual() == 0.0 and short.compute().d[0] == VisionFieldTask.INACTIVE


def test_joint_limit_rows_count_and_meaning(robot):
    robot.update(robot.half_sitting())
    task = JointLimitTask(robot, GAIN)
    rows = task.compute()
    assert rows.C.shape == (56, robot.nq)
    q = robot.q
    # at qdot = the velocity that reaches the limit in 1/lambda seconds, the rows are tight
    qdot = np.zeros(robot.nq)
    qdot[task.index] = GAIN * (robot.upper[task.index] - q[task.index])
    np.testing.assert_allclose((rows.C @ qdot - rows.d)[:28], 0.0, atol=1e-12)


def test_support_polygon_is_the_hull_of_both_soles(robot):
    robot.update(robot.half_sitting())
    task = ComPolygonTask(robot, GAIN)
    xs, ys = task.polygon[:, 0], task.polygon[:, 1]
    r = robot.frame_position("r_sole")
    assert xs.max() == pytest.approx(r[0] + 0.130) and xs.min() == pytest.approx(r[0] - 0.100)
    assert ys.max() == pytest.approx(0.06 + 0.075) and ys.min() == pytest.approx(-0.06 - 0.075)
    assert len(task.polygon) == 4  # two side-by-side rectangles: a rectangle
    np.testing.assert_allclose(convex_hull([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]]),
                               [[0, 0], [1, 0], [1, 1], [0, 1]])


def test_levels_mix_equalities_and_inequalities(robot, world):
    tasks = _tasks(robot, world)
    level = build_levels([TaskLevel("mixed", tasks, 0.1)], robot.nq)[0]
    assert level.A.shape[0] == sum(t.compute().A.shape[0] for t in tasks)
    assert level.C.shape[0] == sum(t.compute().C.shape[0] for t in tasks)
    assert level.rho == 0.1


def test_bad_task_arguments(robot):
    with pytest.raises(TaskError, match="gain must be a finite number > 0"):
        PositionTask(robot, "r_hand", [0, 0, 0], gain=-1.0)
    with pytest.raises(TaskError, match="target must be 3 finite numbers"):
        PositionTask(robot, "r_hand", [0, 0], gain=1.0)
    with pytest.raises(RobotModelError, match="unknown frame 'hand'; did you mean 'r_hand'. valid frames"):
        PositionTask(robot, "hand", [0, 0, 0], gain=1.0)
    with pytest.raises(RobotModelError, match="unknown joint 'ELBOW'"):
        PostureTask(robot, robot.half_sitting(), 1.0, joints=["ELBOW"])


def test_margins_are_the_room_left_before_the_closest_bound(robot, world):
    """A run records each inequality task's margin -max g: for the dampers, the smallest
    distance minus d_min from the closest points themselves; for joint limits, the nearest limit."""
    pairs = list(robot.description.collision_pairs) + [("HEAD_LINK1_capsule", "bar")]
    task = CollisionTask(world, pairs, GAIN, d_min=0.03)
    limits = JointLimitTask(robot, GAIN)
    field = VisionFieldTask(robot, "r_hand", 0.14, GAIN, length=2.0)
    rng = np.random.default_rng(2)
    for _ in range(5):
        robot.update(random_configuration(robot, rng), check_limits=False)
        distances = world.closest_points(pairs).distance
        assert task.margin() == pytest.approx(distances.min() - 0.03, abs=1e-12)
        assert task.residual() == pytest.approx(np.linalg.norm(np.maximum(0.03 - distances, 0)), abs=1e-12)
        q = robot.q[robot.n_virtual:]
        lo, hi = robot.lower[robot.n_virtual:], robot.upper[robot.n_virtual:]
        assert limits.margin() == pytest.approx(min((q - lo).min(), (hi - q).min()), abs=1e-12)
        o, rot = robot.frame_pose(robot.description.camera.frame)
        u = rot @ robot.description.camera.axis
        p = robot.frame_position("r_hand")
        s = (p - o) @ u
        d = np.linalg.norm(p - o - s * u)
        expected = d - 0.14 if 0 <= s <= 2.0 else None
        assert (np.isnan(field.margin()) if expected is None else field.margin() == pytest.approx(expected))
    assert np.isnan(PositionTask(robot, "r_hand", [0.5, 0, 1], GAIN).margin())  # equality tasks have none


def test_repulsion_rows_prescribe_the_separation_speed_of_the_pairs_inside_d_act(robot, world):
    """Active pairs (d < d_act): the row is -grad_d and b = -lambda (d_act - d), so the solved
    qdot moves d at +lambda (d_act - d), pushing it apart; inactive pairs give 0 = 0."""
    robot.update(robot.half_sitting())
    pairs = list(robot.description.collision_pairs)
    d = CollisionTask(world, pairs, GAIN).distances()
    d_act = float(np.median(d))  # half the pairs inside
    task = RepulsionTask(world, pairs, GAIN, d_act=d_act)
    rows = task.compute()
    active = d < d_act
    assert 0 < active.sum() < len(pairs)
    assert np.abs(rows.A[~active]).max() == 0 and np.abs(rows.b[~active]).max() == 0
    qdot = np.linalg.lstsq(rows.A[active], rows.b[active], rcond=None)[0]
    gradient = CollisionTask(world, pairs, GAIN).proximities().gradient
    np.testing.assert_allclose(gradient[active] @ qdot, GAIN * (d_act - d[active]), rtol=1e-6, atol=1e-9)


def test_the_normalised_attractor_row_is_the_exact_row_scaled_by_one_over_k_distance(robot):
    """Same equation, divided by K |p_h - p_t| > 0: A by central differences of P_a, b the
    clipped feedback over K |.|, capped by max_speed and by lambda |.|."""
    rng = np.random.default_rng(3)
    q = random_configuration(robot, rng, margin=0.2)
    q[:6] = robot.half_sitting()[:6]
    robot.update(q)
    hand = robot.frame_position("r_hand")
    for offset, max_speed in ((0.5, None), (0.5, 0.05), (0.1, None), (0.002, None)):
        target = hand + [offset, 0.0, 0.0]
        exact = AttractorTask(robot, "r_hand", target, GAIN, stiffness=0.02, lower=2.5e-5, upper=1e-3)
        task = AttractorTask(robot, "r_hand", target, GAIN, stiffness=0.02, lower=2.5e-5, upper=1e-3, normalize=True,
                             max_speed=max_speed)
        scale = 0.02 * offset
        fd = fd_jacobian(robot, q, task.error)
        np.testing.assert_allclose(task.compute().A * scale, fd, atol=FD_TOL * max(1.0, np.abs(fd).max()))
        speed = -exact.compute().b[0] / scale
        speed = min(speed, GAIN * offset, max_speed or np.inf)
        assert task.compute().b[0] == pytest.approx(-speed)


def test_one_configuration_evaluates_each_error_once_and_only_inside_it():
    """A control step's residuals and rows share one evaluation of f(q); outside a step every
    call evaluates again (a target moved between calls is seen)."""
    import numpy as np

    from hqpbench.tasks.base import Task, TaskRows, one_configuration

    class Counting(Task):
        def __init__(self):
            super().__init__("counting", 1.0)
            self.calls, self.target = 0, np.array([1.0, -2.0])

        def error(self):
            self.calls += 1
            return np.array([3.0, 4.0]) - self.target

        def compute(self):
            return TaskRows.equality(np.eye(2), -self.gain * self.error())

    task = Counting()
    with one_configuration([task]):
        residual, _ = task.measures()
        rows = task.compute()
        assert task.calls == 1
        assert not task.error().flags.writeable  # shared: nobody may write into it
    assert residual == np.hypot(2.0, 6.0)
    np.testing.assert_array_equal(rows.b, [-2.0, -6.0])
    task.target = np.array([0.0, 0.0])
    assert task.residual() == 5.0 and task.calls == 2
    task.compute()
    assert task.calls == 3
