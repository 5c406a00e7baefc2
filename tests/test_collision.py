"""Closest points against closed-form distances, gradient rows against finite differences, and
the PyBullet pitfalls (normal direction, swapped points, cylinder hulls) proven handled."""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from finite_differences import FD_TOL, fd_jacobian, random_configuration
from geometry import segment_point, segment_segment

from hqpbench.exceptions import RobotModelError
from hqpbench.robot import CollisionWorld, Obstacle, RobotModel, load_robot

DATA = Path(__file__).parent / "data"
GEOMETRY_TOL = 1e-6  # capsules and spheres are exact in PyBullet, up to float32 link poses


@pytest.fixture(scope="module")
def humanoid():
    model = load_robot("hrp2_standin")
    yield model
    model.close()


def capsule_segments(model):
    """name -> (radius, half length) read from the URDF itself, independent of the code."""
    root = ET.parse(model.description.urdf).getroot()
    out = {}
    for link in root.iter("link"):
        capsule = link.find("collision/geometry/capsule")
        if capsule is not None:
            out[link.get("name")] = (float(capsule.get("radius")), float(capsule.get("length")) / 2)
    return out


def segment(model, link, half):
    pos, rot = model.link_pose(link)
    return pos - half * rot[:, 2], pos + half * rot[:, 2]


def test_self_pairs_equal_segment_segment_distances(humanoid):
    caps = capsule_segments(humanoid)
    world = CollisionWorld(humanoid)
    rng = np.random.default_rng(0)
    for _ in range(3):
        humanoid.update(random_configuration(humanoid, rng))
        prox = world.closest_points(humanoid.description.collision_pairs)
        for k, (a, b) in enumerate(humanoid.description.collision_pairs):
            (ra, ha), (rb, hb) = caps[a], caps[b]
            expected = segment_segment(*segment(humanoid, a, ha), *segment(humanoid, b, hb)) - ra - rb
            assert prox.distance[k] == pytest.approx(expected, abs=GEOMETRY_TOL), (a, b)
            # the witness points lie on the capsule surfaces, normal from B toward A
            assert segment_point(*segment(humanoid, a, ha), prox.point_a[k]) == pytest.approx(ra, abs=1e-5)
            assert segment_point(*segment(humanoid, b, hb), prox.point_b[k]) == pytest.approx(rb, abs=1e-5)
            np.testing.assert_allclose(prox.point_a[k] - prox.point_b[k], prox.distance[k] * prox.normal[k],
                                       atol=1e-5)


def test_capsule_against_sphere_capsule_plane_and_box_obstacles(humanoid):
    caps = capsule_segments(humanoid)
    humanoid.update(humanoid.half_sitting())
    obstacles = (
        Obstacle("ball", "sphere", position=(0.45, -0.3, 0.9), radius=0.08),
        Obstacle("bar", "capsule", position=(0.4, 0.0, 1.1), rpy=(np.pi / 2, 0, 0), radius=0.03, length=1.0),
        Obstacle("floor", "plane", position=(0.0, 0.0, 0.02)),
        Obstacle("table", "box", position=(0.6, 0.0, 0.5), half_extents=(0.1, 0.5, 0.02)),
    )
    world = CollisionWorld(humanoid, obstacles)
    hand = "RARM_LINK5_capsule"
    r, h = caps[hand]
    p0, p1 = segment(humanoid, hand, h)
    head_r, head_h = caps["HEAD_LINK1_capsule"]
    q0, q1 = segment(humanoid, "HEAD_LINK1_capsule", head_h)
    bar = (np.array([0.4, -0.5, 1.1]), np.array([0.4, 0.5, 1.1]))
    pairs = [(hand, "ball"), ("HEAD_LINK1_capsule", "bar"), (hand, "floor"), (hand, "table")]
    prox = world.closest_points(pairs)
    expected = [
        segment_point(p0, p1, [0.45, -0.3, 0.9]) - r - 0.08,
        segment_segment(q0, q1, *bar) - head_r - 0.03,
        min(p0[2], p1[2]) - 0.02 - r,
        # the hand hangs beside the table top, nearest to its near face or top edge
        None,
    ]
    for k in range(3):
        assert prox.distance[k] == pytest.approx(expected[k], abs=GEOMETRY_TOL), pairs[k]
    # box: brute force over the capsule axis against the box (closed form point-box distance)
    t = np.linspace(0, 1, 20001)[:, None]
    pts = p0 + t * (p1 - p0)
    excess = np.maximum(np.abs(pts - [0.6, 0.0, 0.5]) - [0.1, 0.5, 0.02], 0.0)
    assert prox.distance[3] == pytest.approx(np.linalg.norm(excess, axis=1).min() - r, abs=1e-5)
    world.close()


def test_gradient_rows_equal_finite_differences(humanoid):
    world = CollisionWorld(humanoid, (Obstacle("bar", "capsule", position=(0.35, 0.0, 1.0),
                                              rpy=(np.pi / 2, 0, 0), radius=0.03, length=1.0),))
    pairs = list(humanoid.description.collision_pairs[:8]) + [("RARM_LINK5_capsule", "bar"),
                                                               ("HEAD_LINK1_capsule", "bar")]
    compiled = world.compile_pairs(pairs)
    rng = np.random.default_rng(1)
    for _ in range(2):
        q = random_configuration(humanoid, rng)
        humanoid.update(q)
        gradient = world.closest_points(compiled).gradient
        fd = fd_jacobian(humanoid, q, lambda: world.closest_points(compiled).distance)
        np.testing.assert_allclose(gradient, fd, atol=FD_TOL)
    world.close()


def test_penetration_gives_a_negative_distance(humanoid):
    humanoid.update(humanoid.half_sitting())
    hand, _ = humanoid.frame_pose("r_hand")
    world = CollisionWorld(humanoid, (Obstacle("ball", "sphere", position=tuple(hand), radius=0.05),))
    prox = world.closest_points([("RARM_LINK5_capsule", "ball")])
    assert prox.distance[0] == pytest.approx(-0.05 - 0.045, abs=1e-5)  # concentric: both radii overlap
    world.close()


@pytest.fixture()
def pitfalls():
    model = RobotModel.from_file(DATA / "compound_pair.urdf")
    yield model
    model.close()


@pytest.mark.parametrize("angle", [0.0, 0.7, -1.3])
def test_swapped_points_of_compound_links_are_swapped_back(pitfalls, angle):
    """Link a has an offset collision origin (compound), b has not: PyBullet returns a as A in
    both argument orders; both orders must come out right here."""
    pitfalls.update(np.array([angle]))
    centre_a = np.array([0.3 * np.cos(angle), 0.3 * np.sin(angle), 0.2])
    centre_b = np.array([1.0, 0.0, 0.2])
    world = CollisionWorld(pitfalls)
    prox = world.closest_points([("a", "b"), ("b", "a")])
    distance = np.linalg.norm(centre_a - centre_b) - 0.2
    np.testing.assert_allclose(prox.distance, distance, atol=1e-6)
    for k, (ca, cb) in enumerate(((centre_a, centre_b), (centre_b, centre_a))):
        assert np.linalg.norm(prox.point_a[k] - ca) == pytest.approx(0.1, abs=1e-6)
        assert np.linalg.norm(prox.point_b[k] - cb) == pytest.approx(0.1, abs=1e-6)
        np.testing.assert_allclose(prox.normal[k], (ca - cb) / np.linalg.norm(ca - cb), atol=1e-6)
    # the gradient rows of the two orders agree: d distance / d angle by closed form
    dcentre = np.array([-0.3 * np.sin(angle), 0.3 * np.cos(angle), 0.0])
    expected = (centre_a - centre_b) @ dcentre / np.linalg.norm(centre_a - centre_b)
    np.testing.assert_allclose(prox.gradient[:, 0], [expected, expected], atol=1e-6)


def test_urdf_cylinders_are_exact_not_hulls(pitfalls):
    # a sphere facing the cylinder's side between two hull vertices: a hull would be nearer
    pitfalls.update(np.array([0.0]))
    world = CollisionWorld(pitfalls)
    for heading in np.linspace(0, np.pi / 3, 7):
        name = f"ball{heading:.3f}"
        centre = np.array([0.0, 1.0, 0.0]) + 0.5 * np.array([np.cos(heading), np.sin(heading), 0.0])
        world.add_obstacle(Obstacle(name, "sphere", position=tuple(centre), radius=0.05))
        prox = world.closest_points([("c", name)])
        assert prox.distance[0] == pytest.approx(0.5 - 0.1 - 0.05, abs=1e-6)
    world.close()


def test_bad_pairs_name_the_valid_links(humanoid):
    world = CollisionWorld(humanoid)
    with pytest.raises(RobotModelError, match="unknown link or obstacle 'bars'; valid names: .*BODY_capsule"):
        world.compile_pairs([("RARM_LINK5_capsule", "bars")])
    with pytest.raises(RobotModelError, match="'RARM_LINK4' has no collision geometry; .*RARM_LINK5_capsule"):
        world.compile_pairs([("RARM_LINK4", "BODY_capsule")])
    with pytest.raises(RobotModelError, match="radius must be > 0"):
        Obstacle("ball", "sphere", radius=-1.0)
    with pytest.raises(RobotModelError, match="unknown shape 'cube'; valid shapes: sphere"):
        Obstacle("ball", "cube")
