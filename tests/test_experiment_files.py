"""The files an experiment names are made absolute in one place: the loader's resolved document
and a document written elsewhere (a tuning's best.yaml) say the same paths, which are the files
relative to the experiment's folder; shipped names and pybullet_data: stay as written."""

import os
from pathlib import Path

import yaml

from hqpbench.experiment import load_experiment
from hqpbench.experiment.files import absolute_paths

ROOT = Path(__file__).resolve().parents[1]


def test_the_loader_and_absolute_paths_agree(tmp_path):
    here = tmp_path / "project" / "experiments"
    here.mkdir(parents=True)
    doc = yaml.safe_load((ROOT / "experiments" / "xarm6_reach.yaml").read_text())
    doc["robot"] = os.path.relpath(ROOT / "robots" / "xarm6" / "xarm6.yaml", here)  # a relative path
    (here / "robot.dbc").write_text("VERSION \"\"\n")
    doc["can"] = {"dbc": "robot.dbc"}
    path = here / "reach.yaml"
    path.write_text(yaml.safe_dump(doc))
    resolved = load_experiment(path).data
    rewritten = absolute_paths(doc, here)
    assert resolved["robot"] == rewritten["robot"] == str((ROOT / "robots" / "xarm6" / "xarm6.yaml").resolve())
    assert resolved["can"]["dbc"] == rewritten["can"]["dbc"] == str(here / "robot.dbc")


def test_names_that_are_not_paths_stay():
    doc = {"robot": "hrp2_standin", "can": {"eds": "pybullet_data:none.eds", "bitrate": 500000}}
    assert absolute_paths(doc, Path("/somewhere")) == doc
    assert absolute_paths({"robot": "pybullet_data:xarm/xarm6_robot.urdf"}, Path("/x"))["robot"].startswith("pybullet")
