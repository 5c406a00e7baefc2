"""A hard level the command cannot keep is listed in the summary, and ``run --strict`` fails on it."""

import json

import numpy as np
import yaml
from run_cli import hqpbench

from hqpbench.run_folder import RunFolder


def _experiment(folder):
    """The xArm6 reach, with a level marked hard whose joint ranges exclude the start by far
    (margin 2 rad, gain 100/s, no speed cap of its own): its dampers ask for more than the
    joints' speed bounds of the constraints above it allow, so its rows cannot hold."""
    doc = yaml.safe_load(open("experiments/xarm6_reach.yaml"))
    doc.update(robot="xarm6", steps=20)
    doc["levels"].insert(0, {"name": "clearance", "hard": True, "tasks": [
        {"type": "joint_limits", "name": "tight limits", "gain": 100.0, "margin": 2.0, "velocity": False}]})
    path = folder / "hard.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_a_broken_hard_level_is_listed_and_strict_exits_3(tmp_path):
    experiment = _experiment(tmp_path)
    plain = hqpbench("run", experiment, "--quiet", "--record-stacks", "-o", "plain", cwd=tmp_path)
    assert plain.returncode == 0, plain.stderr
    assert "hard levels violated: level clearance" in plain.stdout
    run = RunFolder.open(next((tmp_path / "plain").iterdir()))
    summary = json.loads((run.path / "summary.json").read_text())
    # recomputed from the recorded rows and the commands sent, not from levels.csv
    _, stacks = run.stacks()
    qdot = run.qdot.data[:, 1:]
    names = [lv["name"] for lv in stacks[0]]
    at = names.index("clearance")
    broken = [float(np.max(s[at]["C"] @ qdot[k] - s[at]["d"])) for k, s in enumerate(stacks)]
    worst = summary["hard_levels"]["clearance"]["worst_row_violation"]
    assert worst["step"] == int(np.argmax(broken)) and abs(worst["value"] - max(broken)) <= 1e-9 * max(broken)
    assert summary["status"] == "completed" and summary["violations"]
    constraints = [float(np.max(s[0]["C"] @ qdot[k] - s[0]["d"])) for k, s in enumerate(stacks)]
    assert max(constraints) <= 1e-6 and summary["hard_levels"]["constraints"]["worst_row_violation"]["value"] <= 1e-6
    strict = hqpbench("run", experiment, "--quiet", "--strict", "-o", "strict", cwd=tmp_path)
    assert strict.returncode == 3 and "--strict" in strict.stderr.strip().splitlines()[-1]
    # `runs` shows the flag beside the status, which says completed
    (entry,) = json.loads(hqpbench("runs", "plain", "--json", cwd=tmp_path).stdout)
    assert entry["status"] == "completed" and entry["violations"] == len(summary["violations"])
    assert entry["backend"] == yaml.safe_load(experiment.read_text())["solver"]["backend"]
    table = hqpbench("runs", "plain", cwd=tmp_path).stdout
    assert f"{len(summary['violations'])} hard" in table and "violations" in table.splitlines()[0]


def test_hard_must_be_true_or_false(tmp_path):
    doc = yaml.safe_load(open(_experiment(tmp_path)))
    doc["levels"][0]["hard"] = "yes"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc))
    out = hqpbench("validate", path, cwd=tmp_path)
    assert out.returncode == 2 and "levels[0].hard" in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_strict_in_the_file_exits_3_and_a_study_reads_the_violations(tmp_path):
    """``strict: true`` in the experiment acts as --strict does; a sweep's ``{run: violations}``
    metric counts the summary's violations, recomputed from the folder (0 without the level)."""
    from hqpbench.study.metrics import evaluate, metrics
    from hqpbench.yamlio import Node

    doc = yaml.safe_load(open(_experiment(tmp_path)))
    doc["strict"] = True
    path = tmp_path / "strict.yaml"
    path.write_text(yaml.safe_dump(doc))
    out = hqpbench("run", path, "--quiet", "-o", "runs", cwd=tmp_path)
    assert out.returncode == 3, out.stdout + out.stderr
    assert out.stderr.strip().splitlines()[-1].startswith(f"error: strict: true in {path}")
    run = RunFolder.open(next((tmp_path / "runs").iterdir()))
    summary = json.loads((run.path / "summary.json").read_text())
    wanted = metrics(Node({"broken": {"run": "violations"}, "flat": {"run": "no_interior"}}, "sweep.yaml"))
    values = evaluate(run, wanted)
    assert values["broken"] == len(summary["violations"]) > 0
    assert values["flat"] == sum(1 for k in range(run.steps) if any(
        run.levels[f"no_interior:{n}"][k] for n in (h.split(":", 1)[1] for h in run.levels.header
                                                     if h.startswith("no_interior:"))))
    doc["strict"] = "yes"
    path.write_text(yaml.safe_dump(doc))
    bad = hqpbench("validate", path, cwd=tmp_path)
    assert bad.returncode == 2 and "strict" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
