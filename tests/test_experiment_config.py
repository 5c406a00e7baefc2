"""Experiment files: the shipped ones validate; malformed ones get one clear message naming the
file and key path, exit code 2 and no traceback."""

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from hqpbench.exceptions import InputFileError
from hqpbench.experiment import build_experiment, load_experiment
from hqpbench.experiment.overrides import apply_overrides, parse_override

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "experiments").glob("scenario*.yaml"))
BASE = yaml.safe_load((ROOT / "experiments" / "scenario1_prioritized.yaml").read_text())


def test_shipped_experiments_are_valid_and_have_the_paper_sizes():
    assert len(SHIPPED) == 3
    for path in SHIPPED:
        config = load_experiment(path)
        exp = build_experiment(config)
        try:
            rows = {t.name: t.compute() for _, t in exp.tasks}
            assert rows["joint_limits"].C.shape[0] == 56
            expected_pairs = 33 if "scenario1" in path.name else 21
            assert rows["collision"].C.shape[0] == expected_pairs
        finally:
            exp.close()


def _mutate(change):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    change(data)
    return data


def _assign(data, path, value):
    data.update(apply_overrides(data, [(path, value)], "x"))


MISTAKES = [
    # (what is wrong, change to the valid file, key path in the message, what the message says)
    ("unknown top-level key", lambda d: d.update(levles=[]), "levles",
     "unknown key; did you mean 'levels'? valid keys"),
    ("missing dt", lambda d: d.pop("dt"), "dt", "missing required key"),
    ("dt not a number", lambda d: d.update(dt="fast"), "dt", "expected a number in (0, 1]"),
    ("steps and duration", lambda d: d.update(duration=3.0), "steps", "exactly one of steps"),
    ("negative gain", lambda d: _assign(d, "levels[0].tasks[0].gain", -0.5), "levels[0].tasks[0].gain",
     "expected a number in (0, 100]"),
    ("gain above 1/dt", lambda d: _assign(d, "levels[1].tasks[0].gain", 500), "levels[1].tasks[0].gain",
     "expected a number in (0, 100]"),
    ("unknown task type", lambda d: _assign(d, "levels[0].tasks[0].type", "reach"), "levels[0].tasks[0].type",
     "expected one of attractor, collision"),
    ("unknown task key", lambda d: d["levels"][0]["tasks"][0].update(speed=1), "levels[0].tasks[0].speed",
     "unknown key; did you mean 'max_speed'? valid keys"),
    ("missing frame", lambda d: d["levels"][0]["tasks"][0].pop("frame"), "levels[0].tasks[0].frame",
     "missing required key"),
    ("target of 2 numbers", lambda d: _assign(d, "levels[0].tasks[0].target", [1, 2]), "levels[0].tasks[0].target",
     "expected a list of 3 numbers"),
    ("unknown frame", lambda d: _assign(d, "levels[0].tasks[0].frame", "right_hand"),
     "levels[0].tasks[0].frame", "unknown frame 'right_hand'; did you mean 'r_hand'? valid frames:"),
    ("unknown link in a pair", lambda d: d["constraints"][1].update(pairs=[["HEAD", "upper_bar"]]),
     "constraints[1].pairs[0][0]", "unknown link or obstacle 'HEAD'"),
    ("unknown robot", lambda d: d.update(robot="asimo"), "robot", "unknown robot 'asimo'; shipped robots"),
    ("unknown joint in posture", lambda d: d.update(initial_posture={"joints": {"KNEE": 0.3}}), "initial_posture",
     "unknown joint 'KNEE'"),
    ("posture outside limits", lambda d: d.update(initial_posture={"joints": {"RLEG_JOINT3": 3.0}}),
     "initial_posture", "outside its limits"),
    ("negative rho", lambda d: _assign(d, "levels[0].rho", -0.1), "levels[0].rho",
     "expected a number in [0, 1000], got -0.1"),
    ("obstacle without radius", lambda d: d["obstacles"][0].pop("radius"), "obstacles[0].radius", "needs radius"),
    ("empty levels", lambda d: d.update(levels=[]), "levels", "at least one level"),
    ("NaN target", lambda d: _assign(d, "levels[0].tasks[0].target", [float("nan"), 0, 1]),
     "levels[0].tasks[0].target", "finite"),
    ("unknown backend", lambda d: _assign(d, "solver.backend", "gurobi"), "solver.backend",
     "expected one of compiled, cvxpy, daqp-h, direct"),
]


@pytest.mark.parametrize(("what", "change", "key", "message"), MISTAKES, ids=[m[0] for m in MISTAKES])
def test_mistakes_name_the_file_and_key(tmp_path, what, change, key, message):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_mutate(change)))
    with pytest.raises(InputFileError) as info:
        build_experiment(load_experiment(path)).close()
    text = str(info.value)
    assert text.startswith(f"{path}: {key}: "), text
    assert message in text, text


@pytest.mark.parametrize(("what", "change", "key", "message"), MISTAKES, ids=[m[0] for m in MISTAKES])
def test_every_mistake_exits_2_with_one_line_from_the_cli(tmp_path, capsys, what, change, key, message):
    from hqpbench.cli import main

    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_mutate(change)))
    with pytest.raises(SystemExit) as info:
        main(["validate", str(path)])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {path}: {key}: ") and message in err[0], err


@pytest.mark.parametrize("command", ["run", "validate"])
def test_cli_gives_one_line_and_exit_code_2(tmp_path, command):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_mutate(lambda d: _assign(d, "levels[0].tasks[0].gain", -0.5))))
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", command, str(path), "-o", str(tmp_path / "runs")]
                         if command == "run" else [sys.executable, "-m", "hqpbench.cli", command, str(path)],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines() == [f"error: {path}: levels[0].tasks[0].gain: expected a number in "
                                               f"(0, 100], got -0.5"]
    assert not (tmp_path / "runs").exists()  # no run folder for a file that never ran


def test_malformed_yaml_and_missing_file(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("levels: [\n  - {name: a\n")
    with pytest.raises(InputFileError, match=r"broken.yaml: invalid YAML at line"):
        load_experiment(path)
    with pytest.raises(InputFileError, match=r"cannot read file"):
        load_experiment(tmp_path / "absent.yaml")


def test_overrides_set_nested_keys_and_reject_unknown_paths():
    assert parse_override("levels[1].tasks[0].gain=0.3") == ("levels[1].tasks[0].gain", 0.3)
    assert parse_override("robot=panda") == ("robot", "panda")
    data = apply_overrides(BASE, [("levels[1].tasks[0].max_rate", 4e-4), ("dt", 0.005)], "f.yaml")
    assert data["levels"][1]["tasks"][0]["max_rate"] == 4e-4 and data["dt"] == 0.005
    assert BASE["dt"] == 0.01  # the original is not touched
    with pytest.raises(InputFileError, match=r"f.yaml: levels\[7\]: --set levels\[7\].rho: no such key"):
        apply_overrides(BASE, [("levels[7].rho", 1)], "f.yaml")
    with pytest.raises(InputFileError, match="expected KEY.PATH=VALUE"):
        parse_override("dt")
    config = load_experiment(ROOT / "experiments" / "scenario1_prioritized.yaml", [("steps", 5)])
    assert config.steps == 5 and config.overrides == (("steps", 5),)


# an experiment with no solver:, output: or can: section
_BARE = "robot: hrp2_standin\ndt: 0.01\nsteps: 3\nlevels:\n  - tasks:\n      - {type: posture, gain: 1.0}\n"
_SET_VALUES = {"solver.backend": "direct", "solver.solver": "DAQP", "solver.min_norm": "false",
               "output.dir": "elsewhere", "can.interface": "virtual", "can.channel": "x", "can.fd": "true"}


@pytest.mark.parametrize("key", list(_SET_VALUES))
def test_set_reaches_a_documented_key_whose_section_the_file_omits(tmp_path, key):
    from hqpbench.experiment.overrides import parse_override
    from hqpbench.experiment.schema import SUBKEYS

    assert key.split(".")[0] in ("solver", "output", "can")
    if not key.startswith("can."):
        assert key in SUBKEYS[key.split(".")[0]]  # a documented key
    path = tmp_path / "bare.yaml"
    path.write_text(_BARE)
    config = load_experiment(path, [parse_override(f"{key}={_SET_VALUES[key]}")])
    section, sub = key.split(".")
    expected = yaml.safe_load(_SET_VALUES[key])
    assert config.data[section][sub] == expected


def test_a_sweeps_set_on_an_omitted_section_works_and_errors_do_not_nest(tmp_path):
    from hqpbench.study.spec import load_sweep

    base = tmp_path / "bare.yaml"
    base.write_text(_BARE)
    sweep = {"experiment": "bare.yaml", "set": {"solver.backend": "direct"},
             "parameters": {"levels[0].tasks[0].gain": {"values": [0.5, 1.0]}},
             "metrics": {"final": {"series": "tasks", "column": "posture", "reduce": "final"}}}
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(sweep))
    load_sweep(tmp_path / "sweep.yaml")
    sweep["set"] = {"solver.backendd": "direct"}
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(sweep))
    with pytest.raises(InputFileError) as info:
        load_sweep(tmp_path / "sweep.yaml")
    text = str(info.value)
    assert text.count("set:") == 1
    assert "solver.backendd: unknown key; did you mean 'backend'? valid keys: backend, min_norm, solver" in text
    assert text.startswith(f"{base} (with set: of {tmp_path / 'sweep.yaml'})")


@pytest.mark.parametrize(("task", "key", "hint"), [
    ("{type: position, frame: r_hnd, gain: 1.0}", "levels[0].tasks[0].frame", "did you mean 'r_hand'?"),
    ("{type: postur, gain: 1.0}", "levels[0].tasks[0].type", "did you mean 'posture'?"),
    ("{type: posture, gian: 1.0}", "levels[0].tasks[0].gian", "did you mean 'gain'?"),
    ("{type: collision, gain: 0.5, self_pairs: false, pairs: [[RARM_LINK5, CHEST_LINKK1]]}",
     "levels[0].tasks[0].pairs[0][1]", "did you mean 'CHEST_LINK1'?"),
])
def test_a_misspelt_name_is_reported_at_its_key_with_a_suggestion(tmp_path, task, key, hint):
    path = tmp_path / "exp.yaml"
    path.write_text(f"robot: hrp2_standin\ndt: 0.01\nsteps: 3\nlevels:\n  - tasks:\n      - {task}\n")
    with pytest.raises(InputFileError) as info:
        build_experiment(load_experiment(path)).close()
    assert info.value.key == key and hint in info.value.message
