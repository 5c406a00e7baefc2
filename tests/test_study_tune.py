"""hqpbench tune: Optuna's study in the folder, every trial an ordinary run folder, the best
(or the Pareto set) as experiment files that run, constraints respected, resume continues the
same study, and the shipped tuning of Scenario 2 improves on the hand-tuned values."""

import csv
import json
import math

import optuna
import pytest
from study_files import ROOT, SCENARIO1, series_bytes, write

from hqpbench.experiment import load_experiment, run_experiment
from hqpbench.run_folder import RunFolder
from hqpbench.study import load_tune
from hqpbench.study.tune import run_tune


def _trials(path):
    with open(path / "trials.csv") as f:
        return list(csv.DictReader(f))


def _tune_file(tmp_path, name="small", **extra):
    doc = {"experiment": SCENARIO1, "set": {"steps": 15, "solver.backend": "direct"},
           "parameters": {"levels[0].tasks[0].gain": {"range": [0.1, 1.0], "log": True},
                          "levels[0].rho": {"range": [0.01, 0.3], "log": True}},
           "metrics": {"reach": {"series": "tasks", "column": "reaching", "reduce": "final"},
                       "shaky": {"series": "qdot", "column": "all", "reduce": "total_variation"}},
           "objectives": [{"metric": "reach", "direction": "minimize"}], "trials": 6, "batch": 2, "seed": 3}
    doc.update(extra)
    return write(tmp_path, name, doc)


def test_the_study_is_optunas_and_every_trial_is_a_run(tmp_path):
    spec = load_tune(_tune_file(tmp_path))
    result = run_tune(spec, workers=2)
    study = optuna.load_study(study_name="small", storage=f"sqlite:///{result.path / 'study.db'}")
    assert len(study.trials) == 6 and all(t.state.name == "COMPLETE" for t in study.trials)
    # trial 0 is the experiment's own values (the start of the search)
    assert study.trials[0].params == {"levels[0].tasks[0].gain": 0.5, "levels[0].rho": 0.1}
    for trial in study.trials:
        run = RunFolder.open(result.path / trial.user_attrs["run"])
        assert trial.values[0] == run.tasks["reaching"][-1]  # the objective is the series itself
        config = load_experiment(SCENARIO1, [*spec.fixed, *trial.params.items()])
        assert series_bytes(run.path) == series_bytes(run_experiment(config, tmp_path).path)
    best = min(study.trials, key=lambda t: t.values[0])
    assert [b["number"] for b in result.best] == [best.number]


def test_the_best_trial_is_a_ready_to_run_experiment_file(tmp_path):
    result = run_tune(load_tune(_tune_file(tmp_path)), workers=1)
    (best,) = result.best
    config = load_experiment(result.path / "best.yaml")
    run = run_experiment(config, tmp_path)
    assert run.status == "completed" and run.steps == 15
    assert RunFolder.open(run.path).tasks["reaching"][-1] == best["values"][0]


def test_constraints_decide_which_trial_is_best(tmp_path):
    loose = run_tune(load_tune(_tune_file(tmp_path, "loose")), workers=1)
    rows = _trials(loose.path)
    shaky = sorted(float(r["shaky"]) for r in rows)
    bound = shaky[len(shaky) // 2]  # about half the trials are infeasible under this bound
    tight = run_tune(load_tune(_tune_file(tmp_path, "tight", constraints=[{"metric": "shaky", "max": bound}])),
                     workers=1)
    feasible = [r for r in _trials(tight.path) if float(r["shaky"]) <= bound]
    (best,) = tight.best
    assert best["number"] == int(min(feasible, key=lambda r: float(r["reach"]))["number"])
    for r in _trials(tight.path):
        assert r["feasible"] == str(int(float(r["shaky"]) <= bound))


def test_several_objectives_give_the_feasible_pareto_set(tmp_path):
    path = _tune_file(tmp_path, "pareto", objectives=[{"metric": "reach", "direction": "minimize"},
                                                      {"metric": "shaky", "direction": "minimize"}], trials=8)
    result = run_tune(load_tune(path), workers=2)
    rows = [(int(r["number"]), float(r["reach"]), float(r["shaky"])) for r in _trials(result.path)]
    front = {n for n, a, b in rows if not any(a2 <= a and b2 <= b and (a2 < a or b2 < b) for _, a2, b2 in rows)}
    assert {b["number"] for b in result.best} == front
    assert sorted(p.name for p in (result.path / "pareto").iterdir()) == [f"trial-{n:04d}.yaml" for n in sorted(front)]
    assert (result.path / "figures" / "pareto.png").is_file()


def test_a_seeded_study_proposes_the_same_trials_on_any_engine(tmp_path):
    one = run_tune(load_tune(_tune_file(tmp_path, "a")), workers=1)
    two = run_tune(load_tune(_tune_file(tmp_path, "b")), workers=2)
    keep = lambda rows: [{k: v for k, v in r.items() if k != "run"} for r in rows]  # noqa: E731
    assert keep(_trials(one.path)) == keep(_trials(two.path))


def test_resume_continues_the_same_study(tmp_path):
    first = run_tune(load_tune(_tune_file(tmp_path, "grow", trials=4)), workers=1)
    before = _trials(first.path)
    more = run_tune(load_tune(_tune_file(tmp_path, "grow", trials=6)), workers=1, resume=first.path)
    after = _trials(more.path)
    assert more.path == first.path and len(after) == 6 and after[:4] == before
    manifest = json.loads((first.path / "manifest.json").read_text())
    assert manifest["status"] == "completed" and len(manifest["resumed"]) == 1


def test_a_failed_trial_is_told_failed_and_the_study_goes_on(tmp_path):
    # obstacle positions from the torso to far away: some trials are refused when built
    path = _tune_file(tmp_path, "fails", parameters={"obstacles[0].position[0]": {"range": [-0.2, 0.4]}},
                      trials=6, start="none")
    result = run_tune(load_tune(path), workers=1)
    states = [r["state"] for r in _trials(result.path)]
    assert len(states) == 6 and "FAIL" in states and "COMPLETE" in states
    failed = [r for r in _trials(result.path) if r["state"] == "FAIL"]
    assert all("initial posture" in r["error"] for r in failed)


def test_the_shipped_tuning_improves_on_the_hand_tuned_scenario_2(tmp_path):
    """A 12-trial budget of experiments/tune_scenario2.yaml: trial 0 is the hand-tuned
    experiment, and the best feasible trial holds the vision field longer."""
    text = (ROOT / "experiments" / "tune_scenario2.yaml").read_text()
    assert "\ntrials: 60\n" in text
    path = tmp_path / "tune_small.yaml"
    path.write_text(text.replace("\ntrials: 60\n", "\ntrials: 12\n").replace(
        "experiment: scenario2.yaml", f"experiment: {ROOT / 'experiments' / 'scenario2.yaml'}").replace(
        "output: {dir: tunes}", f"output: {{dir: {tmp_path / 'out'}}}"))
    spec = load_tune(path)
    result = run_tune(spec, workers=2)
    rows = _trials(result.path)
    first = rows[0]
    assert first["feasible"] == "1"  # the hand-tuned values meet both constraints
    (best,) = result.best
    assert best["values"][0] > float(first["held"]) + 1.0  # at least a second longer
    winner = next(r for r in rows if int(r["number"]) == best["number"])
    assert float(winner["reach"]) <= 1e-8 and float(winner["shaky"]) <= 1.0
    assert not math.isnan(float(winner["held"]))
    assert (result.path / "figures" / "history.png").is_file()


@pytest.mark.parametrize("extra, key, message", [
    ({"objectives": []}, "objectives", "expected objectives"),
    ({"objectives": [{"metric": "nope"}]}, "objectives[0].metric", "expected one of reach, shaky"),
    ({"objectives": [{"metric": "reach", "direction": "down"}]}, "objectives[0].direction", "minimize, maximize"),
    ({"constraints": [{"metric": "reach", "max": 1, "min": 0}]}, "constraints[0]", "exactly one of max or min"),
    ({"trials": 0}, "trials", "an integer in [1, 100000]"),
    ({"sampler": "grid"}, "sampler", "tpe, nsga2, random"),
    ({"parameters": {"obstacles[0].position": {"values": [[0.3, 0.0, 1.15]]}}}, "parameters.obstacles[0].position",
     "categorical"),
])
def test_a_bad_tuning_file_is_one_line_and_exit_2(tmp_path, extra, key, message):
    import subprocess
    import sys

    path = _tune_file(tmp_path, "bad", **extra)
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "tune", str(path), "--quiet"], capture_output=True,
                         text=True, timeout=120)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1, out.stderr
    assert str(path) in lines[0] and key in lines[0] and message in lines[0], lines[0]


def test_a_signal_stops_a_tuning_whose_resume_completes_the_budget(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    path = _tune_file(tmp_path, "stopped", set={"steps": 300, "solver.backend": "direct"}, trials=6)
    proc = subprocess.Popen([sys.executable, "-m", "hqpbench.cli", "tune", str(path), "--workers", "2", "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list((tmp_path / "out").glob("*/runs/*/*/heartbeat")) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "Traceback" not in err, err
    (folder,) = (tmp_path / "out").iterdir()
    assert f"--resume {folder}" in err or f"--resume {folder.resolve()}" in err  # the folder is named
    assert json.loads((folder / "manifest.json").read_text())["status"] == "interrupted"
    study = optuna.load_study(study_name="stopped", storage=f"sqlite:///{folder / 'study.db'}")
    assert study.trials and all(t.state.name in ("COMPLETE", "FAIL") for t in study.trials)  # none left running
    again = subprocess.run([sys.executable, "-m", "hqpbench.cli", "tune", str(path), "--resume", str(folder),
                            "--quiet"], capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert again.returncode == 0, again.stderr
    trials = optuna.load_study(study_name="stopped", storage=f"sqlite:///{folder / 'study.db'}").trials
    counted = [t for t in trials if t.state.name == "COMPLETE" or "error" in t.user_attrs]
    assert len(counted) == 6 and all(t.state.name == "COMPLETE" for t in counted)  # the budget, whole
    assert any(t.user_attrs.get("interrupted") for t in trials)  # the stopped ones are marked, not counted


def test_a_shipped_tuning_shrinks_from_the_command_line(tmp_path):
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "tune", "tune_scenario2", "--set", "steps=30",
                          "--trials", "2", "-o", str(tmp_path), "--quiet", "--workers", "1", "--json"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode in (0, 3), out.stderr  # 3: no trial met the constraints in 30 steps
    (folder,) = tmp_path.iterdir()
    study = optuna.load_study(study_name="tune_scenario2", storage=f"sqlite:///{folder / 'study.db'}")
    assert len(study.trials) == 2
    import csv

    with open(folder / "trials.csv") as f:
        met = sum(row["feasible"] == "1" for row in csv.DictReader(f))
    text = subprocess.run([sys.executable, "-m", "hqpbench.cli", "tune", "tune_scenario2", "--set", "steps=30",
                           "--trials", "2", "--resume", str(folder), "--quiet"], capture_output=True, text=True,
                          timeout=600).stdout
    assert f"2 trials: {met} met every constraint, 2 kept from before" in text


def test_one_writer_per_tuning_folder(tmp_path):
    import subprocess
    import sys
    import time

    path = _tune_file(tmp_path, "locked", set={"steps": 3000, "solver.backend": "direct"}, trials=4)
    proc = subprocess.Popen([sys.executable, "-m", "hqpbench.cli", "tune", str(path), "--workers", "1", "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list((tmp_path / "out").glob("*/runs/*/*/heartbeat")) and time.monotonic() < deadline:
        time.sleep(0.05)
    try:
        (folder,) = (tmp_path / "out").iterdir()
        second = subprocess.run([sys.executable, "-m", "hqpbench.cli", "tune", str(path), "--resume", str(folder),
                                 "--quiet"], capture_output=True, text=True, timeout=300)
        assert second.returncode == 2 and f"another process writes this folder (pid {proc.pid} on" in second.stderr
    finally:
        proc.kill()
        proc.communicate(timeout=60)
