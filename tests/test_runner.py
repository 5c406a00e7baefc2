"""hqpbench run: byte-identical series, and folders that survive Ctrl-C and solver failures."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from hqpbench.exceptions import LevelSolveError
from hqpbench.experiment import load_experiment, run_experiment
from hqpbench.hqp import HierarchicalSolver
from hqpbench.run_folder import RunFolder, read_csv

EXPORTS = ("q.csv", "qdot.csv", "tasks.csv", "margins.csv", "levels.csv")
STREAMS = tuple(f"series/{n}.bin" for n in ("q", "tasks", "margins", "shapes", "frames", "qdot", "levels"))

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "experiments" / "scenario1_prioritized.yaml"


def _short(steps=60):
    return load_experiment(SCENARIO, [("steps", steps)])


def test_same_file_gives_byte_identical_series(tmp_path):
    first = run_experiment(_short(), out_dir=tmp_path)
    second = run_experiment(_short(), out_dir=tmp_path)
    assert first.path != second.path  # never overwritten
    for name in (*EXPORTS, *STREAMS, "scene.json", "config.yaml", "overrides.yaml"):
        assert (first.path / name).read_bytes() == (second.path / name).read_bytes(), name


def test_ctrl_c_leaves_an_interrupted_folder_with_every_step_so_far(tmp_path):
    def interrupt(info):
        if info.step == 24:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_experiment(_short(), out_dir=tmp_path, on_step=interrupt)
    (run,) = tmp_path.iterdir()
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["status"] == "interrupted" and manifest["steps_completed"] == 25
    assert manifest["ended"] is not None
    _, q = read_csv(run / "q.csv")
    _, qdot = read_csv(run / "qdot.csv")
    assert len(q) == len(qdot) == 25
    reference = run_experiment(_short(25), out_dir=tmp_path / "ref")
    _, q_ref = read_csv(reference.path / "q.csv")
    assert (q == q_ref[:25]).all()  # nothing computed is lost or changed


def _failing_after(monkeypatch, solves: int):
    """HierarchicalSolver.solve raises LevelSolveError after ``solves`` calls; returns the original."""
    calls = {"n": 0}
    original = HierarchicalSolver.solve

    def failing(self, levels, n=None):
        calls["n"] += 1
        if calls["n"] > solves:
            raise LevelSolveError(1, "reaching", "infeasible", "daqp")
        return original(self, levels, n)

    monkeypatch.setattr(HierarchicalSolver, "solve", failing)
    return original


def test_solver_failure_leaves_a_failed_folder(tmp_path, monkeypatch):
    _failing_after(monkeypatch, 10)
    result = run_experiment(_short(), out_dir=tmp_path)
    assert result.status == "failed" and result.steps == 10
    manifest = json.loads((result.path / "manifest.json").read_text())
    assert manifest["status"] == "failed"
    assert "step 10: level 1 ('reaching') could not be solved by daqp" in manifest["error"]
    _, q = read_csv(result.path / "q.csv")
    _, qdot = read_csv(result.path / "qdot.csv")
    assert len(qdot) == 10 and len(q) == 11  # the state the solver failed at is kept, to reproduce it
    summary = json.loads((result.path / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["steps_completed"] == 10


def test_the_failed_step_is_saved_as_a_stack_that_solve_replays(tmp_path, monkeypatch):
    """The stack of the step a level failed on is kept (failed_step.json), bit for bit the one
    a --record-stacks run of the same file records at that step; `hqpbench solve` reads it and
    `benchmark --record` takes it as a problem."""
    from hqpbench.benchmark.sets import recorded
    from hqpbench.stackfile import load_stack

    original = _failing_after(monkeypatch, 10)
    result = run_experiment(_short(), out_dir=tmp_path / "failed")
    monkeypatch.setattr(HierarchicalSolver, "solve", original)
    saved = result.path / "failed_step.json"
    assert result.status == "failed" and "its stack: failed_step.json" in result.error
    manifest = json.loads((result.path / "manifest.json").read_text())
    assert "failed_step.json" in manifest["files"]
    stack = load_stack(saved)
    assert stack.description.startswith("step 10 of ") and "could not be solved" in stack.description
    _, stacks = RunFolder.open(run_experiment(_short(11), out_dir=tmp_path / "ref", record_stacks=True).path).stacks()
    assert [lv.name for lv in stack.levels] == [e["name"] for e in stacks[10]]
    for level, entry in zip(stack.levels, stacks[10]):
        for key in ("A", "b", "C", "d"):
            np.testing.assert_array_equal(getattr(level, key), entry[key])
        assert level.rho == entry["rho"]
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "solve", str(saved), "--backend", "direct", "--json"],
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    replay = np.array(json.loads(out.stdout)["x"])
    np.testing.assert_allclose(replay, HierarchicalSolver(backend="direct").solve(stack.levels).x, atol=1e-12)
    problems = recorded(result.path)  # no recorded stacks: the failed step alone
    assert [p.name for p in problems] == ["failed_step0010"] and problems[0].step == 10


def test_cli_run_records_overrides_and_prints_the_folder(tmp_path):
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "run", str(SCENARIO), "-o", str(tmp_path),
                          "--set", "steps=15", "--set", "levels[0].tasks[0].gain=0.4", "--quiet"],
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    (run,) = tmp_path.iterdir()
    assert f"run folder: {run}" in out.stdout and "reaching" in out.stdout
    assert yaml.safe_load((run / "overrides.yaml").read_text()) == ["steps=15", "levels[0].tasks[0].gain=0.4"]
    config = yaml.safe_load((run / "config.yaml").read_text())
    assert config["steps"] == 15 and config["levels"][0]["tasks"][0]["gain"] == 0.4
    manifest = json.loads((run / "manifest.json").read_text())
    assert "--set" in manifest["command"] and manifest["git"] is None or "commit" in manifest["git"]


def test_cli_run_refuses_an_unknown_solver_before_running(tmp_path):
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "run", str(SCENARIO), "-o", str(tmp_path),
                          "--set", "steps=5", "--set", "solver.solver=nosuchsolver", "--quiet"],
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().startswith(f"error: {SCENARIO}: solver: cvxpy QP solver 'NOSUCHSOLVER' is not "
                                         "installed; installed: CLARABEL")
    assert not tmp_path.exists() or not any(tmp_path.iterdir())


def test_any_urdf_runs_the_same_way(tmp_path):
    config = load_experiment(Path(__file__).parent / "data" / "panda_reach.yaml")
    result = run_experiment(config, out_dir=tmp_path)
    assert result.status == "completed"
    reach = result.summary["tasks"]["reach"]
    assert reach["initial"] > 0.1 and reach["final"] < 1e-3
    assert result.summary["tasks"]["joint_limits"]["max"] <= 1e-6


def test_real_sigint_exits_130_and_marks_the_folder_interrupted(tmp_path):
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-m", "hqpbench.cli", "run", str(SCENARIO), "-o", str(tmp_path),
                             "--set", "steps=100000", "--quiet"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not list(tmp_path.glob("*/manifest.json")) and time.time() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)  # let it compute some steps
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err
    (run,) = tmp_path.iterdir()
    assert f"the run folder {run}" in err or f"the run folder {run.resolve()}" in err
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["status"] == "interrupted" and manifest["steps_completed"] > 10
    _, qdot = read_csv(run / "qdot.csv")
    assert len(qdot) == manifest["steps_completed"]


def test_memory_follows_the_steps_computed_not_the_steps_planned(tmp_path):
    import tracemalloc

    def stop(info):
        if info.step == 3:
            raise KeyboardInterrupt

    config = load_experiment(SCENARIO, [("steps", 10_000_000)])  # 100 000 s planned
    tracemalloc.start()
    with pytest.raises(KeyboardInterrupt):
        run_experiment(config, out_dir=tmp_path, on_step=stop, backend="direct")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 100e6  # preallocating 10^7 rows of q alone would take 2.7 GB


def _start_run(tmp_path, *args, steps=100000):
    return subprocess.Popen([sys.executable, "-m", "hqpbench.cli", "run", str(SCENARIO), "-o", str(tmp_path),
                             "--set", f"steps={steps}", "--backend", "direct", "--quiet", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_steps(run_parent, rows, timeout=120):
    import time

    deadline = time.time() + timeout
    while time.time() < deadline:
        streams = list(run_parent.glob("*/series/qdot.bin"))
        if streams and streams[0].stat().st_size >= rows * 34 * 8:
            return streams[0].parent.parent
        time.sleep(0.05)
    raise AssertionError("the run never wrote its first steps")


KILLED_WRITER = """
import sys, time
from hqpbench.experiment import load_experiment, run_experiment
config = load_experiment(sys.argv[1], [("steps", 100000)])
def on_step(info):  # the test's own clock: a line per step computed
    sys.stdout.write(f"{info.step}\\n")
    sys.stdout.flush()
run_experiment(config, out_dir=sys.argv[2], on_step=on_step, backend="direct")
"""


def test_sigkill_loses_at_most_the_last_second_and_readers_still_read_the_folder(tmp_path):
    import signal
    import threading
    import time

    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(SCENARIO), str(tmp_path / "runs")], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = []  # (wall time, step) as the writer reported them

    def read():
        for line in proc.stdout:
            seen.append((time.monotonic(), int(line)))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    deadline = time.monotonic() + 120
    while (not seen or seen[-1][0] - seen[0][0] < 3.0) and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    killed = time.monotonic()
    proc.wait(timeout=30)
    reader.join(timeout=10)
    done_before = max(k for t, k in seen if t <= killed - 1.0) + 1  # steps completed > 1 s before the kill
    (path,) = (tmp_path / "runs").iterdir()
    run = RunFolder.open(path)
    assert run.status == "crashed" and run.steps >= done_before > 100
    n = run.states - 1  # configurations reached by a recorded step
    assert n in (run.steps - 1, run.steps)
    np.testing.assert_allclose(run.q.data[1:n + 1, 1:], run.q.data[:n, 1:] + 0.01 * run.qdot.data[:n, 1:],
                               atol=1e-12)  # a consistent prefix: each q follows from the recorded qdot
    plot = subprocess.run([sys.executable, "-m", "hqpbench.cli", "plot", str(path), "-o", str(tmp_path / "p"),
                           "--format", "png"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert plot.returncode == 0, plot.stderr
    assert "status crashed" in plot.stderr and f"{run.steps} complete steps" in plot.stderr
    assert "Traceback" not in plot.stderr
    stream = subprocess.run([sys.executable, "-m", "hqpbench.cli", "stream", str(path), "--fast",
                             "--interface", "virtual", "--channel", "killed", "--log", str(tmp_path / "sent.log")],
                            capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert stream.returncode == 0, stream.stderr
    assert f"streamed {n} steps" in stream.stdout and "status crashed" in stream.stderr  # command k needs q_k+1
    listing = subprocess.run([sys.executable, "-m", "hqpbench.cli", "runs", str(tmp_path / "runs"), "--json"],
                             capture_output=True, text=True, cwd=ROOT, timeout=120)
    (entry,) = json.loads(listing.stdout)
    assert entry["status"] == "crashed" and entry["steps"] == run.steps


@pytest.mark.parametrize("sig, code", [("SIGTERM", 143), ("SIGHUP", 129)])
def test_sigterm_and_sighup_end_the_run_as_interrupted(tmp_path, sig, code):
    import signal

    proc = _start_run(tmp_path)
    _wait_for_steps(tmp_path, 300)
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert "Traceback" not in err and f"interrupted ({sig})" in err
    (path,) = tmp_path.iterdir()
    run = RunFolder.open(path)  # checks every file's size and checksum against the manifest
    assert run.status == "interrupted" and run.manifest["error"].startswith(f"{sig} at step")
    assert len(run.qdot) == run.manifest["steps_completed"] == run.steps > 300
    _, qdot = read_csv(path / "qdot.csv")
    assert len(qdot) == run.steps


@pytest.mark.parametrize("gap", [0.05, 0.3])
def test_a_second_ctrl_c_during_the_final_write_cannot_corrupt_it(tmp_path, gap):
    import signal
    import time

    proc = _start_run(tmp_path)
    _wait_for_steps(tmp_path, 3000)  # enough steps that writing the CSV files takes a while
    proc.send_signal(signal.SIGINT)
    time.sleep(gap)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    (path,) = tmp_path.iterdir()
    run = RunFolder.open(path)
    assert run.status == "interrupted" and run.steps == run.manifest["steps_completed"] >= 3000
    assert not list(path.glob(".*.tmp"))


def test_ctrl_c_held_down_until_the_process_exits_still_gives_exit_130(tmp_path):
    """Signals every 2 ms from the first until the process is gone: some land while the folder is
    written, some after the run's handler is gone (the CLI's last lines, interpreter shutdown).
    None may turn the clean exit 130 into death by SIGINT or a traceback."""
    import signal
    import time

    proc = _start_run(tmp_path)
    _wait_for_steps(tmp_path, 300)
    sent = 0
    while proc.poll() is None and sent < 20000:
        try:
            proc.send_signal(signal.SIGINT)
        except ProcessLookupError:
            break
        sent += 1
        time.sleep(0.002)
    _, err = proc.communicate(timeout=120)
    assert sent > 1
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    (path,) = tmp_path.iterdir()
    run = RunFolder.open(path)
    assert run.status == "interrupted" and run.steps == run.manifest["steps_completed"] >= 300


def test_a_full_disk_fails_the_run_with_one_line_and_a_readable_folder(tmp_path):
    import os

    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(disk)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.decode().strip()}")
    try:
        proc = _start_run(disk)
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 3, err
        assert "Traceback" not in err
        (line,) = [line for line in err.splitlines() if line.startswith("error:")]
        assert "the disk is full" in line
        (path,) = disk.iterdir()
        run = RunFolder.open(path)
        assert run.status == "failed" and "disk is full" in run.manifest["error"]
        assert run.steps == run.manifest["steps_completed"] > 100
        assert f"status: failed after {run.steps} of 100000 steps" in out
    finally:
        subprocess.run(["umount", str(disk)], check=False)


def test_a_signal_swallowed_by_the_code_it_lands_in_still_stops_the_run(tmp_path):
    """A real SIGINT whose KeyboardInterrupt is caught by a library (here the step callback,
    catching BaseException): the run still ends at the next step boundary, as interrupted."""
    import os
    import signal
    import time

    def swallow(info):
        if info.step == 5:
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)
            except BaseException:  # noqa: BLE001 - the point of the test
                pass

    with pytest.raises(KeyboardInterrupt):
        run_experiment(_short(), out_dir=tmp_path, on_step=swallow, backend="direct")
    (path,) = tmp_path.iterdir()
    run = RunFolder.open(path)
    assert run.status == "interrupted" and run.steps == run.manifest["steps_completed"] == 6


def test_the_pairs_stream_holds_each_pairs_closest_points_and_their_distance(tmp_path):
    """Recorded for the viewer: per state and pair, d and the two closest points. Checked
    against geometry (|a - b| = d when apart) and against the collision task's own margin
    column, min over pairs of (d - d_min), recorded from another code path."""
    result = run_experiment(_short(40), out_dir=tmp_path)
    run = RunFolder.open(result.path)
    names, pairs = run.pairs()
    scene_pairs = run.scene.pairs
    assert names == [p["name"] for p in scene_pairs] and len(names) == 33
    assert pairs.shape == (41, 33, 7)
    d, a, b = pairs[..., 0], pairs[..., 1:4], pairs[..., 4:7]
    assert (d > 0).all()
    np.testing.assert_allclose(np.linalg.norm(a - b, axis=2), d, atol=2e-6)  # float32 points
    d_min = np.array([p["d_min"] for p in scene_pairs])
    np.testing.assert_allclose((d - d_min).min(axis=1), run.margins["collision"], atol=1e-6)


def test_a_step_callback_sees_the_stack_that_gave_its_command(tmp_path):
    seen = []
    run_experiment(_short(6), out_dir=tmp_path, backend="direct", on_step=seen.append)
    assert [info.step for info in seen] == list(range(6))
    for info in seen:
        assert [lv.name for lv in info.levels] == ["constraints", "reaching", "gaze"]
        # solved again from scratch: the same qdot (warm and cold answers agree on this stack)
        again = HierarchicalSolver(backend="direct").solve(list(info.levels)).x
        assert np.allclose(again, info.qdot, atol=1e-9, rtol=0)
    assert not np.allclose(seen[0].levels[1].A, seen[-1].levels[1].A)  # each step its own rows
