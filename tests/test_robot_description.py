"""The shipped stand-in's files, and description files with mistakes."""

import importlib.util
from pathlib import Path

import pytest

from hqpbench.exceptions import InputFileError
from hqpbench.robot import load_description
from hqpbench.robot.known_robots import robot_path

ROBOT_DIR = Path(__file__).resolve().parents[1] / "robots" / "hrp2_standin"


def test_committed_urdf_is_the_generator_output():
    spec = importlib.util.spec_from_file_location("make_urdf", ROBOT_DIR / "make_urdf.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert (ROBOT_DIR / "hrp2_standin.urdf").read_text() == module.build(), \
        "run python robots/hrp2_standin/make_urdf.py"


def test_shipped_description_names_the_paper_frames():
    desc = load_description(robot_path("hrp2_standin"))
    assert desc.floating
    for frame in ("r_hand", "l_hand", "r_sole", "l_sole", "camera", "head", "waist"):
        assert frame in desc.frames
    assert set(desc.soles) == {"r_sole", "l_sole"}
    assert desc.camera.frame == "camera"
    assert desc.half_sitting["base_tz"] == pytest.approx(0.648702)
    assert len(set(map(frozenset, desc.collision_pairs))) == len(desc.collision_pairs)  # no duplicates


@pytest.mark.parametrize(("text", "message"), [
    ("urdf: missing.urdf\n", r"urdf: no such file"),
    ("name: x\n", r"urdf: missing required key"),
    ("urdf: r.urdf\nbase: flying\n", r"base: did you mean 'floating'\? expected one of floating, fixed, got 'flying'"),
    ("urdf: r.urdf\nframes: {hand: {link: L, xyz: [0, 0]}}\n", r"frames.hand.xyz: expected a list of 3 numbers"),
    ("urdf: r.urdf\nframes: {hand: {lnk: L}}\n",
     r"frames.hand.lnk: unknown key; did you mean 'link'\? valid keys: link, rpy, xyz"),
    ("urdf: r.urdf\nsoles: {foot: [[0, 0], [1, 0], [0, 1]]}\n", r"soles.foot: no frame named 'foot'"),
    ("urdf: r.urdf\ncollision_pairs: [[a, b, c]]\n", r"collision_pairs\[0\]: expected a pair"),
    ("urdf: r.urdf\nhalf_sitting: {J0: fast}\n", r"half_sitting.J0: expected a number, got 'fast'"),
    ("urdf: r.urdf\nframes: [\n", r"invalid YAML"),
])
def test_description_mistakes_name_the_key(tmp_path, text, message):
    (tmp_path / "r.urdf").write_text("<robot name='r'><link name='base'/></robot>")
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    with pytest.raises(InputFileError, match=message):
        load_description(path)


def test_names_in_the_description_must_exist_in_the_urdf(tmp_path):
    from hqpbench.robot import RobotModel

    urdf = (ROBOT_DIR / "hrp2_standin.urdf").read_text()
    (tmp_path / "r.urdf").write_text(urdf)
    for text, message in (
        ("frames: {hand: {link: RARM_LINK9}}", r"frames.hand.link: unknown link 'RARM_LINK9'; valid links: .*RARM_LINK5"),  # noqa: E501
        ("collision_pairs: [[BODY_capsule, ARM]]", r"collision_pairs\[0\]: unknown link 'ARM'"),
        ("half_sitting: {KNEE: 1.0}", r"half_sitting.KNEE: unknown joint; valid joints: .*RLEG_JOINT3"),
    ):
        path = tmp_path / "robot.yaml"
        path.write_text(f"urdf: r.urdf\nbase: floating\n{text}\n")
        with pytest.raises(InputFileError, match=message):
            RobotModel(load_description(path))
