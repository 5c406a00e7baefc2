"""Studies in a closed loop (``loop: closed``): every variant runs through its experiment's
can: profile with the joints emulated in the worker, exactly as ``hqpbench run --can
--closed-loop --with-joint-sim`` runs it; the tracking metric is |measured - commanded|
recomputed here from the variant's own streams."""

import csv
from pathlib import Path

import numpy as np
import pytest
import yaml
from run_cli import hqpbench, one_line_refusal

from hqpbench.run_folder import RunFolder

ROOT = Path(__file__).resolve().parents[1]
STEPS = 15


def _sweep(tmp_path, loop="closed", metrics=None):
    path = tmp_path / "lag.yaml"
    path.write_text(yaml.safe_dump({
        "name": "lag", "experiment": str(ROOT / "experiments" / "hil" / "hil_scenario1_lag.yaml"), "loop": loop,
        "set": {"steps": STEPS}, "parameters": {"can.drive_model.time_constant": {"values": [0.0, 0.05]}},
        "metrics": metrics or {"tracking": {"series": "tracking", "column": "all", "reduce": "mean"},
                               "knee": {"series": "tracking", "column": "RLEG_JOINT3", "reduce": "final"},
                               "feet": {"series": "tasks", "column": "right foot", "reduce": "max"}},
        "output": {"dir": str(tmp_path / "sweeps")}}))
    return path


def test_every_variant_runs_closed_through_its_drive_model(tmp_path):
    out = hqpbench("sweep", str(_sweep(tmp_path)), "--quiet", timeout=600)
    assert out.returncode == 0, out.stderr
    folder = next((tmp_path / "sweeps").iterdir())
    rows = list(csv.DictReader(open(folder / "results.csv")))
    assert [float(r["can.drive_model.time_constant"]) for r in rows] == [0.0, 0.05]
    for row in rows:
        run = RunFolder.open(folder / row["run"])
        tau = float(row["can.drive_model.time_constant"])
        assert run.manifest["hil"]["closed_loop"] and run.manifest["hil"]["drive_model"] == {"time_constant": tau,
                                                                                              "dead_time": 2}
        commanded, measured = run.series("commanded"), run.series("measured")
        error = np.abs(measured.data[:, 1:] - commanded.data[:, 1:])
        assert float(row["tracking"]) == pytest.approx(np.linalg.norm(error, axis=1).mean())
        knee = measured.header[1:].index("RLEG_JOINT3")
        assert float(row["knee"]) == pytest.approx(error[-1, knee])
        # every step started where the joints answered: q_k+1 of the actuated joints is the measurement
        cols = slice(1 + run.record.actuated_joints.first_column, None)
        np.testing.assert_array_equal(run.q.data[1:, cols], measured.data[:, 1:])
    # dead time 2 cycles, then a lag: the lagging variant tracks worse on average
    assert float(rows[1]["tracking"]) > float(rows[0]["tracking"]) > 0


def test_an_open_loop_study_has_no_tracking_column(tmp_path):
    one_line_refusal(hqpbench("sweep", str(_sweep(tmp_path, loop="open")), "--quiet", timeout=300),
                     "series tracking has no column")
    bad = _sweep(tmp_path, loop="half")
    one_line_refusal(hqpbench("sweep", str(bad), "--quiet", timeout=300), "loop", "open, closed")


def test_the_shipped_lag_sweep_is_valid_and_closed():
    from hqpbench.study import load_sweep

    spec = load_sweep(ROOT / "experiments" / "hil" / "sweep_hil_lag.yaml")
    assert spec.loop == "closed" and len(spec.variants) == 24
    assert {m.series for m in spec.metrics} >= {"tracking", "margins", "tasks"}
