"""Careless and hostile inputs: each is refused with a short message naming the problem and a
documented exit code, never a traceback, within bounded time and memory (every case runs the
real command in a subprocess limited to 3 GiB of address space and 30 s)."""

import json
import resource
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MEMORY = 3 * 2**30  # [bytes] address space of each command
SECONDS = 30

BASE = """\
name: hostile
robot: panda
initial_posture: {base: neutral, joints: {panda_joint2: -0.3, panda_joint4: -2.0, panda_joint6: 1.8}}
dt: 0.01
steps: 3
constraints:
  - {type: joint_limits, gain: 0.5}
levels:
  - name: reach
    tasks:
      - {type: position, name: reach, frame: panda_hand, target: [0.45, 0.25, 0.45], gain: 2.0}
"""
BOMB = "".join(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}" if i else "x"] * 9) + "]\n" for i in range(9))


def _limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def hqpbench(*args, cwd):
    return subprocess.run([sys.executable, "-m", "hqpbench.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=SECONDS, preexec_fn=_limit_memory)


def assert_refused(out, code, fragment):
    assert out.returncode == code, (out.returncode, out.stderr[-2000:])
    assert "Traceback" not in out.stderr and "Traceback" not in out.stdout
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert 1 <= len(lines) <= 4 and all(len(line) <= 2100 for line in lines), out.stderr[:2000]
    assert fragment in out.stderr, out.stderr


def _experiment(tmp_path, text, name="exp.yaml", encoding="utf-8"):
    path = tmp_path / name
    path.write_bytes(text.encode(encoding))
    return path


EXPERIMENTS = {  # id -> (file text, fragment of the message)
    "alias bomb in description": (BOMB + BASE + "description: *l8\n", "once its aliases are expanded"),
    "alias bomb in a target": (BOMB + BASE.replace("[0.45, 0.25, 0.45]", "*l8"), "once its aliases are expanded"),
    "alias bomb in a level name": (BOMB + BASE.replace("name: reach\n    tasks", "name: *l8\n    tasks"),
                                   "once its aliases are expanded"),
    "100k-item description": (BASE + "description: [" + ", ".join(["1"] * 100_000) + "]\n",
                              "description: expected a string, got [1, 1, 1, 1, 1, 1, ...]"),
    "nesting 3000 deep": (BASE + "description: " + "[" * 3000 + "]" * 3000 + "\n", "nested deeper than 64 levels"),
    "duration 1e308 over dt 1e-300": (BASE.replace("dt: 0.01\nsteps: 3", "dt: 1e-300\nduration: 1e308"),
                                      "duration: expected a number > 0, got 1e+308, beyond +-1e+09"),
    "duration 1e8 over dt 1e-300": (BASE.replace("dt: 0.01\nsteps: 3", "dt: 1e-300\nduration: 1e8"),
                                    "duration: duration / dt = 1e+308 steps; at most 10000000"),
    "duration 1e6": (BASE.replace("steps: 3", "duration: 1e6"), "duration / dt = 1e+08 steps; at most 10000000"),
    "integer 10^400 as dt": (BASE.replace("dt: 0.01", "dt: 1" + "0" * 400),
                             "dt: expected a number in (0, 1], got 1000"),
    "duplicate keys": (BASE + "dt: 0.02\n", "duplicate key 'dt'"),
    "two levels of one name": (BASE + "  - name: reach\n    tasks:\n      - {type: posture, gain: 1.0, reference: "
                                      "neutral}\n", "level name 'reach' is used twice"),
    "a level named like the constraints": (BASE.replace("name: reach\n    tasks", "name: constraints\n    tasks"),
                                           "level name 'constraints' is used twice"),
    "self-collision pair [X, X]": (BASE.replace("{type: joint_limits, gain: 0.5}", "{type: collision, gain: 0.5, "
                                                "self_pairs: false, pairs: [[panda_link5, panda_link5]]}"),
                                   "a pair of 'panda_link5' with itself"),
    "obstacle overlapping the robot at t = 0": (BASE.replace(
        "constraints:\n", "obstacles: [{name: ball, shape: sphere, position: [0.0, 0.0, 0.3], radius: 0.1}]\n"
        "constraints:\n  - {type: collision, gain: 0.5, self_pairs: false, obstacle_links: [panda_link2]}\n"),
        "at the initial posture, pair (panda_link2, ball) overlaps by"),
    "a target at 1e308": (BASE.replace("[0.45, 0.25, 0.45]", "[1e308, 0, 0]"), "each finite and within +-1000"),
    "a posture of the wrong form": (BASE.replace("initial_posture: {base", "initial_posture: [1, 2]\n#{base"),
                                    "initial_posture: expected half_sitting, neutral, or {base: half_sitting"),
    "rho 1e200": (BASE.replace("  - name: reach\n", "  - name: reach\n    rho: 1e200\n"),
                  "rho: expected a number in [0, 1000]"),
}


@pytest.mark.parametrize("case", sorted(EXPERIMENTS))
def test_experiment_files_are_refused_cleanly(tmp_path, case):
    text, fragment = EXPERIMENTS[case]
    path = _experiment(tmp_path, text)
    out = hqpbench("validate", path, cwd=tmp_path)
    assert_refused(out, 2, fragment)


def test_a_latin1_file_is_named_and_refused(tmp_path):
    path = _experiment(tmp_path, BASE + "description: caf\u00e9 \u00e0 Toulouse\n", encoding="latin-1")
    assert_refused(hqpbench("validate", path, cwd=tmp_path), 2, "not UTF-8 text (byte")


def test_special_files_are_refused_without_reading_them(tmp_path):
    assert_refused(hqpbench("validate", "/dev/zero", cwd=tmp_path), 2, "/dev/zero: not a regular file")
    assert_refused(hqpbench("solve", "/dev/zero", cwd=tmp_path), 2, "/dev/zero: not a regular file")


def test_a_urdf_without_joints_is_refused(tmp_path):
    (tmp_path / "blob.urdf").write_text('<?xml version="1.0"?><robot name="blob"><link name="base"><collision>'
                                        '<geometry><box size="0.1 0.1 0.1"/></geometry></collision></link></robot>')
    path = _experiment(tmp_path, BASE.replace("robot: panda", "robot: blob.urdf").replace(
        "initial_posture: {base: neutral, joints: {panda_joint2: -0.3, panda_joint4: -2.0, panda_joint6: 1.8}}",
        "initial_posture: neutral").replace("frame: panda_hand", "frame: base"))
    assert_refused(hqpbench("validate", path, cwd=tmp_path), 2, "the URDF has no movable joint")


@pytest.mark.parametrize("where", ["file", "proc"])
def test_an_output_folder_that_cannot_be_made_is_one_line(tmp_path, where):
    path = _experiment(tmp_path, BASE)
    (tmp_path / "plain").write_text("a file")
    out_dir = tmp_path / "plain" / "runs" if where == "file" else Path("/proc/hqpbench-cannot")
    out = hqpbench("run", path, "-o", out_dir, "--backend", "direct", "--quiet", cwd=tmp_path)
    assert_refused(out, 2, "cannot create a run folder there")


def test_yaml_12_floats_work_in_files_and_in_set(tmp_path):
    path = _experiment(tmp_path, BASE.replace("  - name: reach\n", "  - name: reach\n    rho: 1e-3\n"))
    out = hqpbench("run", path, "--set", "levels[0].tasks[0].max_speed=4e-4", "--set", "dt=5e-3", "-o",
                   tmp_path / "runs", "--backend", "direct", "--quiet", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    (run,) = (tmp_path / "runs").iterdir()
    import yaml

    config = yaml.safe_load((run / "config.yaml").read_text())
    assert config["levels"][0]["rho"] == 1e-3 and config["dt"] == 5e-3
    assert config["levels"][0]["tasks"][0]["max_speed"] == 4e-4


@pytest.mark.parametrize("value, fragment", [
    ("dt=" + BOMB, "cannot read the value"),
    ("dt=" + "[" * 500, "cannot read the value"),
    ("nokey", "expected KEY.PATH=VALUE"),
])
def test_bad_overrides_are_refused(tmp_path, value, fragment):
    path = _experiment(tmp_path, BASE)
    assert_refused(hqpbench("validate", path, "--set", value, cwd=tmp_path), 2, fragment)


STACKS = {  # id -> (file name, content, backend, fragment)
    "entries of 1e200 (cvxpy)": ("s.json", {"levels": [{"A": [[1e200, 0]], "b": [1]}]}, "cvxpy",
                                 "entries beyond +-1e+06 make the QP meaningless"),
    "entries of 1e308 (direct)": ("s.json", {"levels": [{"A": [[1, 0]], "b": [1e308]}]}, "direct",
                                  "entries beyond +-1e+06 make the QP meaningless"),
    "rho 1e200": ("s.json", {"levels": [{"A": [[1, 0]], "b": [1], "rho": 1e200}]}, "direct",
                  "must be in [0, 1000]"),
    "integer rho 10^400": ("s.json", '{"levels": [{"A": [[1, 0]], "b": [1], "rho": 1' + "0" * 400 + "}]}",
                           "direct", "expected a number >= 0"),
    "integer entry 10^400": ("s.json", '{"levels": [{"A": [[1' + "0" * 400 + ', 0]], "b": [1]}]}', "direct",
                             "beyond double precision"),
    "deep JSON": ("s.json", '{"levels": ' + "[" * 100_000 + "]" * 100_000 + "}", "direct", "nested too deeply"),
    "n = 10000, one dense row": ("s.json", {"levels": [{"A": [[1.0] * 10_000], "b": [1]}]}, "direct",
                                 "at most 2000 variables"),
    "10^4 levels": ("s.json", {"levels": [{"A": [[1]], "b": [1]}] * 10_000}, "direct", "at most 1000"),
}


@pytest.mark.parametrize("case", sorted(STACKS))
def test_stacks_are_refused_before_any_large_allocation(tmp_path, case):
    name, content, backend, fragment = STACKS[case]
    path = tmp_path / name
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    assert_refused(hqpbench("solve", path, "--backend", backend, cwd=tmp_path), 2, fragment)


def test_a_latin1_stack_is_refused(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_bytes('levels: [{name: "d\u00e9j\u00e0", A: [[1]], b: [1]}]\n'.encode("latin-1"))
    assert_refused(hqpbench("solve", path, cwd=tmp_path), 2, "not UTF-8 text")


# -- CAN configuration ---------------------------------------------------------------------------
DBC_HEAD = 'VERSION ""\n\nNS_ :\n\nBS_:\n\nBU_:\n\n'


def _message(frame_id, name, bits=32, scale=1e-6, lo=-10, hi=10):
    return (f"BO_ {frame_id} {name}: 8 Vector__XXX\n"
            f" SG_ position : 0|{bits}@1- ({scale},0) [{lo}|{hi}] \"rad\" Vector__XXX\n\n")


def _panda_can(tmp_path, dbc_messages, mapping, extra=""):
    joints = [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1", "panda_finger_joint2"]
    dbc = DBC_HEAD + "".join(dbc_messages) + "BO_ 128 SYNC: 6 Vector__XXX\n" \
        " SG_ step : 0|32@1+ (1,0) [0|4294967295] \"\" Vector__XXX\n" \
        " SG_ counter : 32|8@1+ (1,0) [0|255] \"\" Vector__XXX\n" \
        " SG_ joints : 40|8@1+ (1,0) [0|255] \"\" Vector__XXX\n"
    (tmp_path / "my.dbc").write_text(dbc)
    lines = [f"    {joint}: {{command: {mapping.get(joint, f'CMD{i}')}, velocity: null, counter: null}}"
             for i, joint in enumerate(joints)] + [f"    {k}: {v}" for k, v in mapping.items() if k not in joints]
    text = BASE + f"can:\n  dbc: my.dbc\n{extra}  mapping:\n" + "\n".join(lines) + "\n"
    return _experiment(tmp_path, text), joints


def _run_can(tmp_path, path):
    return hqpbench("run", path, "--can", "--interface", "virtual", "--channel", "hostile", "-o", tmp_path / "runs",
                    "--backend", "direct", "--quiet", cwd=tmp_path)


def test_two_joints_on_one_frame_id_are_refused(tmp_path):
    messages = [_message(0x100 + i, f"CMD{i}") for i in range(9)]
    messages[1] = _message(0x100, "CMD1")  # the same id as CMD0
    path, _ = _panda_can(tmp_path, messages, {})
    out = _run_can(tmp_path, path)
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
    assert "0x100" in out.stderr or "256" in out.stderr  # cantools or hqpbench names the shared id
    assert not (tmp_path / "runs").exists()  # found before the run started


def test_two_joints_mapped_onto_one_message_are_refused(tmp_path):
    path, _ = _panda_can(tmp_path, [_message(0x100 + i, f"CMD{i}") for i in range(9)], {"panda_joint2": "CMD0"})
    assert_refused(_run_can(tmp_path, path), 2, "are both mapped onto message CMD0")


def test_a_mapping_for_a_joint_the_robot_lacks_is_refused(tmp_path):
    path, _ = _panda_can(tmp_path, [_message(0x100 + i, f"CMD{i}") for i in range(10)],
                         {"RARM_JOINT0": "{command: CMD9}"})
    assert_refused(_run_can(tmp_path, path), 2, "'RARM_JOINT0', not a joint of the robot")


def test_a_coarse_position_signal_is_refused_unless_intended(tmp_path):
    messages = [_message(0x100 + i, f"CMD{i}") for i in range(9)]
    messages[0] = _message(0x100, "CMD0", bits=8, scale=1, lo=-128, hi=127)
    path, _ = _panda_can(tmp_path, messages, {})
    assert_refused(_run_can(tmp_path, path), 2, "steps 1 rad a bit, coarser than 0.001")
    path, _ = _panda_can(tmp_path, messages, {}, extra="  allow_coarse: true\n")
    out = _run_can(tmp_path, path)
    assert out.returncode == 0, out.stderr


def test_a_position_signal_too_short_for_the_joint_range_is_refused(tmp_path):
    messages = [_message(0x100 + i, f"CMD{i}") for i in range(9)]
    messages[0] = _message(0x100, "CMD0", bits=8, scale=1e-3, lo=-0.128, hi=0.127)
    path, _ = _panda_can(tmp_path, messages, {})
    assert_refused(_run_can(tmp_path, path), 2, "carries [-0.128, 0.127] rad, the joint moves in")


def test_a_malformed_dbc_is_bad_input_found_before_the_run(tmp_path):
    path, _ = _panda_can(tmp_path, [], {})
    (tmp_path / "my.dbc").write_text("BO_ this is not a DBC \x00\x01\n")
    assert_refused(_run_can(tmp_path, path), 2, "cannot read the DBC")
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("speed", ["0", "nan", "-1"])
def test_stream_speed_must_be_a_positive_number(tmp_path, speed):
    out = hqpbench("stream", tmp_path, "--speed", speed, "--interface", "virtual", cwd=tmp_path)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "--speed" in out.stderr


def test_paper_with_a_failing_run_is_one_line(tmp_path, monkeypatch, capsys):
    """In process: the run fails (solver failure), `hqpbench paper` says which and exits 3."""
    from hqpbench import cli, paper
    from hqpbench.experiment.runner import RunResult

    def failing(config, out_dir=None, **kw):
        return RunResult(Path(out_dir) / "x", "failed", 6, {}, "step 6: level 2 ('posture') could not be solved")

    monkeypatch.setattr(paper, "run_experiment", failing)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["paper", "--runs", str(tmp_path / "runs"), "-o", str(tmp_path / "plots")])
    err = capsys.readouterr().err
    assert exit_info.value.code == 3 and "Traceback" not in err
    assert "scenario1_prioritized: the run failed (step 6: level 2 ('posture') could not be solved)" in err
