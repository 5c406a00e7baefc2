"""hqpbench run: byte-identical series, and folders that survive Ctrl-C and solver failures."""

import json
import subprocess
import sys
from pathlib import Path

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


def test_solver_failure_leaves_a_failed_folder(tmp_path, monkeypatch):
    calls = {"n": 0}
    original = HierarchicalSolver.solve

    def failing(self, levels, n=None):
        calls["n"] += 1
        if calls["n"] > 10:
            raise LevelSolveError(1, "reaching", "infeasible", "daqp")
        return original(self, levels, n)

    monkeypatch.setattr(HierarchicalSolver, "solve", failing)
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
