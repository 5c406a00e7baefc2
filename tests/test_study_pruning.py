"""Pruned tunings: a trial that cannot win stops early as "pruned", counted in the budget,
its run folder whole and saying where it stopped; every decision follows the median rule
recomputed here from the intermediate values in Optuna's own study; the same trials on any
engine; bad pruner settings are one line."""

import csv
import json
import subprocess
import sys

import numpy as np
import optuna
import pytest
from run_cli import hqpbench, one_line_refusal
from study_files import SCENARIO1, write

from hqpbench.run_folder import RunFolder
from hqpbench.study import load_tune
from hqpbench.study.tune import run_tune

EVERY, STEPS, TRIALS, BATCH, STARTUP = 5, 40, 8, 2, 2


def _tune_file(tmp_path, name="pruned", **extra):
    doc = {"experiment": SCENARIO1, "set": {"steps": STEPS, "solver.backend": "direct"},
           # slow gains leave the hand far: their mean residual so far is above the median early
           "parameters": {"levels[0].tasks[0].gain": {"range": [0.05, 2.0], "log": True}},
           "metrics": {"far": {"series": "tasks", "column": "reaching", "reduce": "mean"},
                       "shaky": {"series": "qdot", "column": "all", "reduce": "total_variation"}},
           "objectives": [{"metric": "far", "direction": "minimize"}], "trials": TRIALS, "batch": BATCH,
           "seed": 1, "sampler": "random", "start": "none",
           "pruner": {"kind": "median", "every": EVERY, "startup": STARTUP}}
    doc.update(extra)
    return write(tmp_path, name, doc)


def _study(result):
    return optuna.load_study(study_name=result.path.name.rsplit("-", 2)[0],
                             storage=f"sqlite:///{result.path / 'study.db'}")


def _median_says_prune(told, trial, step):
    """Optuna's median rule, written out: prune when the trial's best value so far is worse than
    the median of the completed trials' values at this step (after STARTUP completed trials)."""
    if len(told) < STARTUP:
        return False
    best = min(v for s, v in trial.intermediate_values.items() if s <= step)
    at_step = [t.intermediate_values[step] for t in told if step in t.intermediate_values]
    return bool(at_step) and best > np.nanpercentile(at_step, 50)


def test_pruned_trials_stop_where_the_median_rule_says(tmp_path):
    result = run_tune(load_tune(_tune_file(tmp_path)), workers=1)
    trials = _study(result).trials
    states = [t.state.name for t in trials]
    assert len(trials) == TRIALS and set(states) <= {"COMPLETE", "PRUNED"}, states  # pruned count in the budget
    assert "PRUNED" in states and "COMPLETE" in states, states
    assert result.pruned == states.count("PRUNED")
    for trial in trials:
        # asked in batches, told in order: the trials this one was compared with
        told = [t for t in trials if t.number < trial.number - trial.number % BATCH and t.state.name == "COMPLETE"]
        steps = sorted(trial.intermediate_values)
        assert steps == list(range(EVERY, steps[-1] + 1, EVERY))
        decisions = [_median_says_prune(told, trial, s) for s in steps]
        run = RunFolder.open(result.path / trial.user_attrs["run"])
        if trial.state.name == "PRUNED":
            assert decisions[-1] and not any(decisions[:-1]), (trial.number, decisions)
            assert run.status == "pruned" and run.steps == steps[-1]
            assert f"pruned at step {steps[-1]}" in run.manifest["error"]
            # the value reported is the metric of the steps run so far, recomputed from the folder
            assert trial.intermediate_values[steps[-1]] == pytest.approx(np.mean(run.tasks["reaching"][:steps[-1]]))
        else:
            assert not any(decisions), (trial.number, decisions)
            assert run.status == "completed" and run.steps == STEPS
            assert trial.values[0] == pytest.approx(np.mean(run.tasks["reaching"]))
    with open(result.path / "trials.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["state"] for r in rows] == states
    assert all(r["error"].startswith("pruned at step") for r in rows if r["state"] == "PRUNED")


def test_pruning_decides_the_same_on_any_engine(tmp_path):
    one = run_tune(load_tune(_tune_file(tmp_path, "a")), workers=1)
    two = run_tune(load_tune(_tune_file(tmp_path, "b")), workers=2)

    def table(result):
        with open(result.path / "trials.csv") as f:
            return [{k: v for k, v in r.items() if k != "run"} for r in csv.DictReader(f)]

    assert table(one) == table(two)
    assert [t.intermediate_values for t in _study(one).trials] == [t.intermediate_values for t in _study(two).trials]


@pytest.mark.parametrize("kind", ["successive_halving", "hyperband"])
def test_other_pruners_run_and_count_pruned_trials_in_the_budget(tmp_path, kind):
    result = run_tune(load_tune(_tune_file(tmp_path, kind, pruner={"kind": kind, "every": EVERY})), workers=1)
    trials = _study(result).trials
    assert len(trials) == TRIALS and all(t.state.name in ("COMPLETE", "PRUNED") for t in trials)
    for t in trials:
        run = RunFolder.open(result.path / t.user_attrs["run"])
        assert run.status == ("pruned" if t.state.name == "PRUNED" else "completed")
        assert run.steps == (max(t.intermediate_values) if t.state.name == "PRUNED" else STEPS)


def test_the_command_line_pruner_replaces_the_files(tmp_path):
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "tune", str(_tune_file(tmp_path)), "--quiet",
                          "--workers", "1", "--pruner", "none", "--json"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["pruned"] == 0
    kept = (tmp_path / "out").glob("pruned-*/tune.yaml")
    assert [p.read_text().count("pruner: none") for p in kept] == [1]


@pytest.mark.parametrize("extra, key, message", [
    ({"pruner": "patience"}, "pruner", "none, median, successive_halving, hyperband"),
    ({"pruner": {"kind": "median", "reduction_factor": 3}}, "pruner.reduction_factor", "does not apply"),
    ({"pruner": {"kind": "median", "every": 0}}, "pruner.every", "an integer in [1"),
    ({"objectives": [{"metric": "far"}, {"metric": "shaky"}]}, "pruner", "exactly one objective"),
    ({"metrics": {"far": {"run": "step_ms"}}}, "pruner", "known only at the end"),
    ({"metrics": {"far": {"series": "timing", "column": "solve", "reduce": "mean"}}}, "pruner", "prunable series"),
])
def test_a_bad_pruner_is_one_line_and_exit_2(tmp_path, extra, key, message):
    path = _tune_file(tmp_path, "bad", **extra)
    one_line_refusal(hqpbench("tune", path, "--quiet", timeout=120), str(path), key, message)
