"""The run folder's records: what the writer writes is what the reader reads back, field by
field, and a damaged field is one error naming the file."""

import json

import numpy as np
import pytest

from hqpbench.exceptions import RunFolderError
from hqpbench.run_folder import ActuatedJoints, LevelRows, Manifest, Scene, TaskRecord, TimingRow
from hqpbench.run_folder.records import TIMING_COLUMNS


def test_a_timing_row_is_its_parts_then_their_sum_in_the_streams_column_order():
    row = TimingRow(kinematics=1e-4, build=2e-4, solve=3e-4, residuals=4e-5, record=5e-6)
    values = dict(zip(TIMING_COLUMNS, row.as_row()))
    assert values["total"] == pytest.approx(1e-4 + 2e-4 + 3e-4 + 4e-5 + 5e-6)
    assert [values[k] for k in ("kinematics", "build", "solve", "residuals", "record")] == [1e-4, 2e-4, 3e-4, 4e-5,
                                                                                          5e-6]


@pytest.mark.parametrize("levels", [1, 2, 5])
def test_level_rows_fit_their_columns_and_total_the_saturated_rows(levels):
    rng = np.random.default_rng(levels)
    saturated = tuple(int(v) for v in rng.integers(0, 9, levels))
    row = LevelRows(tuple(rng.normal(size=levels)), saturated, tuple(rng.normal(size=levels)), (0,) * levels)
    columns = LevelRows.columns([f"L{i}" for i in range(levels)])
    values = dict(zip(columns, row.as_row()))
    assert len(columns) == len(row.as_row()) == 5 * levels + 1
    assert values["saturated:total"] == sum(saturated)
    assert [values[f"saturated:L{i}"] for i in range(levels)] == list(saturated)


def test_actuated_joints_keep_infinite_limits_as_null_in_json_and_back(tmp_path):
    joints = ActuatedJoints(("a", "b"), 6, np.array([-1.0, -np.inf]), np.array([1.0, np.inf]), np.array([2.0, np.inf]))
    text = json.dumps(joints.as_dict())  # strict JSON: no Infinity
    assert "Infinity" not in text and json.loads(text)["lower"] == [-1.0, None]
    back = ActuatedJoints.from_dict(json.loads(text), tmp_path / "manifest.json")
    assert back.names == ("a", "b") and back.first_column == 6
    assert back.lower[1] == -np.inf and back.upper[1] == np.inf and back.velocity[0] == 2.0
    with pytest.raises(RunFolderError, match=r"manifest.json: actuated_joints lists 2 names and limits of other"):
        ActuatedJoints.from_dict({**joints.as_dict(), "upper": [1.0]}, tmp_path / "manifest.json")


def test_a_scene_round_trips_with_what_a_plugin_added_and_refuses_a_damaged_list(tmp_path):
    scene = Scene(robot="r", shapes=({"name": "s", "type": "sphere", "radius": 0.1},),
                  pairs=({"name": "c:a|b", "d_min": 0.02}, {"name": "c:a|d", "d_min": 0.05}),
                  markers=({"kind": "plane", "normal": [0, 0, 1], "offset": 0.0},), extra={"lights": [1, 2]})
    data = json.loads(json.dumps(scene.as_dict()))
    assert data["lights"] == [1, 2] and data["markers"][0]["kind"] == "plane"
    assert Scene.from_dict(data, tmp_path / "scene.json") == scene
    assert scene.d_min == 0.05 and Scene().d_min == 0.0
    with pytest.raises(RunFolderError, match=r"scene.json: shapes is dict, not a list"):
        Scene.from_dict({**data, "shapes": {}}, tmp_path / "scene.json")


def test_the_manifest_record_reads_the_task_table_by_field(tmp_path):
    rows = (TaskRecord("constraints", "limits", "JointLimitTask", "joint_limits", "inequality", 0, 60),
            TaskRecord("reach", "hand", "PositionTask", "position", "equality", 3, 0, {"distribution": "x"}))
    raw = {"format_version": 2, "status": "completed", "name": "n", "tasks": [r.as_dict() for r in rows]}
    record = Manifest.from_dict(json.loads(json.dumps(raw)), tmp_path / "manifest.json")
    assert record.tasks == rows
    assert record.task_rows("inequality_rows") == {"limits": 60, "hand": 0}
    assert record.task_rows("kind") == {"limits": "inequality", "hand": "equality"}
    with pytest.raises(RunFolderError, match="no actuated_joints"):
        record.actuated_joints  # noqa: B018 - the property reads and checks the field
