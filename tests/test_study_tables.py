"""Results for large tables: results.parquet holds what results.csv holds (read back with
pyarrow and compared with the csv module's reading), numbers as float64; `hqpbench runs
SWEEP` names each metric's least and greatest completed variant, checked against the CSV."""

import csv
import math
import subprocess
import sys

import pytest
from study_files import sweep_file

from hqpbench.study import load_sweep, run_sweep

pq = pytest.importorskip("pyarrow.parquet")


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tables")
    return run_sweep(load_sweep(sweep_file(tmp, steps=10)), workers=1)


def _csv(path):
    with open(path / "results.csv") as f:
        return list(csv.DictReader(f))


def test_parquet_holds_the_csv_table(swept):
    rows = _csv(swept.path)
    table = pq.read_table(swept.path / "results.parquet")
    assert table.column_names == list(rows[0])
    assert len(table) == len(rows) == 4
    for name in ("reach", "shaky", "levels[0].rho", "seconds"):
        assert str(table.schema.field(name).type) == "double"
    got = table.to_pylist()
    for want, have in zip(rows, got):
        for key, text in want.items():
            value = have[key]
            if isinstance(value, float):
                assert (math.isnan(value) and text == "nan") or value == float(text), (key, text, value)
            else:
                assert str(value if value is not None else "") == text, (key, text, value)


def test_runs_names_each_metrics_least_and_greatest_variant(swept):
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "runs", str(swept.path)], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    for metric in ("reach", "shaky", "gaze"):
        values = {r["id"]: float(r[metric]) for r in _csv(swept.path) if r["status"] == "completed"}
        line = next(line for line in out.stdout.splitlines() if line.strip().startswith(f"{metric}:"))
        least, greatest = (part.rsplit("(", 1)[1].split(")")[0] for part in line.split("greatest"))
        assert values[least] == min(values.values()) and values[greatest] == max(values.values()), line


def test_metrics_without_a_value_are_counted_over_the_completed_rows():
    from hqpbench.study.tables import without_value

    rows = [{"id": "a", "status": "completed", "metrics": {"held": math.nan, "reach": 0.1}},
            {"id": "b", "status": "completed", "metrics": {"held": 2.0, "reach": None}},
            {"id": "c", "status": "completed", "metrics": {"held": math.nan, "reach": 0.3}},
            {"id": "d", "status": "failed", "metrics": {"held": math.nan}}]  # not completed: not counted
    assert without_value(rows, ["held", "reach", "other"]) == [("held", 2, 3), ("reach", 1, 3), ("other", 3, 3)]
