"""Metrics of a run folder against closed forms of the series written into it."""

import math

import numpy as np
import pytest

from hqpbench.exceptions import InputFileError
from hqpbench.run_folder import RunFacts, RunFolder, RunWriter, Scene, stream_specs, summarize
from hqpbench.study.metrics import check_columns, evaluate, metrics
from hqpbench.yamlio import Node

DT, STEPS = 0.01, 100


def _run(tmp_path, status="completed"):
    """tasks: reach = 1 - t (a ramp), wave = sin(2 pi t); margins: m = 0.5 - t, nan for t < 0.1;
    qdot: (t, 2t) for j0, j1; timing total 1 ms, solve 0.4 ms."""
    specs = stream_specs(("j0", "j1"), ("reach", "wave"), ["m"], ("constraints",), [], [])
    writer = RunWriter.create(tmp_path, "unit", {}, RunFacts("unit", DT), {"robot": "x"}, [], specs, Scene())
    for k in range(STEPS + 1):
        t = k * DT
        writer.state(q=[t, t], tasks=[1 - t, math.sin(2 * math.pi * t)], margins=[np.nan if t < 0.1 else 0.5 - t],
                     shapes=[], frames=[])
        if k < STEPS:
            writer.step(qdot=[t, 2 * t], levels=[0, 0, 0, 0, float(k == 5), 0],
                        timing=[1e-4, 2e-4, 4e-4, 1e-4, 2e-4, 1e-3])
    writer.manifest["steps_completed"] = STEPS
    writer.finish(status, None, summarize)
    return RunFolder.open(writer.path)


def _values(run, doc):
    return evaluate(run, metrics(Node(doc, "sweep.yaml", "metrics")))


def test_reducers_equal_the_closed_forms_of_the_series(tmp_path):
    run = _run(tmp_path)
    got = _values(run, {
        "final": {"series": "tasks", "column": "reach", "reduce": "final"},
        "initial": {"series": "tasks", "column": "reach", "reduce": "initial"},
        "min": {"series": "tasks", "column": "wave", "reduce": "min"},
        "max": {"series": "tasks", "column": "wave", "reduce": "max"},
        "mean": {"series": "tasks", "column": "reach", "reduce": "mean"},
        "integral": {"series": "tasks", "column": "reach", "reduce": "integral"},
        "tv": {"series": "tasks", "column": "wave", "reduce": "total_variation"},
        "tv_all": {"series": "qdot", "column": "all", "reduce": "total_variation"},
        "crossed": {"series": "tasks", "column": "reach", "reduce": "time_to", "below": 0.25},
        "never": {"series": "tasks", "column": "reach", "reduce": "time_to", "below": -1.0},
        "held": {"series": "tasks", "column": "reach", "reduce": "time_to", "below": -1.0, "never": "end"},
        "at_end": {"series": "tasks", "column": "reach", "reduce": "time_to", "below": 1e-9},
        "above": {"series": "tasks", "column": "wave", "reduce": "time_above", "above": 0.0},
    })
    t = np.arange(STEPS + 1) * DT
    assert got["final"] == pytest.approx(0.0, abs=1e-12) and got["initial"] == 1.0
    assert got["min"] == pytest.approx(-1.0, abs=1e-3) and got["max"] == pytest.approx(1.0, abs=1e-3)
    assert got["mean"] == pytest.approx(0.5)
    assert got["integral"] == pytest.approx(0.5, abs=1e-12)  # exact for a ramp, trapezoidal
    assert got["tv"] == pytest.approx(4.0, rel=1e-3)  # a full sine period goes up 2 and down 2
    assert got["tv_all"] == pytest.approx(math.hypot(1, 2) * DT * (STEPS - 1))
    assert got["crossed"] == pytest.approx(t[np.argmax(1 - t < 0.25)])
    assert math.isnan(got["never"])  # never crossed: no value, not the run's end
    assert got["held"] == pytest.approx(t[-1])  # never: end asks for how long it held
    assert got["at_end"] == pytest.approx(t[-1])  # crossed at the last state: the end, a value
    assert got["above"] == pytest.approx(DT * np.count_nonzero(np.sin(2 * np.pi * t) > 0.0))  # half the period


def test_margins_undefined_at_some_steps_count_as_not_crossed(tmp_path):
    run = _run(tmp_path)
    got = _values(run, {"gone": {"series": "margins", "column": "m", "reduce": "time_to", "below": 0.0},
                        "first": {"series": "margins", "column": "m", "reduce": "initial"}})
    assert got["gone"] == pytest.approx(0.51)  # 0.5 - t < 0 first at t = 0.51
    assert got["first"] == pytest.approx(0.4)  # the first defined value, at t = 0.1


def test_run_facts_come_from_the_manifest_and_the_timing(tmp_path):
    run = _run(tmp_path)
    got = _values(run, {"ok": {"run": "completed"}, "n": {"run": "steps"}, "cost": {"run": "step_ms"},
                        "solve": {"run": "solve_ms"}, "fb": {"run": "fallbacks"}, "d": {"run": "duration"}})
    assert got == {"ok": 1.0, "n": 100.0, "cost": pytest.approx(1.0), "solve": pytest.approx(0.4), "fb": 1.0,
                   "d": pytest.approx(1.0)}


@pytest.mark.parametrize("doc, message", [
    ({"x": {"series": "nope", "column": "a", "reduce": "final"}}, "expected one of q, qdot"),
    ({"x": {"series": "tasks", "column": "a", "reduce": "median"}}, "expected one of initial"),
    ({"x": {"series": "tasks", "column": "a", "reduce": "time_to"}}, "exactly one of below or above"),
    ({"x": {"series": "tasks", "column": "a", "reduce": "final", "below": 1}}, "apply to time_to"),
    ({"x": {"run": "speed"}}, "expected one of completed"),
    ({"a b": {"run": "steps"}}, "metric name"),
])
def test_a_bad_metric_is_one_message(doc, message):
    with pytest.raises(InputFileError, match=message):
        metrics(Node(doc, "sweep.yaml", "metrics"))


def test_an_unknown_column_is_refused_with_the_valid_ones():
    found = metrics(Node({"x": {"series": "tasks", "column": "rech", "reduce": "final"}}, "sweep.yaml", "metrics"))
    with pytest.raises(InputFileError, match=r"no column 'rech'; valid: reach, wave") as info:
        check_columns(found, {"tasks": ["reach", "wave"]}, Node({}, "sweep.yaml", "metrics"))
    assert "metrics.x" in str(info.value)
