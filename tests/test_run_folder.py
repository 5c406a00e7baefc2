"""The run folder format: what is appended is what is read, a dead writer's folder is read up to its
last complete step, and every damaged file is one RunFolderError naming it."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from run_cli import ROOT, hqpbench

from hqpbench.exceptions import RunFolderError
from hqpbench.run_folder import RunFacts, RunFolder, RunWriter, Scene, list_runs, read_csv, stream_specs, summarize

JOINTS = ("j0", "j1", "j2")
TASKS = ("reach", "limits")
LEVELS = ("constraints", "reach")


def _specs():
    return stream_specs(JOINTS, TASKS, ["limits"], LEVELS, ["link#0"], ["hand"])


def _rows(k):
    """Step k's rows, from a closed form the test knows (not from the writer)."""
    q = np.array([0.1 * k, -0.2 * k, np.sin(k)])
    return {
        "state": dict(q=q, tasks=[1.0 / (k + 1), 0.0], margins=[np.nan if k % 3 == 0 else 0.5 - 0.01 * k],
                      shapes=[k, 0, 0, 0, 0, 0, 1], frames=[0, k, 0, 0, 0, 0, 1]),
        "step": dict(qdot=q / 10, levels=[k, 2 * k, 1, 0, 1, -0.1 * k, np.nan, 0, k % 2, 0, int(k % 5 == 3)],
                     timing=[1e-4, 2e-4, 3e-4, 1e-5, 1e-5, 6.2e-4]),
    }


def _write(tmp_path, steps, status="completed", finish=True):
    writer = RunWriter.create(tmp_path, "unit", {}, RunFacts("unit", 0.01), {"robot": "x"}, [], _specs(), Scene())
    for k in range(steps):
        writer.state(**_rows(k)["state"])
        writer.step(**_rows(k)["step"])
    writer.state(**_rows(steps)["state"])
    if finish:
        writer.manifest["steps_completed"] = steps
        writer.finish(status, None, summarize)
    return writer


def test_what_is_appended_is_what_is_read_and_what_the_csv_says(tmp_path):
    writer = _write(tmp_path, 40)
    run = RunFolder.open(writer.path)
    assert (run.status, run.steps, run.states, run.version) == ("completed", 40, 41, 3)
    expected_q = np.array([_rows(k)["state"]["q"] for k in range(41)])
    np.testing.assert_array_equal(run.q.data[:, 1:], expected_q)
    np.testing.assert_array_equal(run.q["t"], [round(k * 0.01, 2) for k in range(41)])  # k dt, as written
    np.testing.assert_array_equal(run.qdot.data[:, 1:], expected_q[:40] / 10)
    margins = np.array([_rows(k)["state"]["margins"] for k in range(41)])
    np.testing.assert_array_equal(run.margins.data[:, 1:], margins)  # nan where it does not apply
    names, poses = run.poses("shapes")
    assert names == ["link#0"] and poses.shape == (41, 1, 7) and poses[7, 0, 0] == 7
    for name in ("q", "qdot", "tasks", "margins", "levels", "timing"):
        header, data = read_csv(writer.path / f"{name}.csv")
        series = run.series(name)
        assert header == series.header
        np.testing.assert_array_equal(data, series.data)  # the shortest round-trip text is exact
    summary = json.loads((writer.path / "summary.json").read_text())
    assert summary["tasks"]["reach"] == {"initial": 1.0, "final": 1 / 41, "max": 1.0}
    assert summary["worst_margins"]["limits"] == pytest.approx(0.5 - 0.01 * 40)
    assert summary["worst_margins"]["level constraints"] == pytest.approx(-0.1 * 39)
    assert summary["worst_margins"]["level reach"] is None  # no inequality rows: null, never NaN
    assert summary["fallbacks"] == {"constraints": 0, "reach": 20}  # odd steps of 40
    assert summary["no_interior"] == {"constraints": {"steps": 0, "first_step": None},
                                      "reach": {"steps": 8, "first_step": 3}}  # 3, 8, ..., 38
    manifest = json.loads((writer.path / "manifest.json").read_text())
    assert not (writer.path / ".ballast").exists() and set(manifest["files"]) >= {"q.csv", "series/q.bin"}


def test_a_step_cut_short_by_a_signal_leaves_equal_streams(tmp_path, monkeypatch):
    """A KeyboardInterrupt raised inside ``step`` after its first stream took the row (here from
    the second stream's conversion, as a signal would between two appends): the folder keeps
    the 10 whole steps, every stream equally long."""
    from hqpbench.run_folder import writer as writer_module

    writer = _write(tmp_path, 10, finish=False)
    original, calls = writer_module.np.ascontiguousarray, []

    def cut(values, dtype=None):
        calls.append(1)
        if len(calls) == 2:  # qdot appended, levels not yet
            raise KeyboardInterrupt
        return original(values, dtype=dtype)

    monkeypatch.setattr(writer_module.np, "ascontiguousarray", cut)
    with pytest.raises(KeyboardInterrupt):
        writer.step(**_rows(10)["step"])
    monkeypatch.undo()
    writer.finish("interrupted", "SIGINT at step 10", summarize)
    run = RunFolder.open(writer.path)  # checks every stream's length against the manifest
    assert run.steps == run.manifest["steps_completed"] == 10 and len(run.qdot) == 10


def test_a_signal_during_a_periodic_flush_is_delivered_after_it(tmp_path, monkeypatch):
    """SIGINT arriving while a step's flush writes the streams: the flush completes, then the
    signal reaches the handler in place (the run's), so every stream holds the same rows."""
    import os
    import signal

    from hqpbench.run_folder import writer as writer_module

    writer = _write(tmp_path, 3, finish=False)
    original, seen = writer_module.RunWriter.flush, []

    def flush(self):
        os.kill(os.getpid(), signal.SIGINT)  # lands in the middle of the flush
        seen.append("sent")
        original(self)
        seen.append("flushed")

    def handler(signum, frame):
        seen.append("handled")
        raise KeyboardInterrupt

    monkeypatch.setattr(writer_module.RunWriter, "flush", flush)
    monkeypatch.setattr(writer_module, "FLUSH_SECONDS", 0.0)
    previous = signal.signal(signal.SIGINT, handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            writer.step(**_rows(3)["step"])
    finally:
        signal.signal(signal.SIGINT, previous)
    assert seen == ["sent", "flushed", "handled"]
    monkeypatch.undo()
    writer.finish("interrupted", "SIGINT", summarize)
    run = RunFolder.open(writer.path)
    assert run.steps == 4 and len(run.qdot) == 4


def _crash(tmp_path, steps, partial: bytes = b""):
    """A real writer process that appends `steps` steps, flushes and dies without finishing."""
    script = textwrap.dedent(f"""
        import os, sys
        sys.path.insert(0, {str(__import__("pathlib").Path(__file__).parent)!r})
        from test_run_folder import _write
        from pathlib import Path
        writer = _write(Path({str(tmp_path)!r}), {steps}, finish=False)
        writer.flush()
        with open(writer.path / "series" / "q.bin", "ab") as f:
            f.write({partial!r})
        print(writer.path)
        sys.stdout.flush()
        os._exit(9)
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert out.returncode == 9, out.stderr
    return out.stdout.strip()


def test_a_dead_writers_folder_is_crashed_and_read_up_to_its_last_complete_step(tmp_path):
    path = _crash(tmp_path, 25, partial=b"\x01" * 13)  # half a row of q, as a kill mid-write leaves
    run = RunFolder.open(path)
    assert run.status == "crashed" and "is gone" in run.status_note
    assert run.steps == 25 and run.states == 26
    np.testing.assert_array_equal(run.q.data[-1, 1:], _rows(25)["state"]["q"])
    assert "status crashed" in run.describe() and "25 complete steps" in run.describe()
    (entry,) = list_runs(tmp_path)
    assert entry.status == "crashed" and entry.steps == 25


def test_a_running_folder_of_a_live_writer_is_running(tmp_path):
    writer = _write(tmp_path, 3, finish=False)
    writer.flush()
    run = RunFolder.open(writer.path)
    assert run.status == "running" and run.steps == 3
    writer.abandon()


def _ended(tmp_path):
    return _write(tmp_path, 10).path


@pytest.mark.parametrize("damage, message", [
    (lambda p: (p / "manifest.json").write_text("{not json"), r"manifest.json: not valid JSON \(line 1"),
    (lambda p: (p / "manifest.json").write_text("[1, 2]"), r"manifest.json: expected a JSON object, got list"),
    (lambda p: (p / "manifest.json").write_bytes(b"\xff\xfe\x00garbage"), r"manifest.json: not UTF-8 text"),
    (lambda p: (p / "manifest.json").unlink(), r"missing manifest.json"),
    (lambda p: (p / "config.yaml").write_bytes(b"\x00\x01\x02\xff"), r"config.yaml: not UTF-8 text"),
    (lambda p: (p / "config.yaml").write_text("a: [1, 2\n"), r"config.yaml: not valid YAML"),
    (lambda p: (p / "config.yaml").write_text("- 1\n"), r"config.yaml: expected a mapping"),
    (lambda p: (p / "series" / "q.bin").unlink(), r"missing series/q.bin"),
    (lambda p: (p / "q.csv").write_text("t,j0\n0,1\n"), r"q.csv: \d+ bytes, the manifest says"),
    (lambda p: _flip_byte(p / "qdot.csv"), r"qdot.csv: its SHA-256 differs"),
    (lambda p: _flip_byte(p / "series" / "q.bin"), r"q.bin: its SHA-256 differs"),
])
def test_every_damaged_file_is_one_error_naming_it(tmp_path, damage, message):
    path = _ended(tmp_path)
    damage(path)
    with pytest.raises(RunFolderError, match=message):
        RunFolder.open(path)


def _flip_byte(path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))


def test_non_finite_values_are_refused_naming_the_stream(tmp_path):
    path = _crash(tmp_path, 5)
    stream = np.fromfile(f"{path}/series/q.bin", dtype="<f8")
    stream[4] = np.inf
    stream.tofile(f"{path}/series/q.bin")
    run = RunFolder.open(path)  # crashed: no checksums to compare with, the values are checked
    with pytest.raises(RunFolderError, match=r"q.bin: row 1, column 'j1' is inf, not a finite number"):
        run.q  # noqa: B018


def test_unknown_format_and_status_are_refused(tmp_path):
    path = _ended(tmp_path)
    manifest = json.loads((path / "manifest.json").read_text())
    for key, value, message in (("format_version", 9, r"run folder format 9; this hqpbench reads formats 1, 2, 3"),
                                ("status", "exploded", r"status 'exploded'; valid: running, completed"),
                                ("dt", -1, r"dt -1; expected a number > 0")):
        (path / "manifest.json").write_text(json.dumps(dict(manifest, **{key: value})))
        with pytest.raises(RunFolderError, match=message):
            RunFolder.open(path)


def _v1_folder(tmp_path, q_text):
    path = tmp_path / "v1"
    path.mkdir()
    (path / "manifest.json").write_text(json.dumps({"format_version": 1, "status": "completed", "dt": 0.01,
                                                    "name": "old", "steps_completed": 2}))
    (path / "config.yaml").write_text("robot: x\n")
    (path / "q.csv").write_text(q_text)
    (path / "qdot.csv").write_text("t,a\n0,1\n0.01,2\n")
    (path / "tasks.csv").write_text("t,reach\n0,1\n0.01,0.5\n0.02,0.25\n")
    (path / "levels.csv").write_text("t,value:l,saturated:l,saturated:total\n0,1,0,0\n0.01,1,0,0\n")
    (path / "timing.csv").write_text("step,kinematics,build,solve,total\n0,1,1,1,3\n1,1,1,1,3\n")
    return path


def test_format_1_folders_are_still_read(tmp_path):
    run = RunFolder.open(_v1_folder(tmp_path, "t,a\n0,0\n0.01,0.01\n0.02,0.03\n"))
    assert (run.version, run.steps, run.states, run.name) == (1, 2, 3, "old")
    np.testing.assert_array_equal(run.q["a"], [0, 0.01, 0.03])
    assert run.margins.header == ["t"] and run.scene is None


@pytest.mark.parametrize("q_text, message", [
    ("t,a\n0,0\n0.01,0.01\n0.02", r"q.csv: line 4 has 1 values, the header names 2 columns"),
    ("t,a\n0,0\n0.01,\x00\x01\n", r"q.csv: line 3: '\\x00\\x01' is not a number"),
    ("t,a\n0,0\n0.01,inf\n", r"q.csv: row 1, column 'a' is inf, not a finite number"),
    ("t,a\n0,0\n\xe9\n", r"q.csv: not UTF-8 text"),
])
def test_format_1_csv_damage_is_one_error_naming_the_file(tmp_path, q_text, message):
    path = _v1_folder(tmp_path, "")
    (path / "q.csv").write_bytes(q_text.encode("latin-1"))
    with pytest.raises(RunFolderError, match=message):
        RunFolder.open(path).q  # noqa: B018


def test_listing_names_every_folder_and_keeps_going_past_a_broken_one(tmp_path):
    _write(tmp_path, 4)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "manifest.json").write_text("{")
    entries = {e.name: e for e in list_runs(tmp_path)}
    assert entries["unit"].status == "completed" and entries["unit"].steps == 4
    assert entries["unit"].duration == pytest.approx(0.04)
    assert entries["broken"].status == "unreadable" and "not valid JSON" in entries["broken"].problem


def _cli(*args):
    return hqpbench(*args, cwd=ROOT, timeout=120)


@pytest.mark.parametrize("damage, fragment", [
    (lambda p: (p / "manifest.json").write_text("[]"), "manifest.json: expected a JSON object, got list"),
    (lambda p: (p / "config.yaml").write_bytes(b"\xff\x00"), "config.yaml: not UTF-8 text"),
    (lambda p: _flip_byte(p / "series" / "qdot.bin"), "qdot.bin: its SHA-256 differs"),
])
def test_plot_and_stream_refuse_a_damaged_folder_with_one_line(tmp_path, damage, fragment):
    path = _ended(tmp_path)
    damage(path)
    for args in (("plot", path, "-o", tmp_path / "plots"), ("stream", path, "--fast", "--interface", "virtual")):
        out = _cli(*args)
        assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
        (line,) = out.stderr.strip().splitlines()
        assert fragment in line


def test_stream_sends_no_frame_built_from_a_non_finite_value(tmp_path):
    path = _crash(tmp_path, 5)
    manifest = json.loads((__import__("pathlib").Path(path) / "manifest.json").read_text())
    manifest["actuated_joints"] = {"names": list(JOINTS), "first_column": 0, "lower": [-1, -1, -1],
                                   "upper": [1, 1, 1], "velocity": [1, 1, 1]}
    (__import__("pathlib").Path(path) / "manifest.json").write_text(json.dumps(manifest))
    stream = np.fromfile(f"{path}/series/q.bin", dtype="<f8")
    stream[4] = np.nan
    stream.tofile(f"{path}/series/q.bin")
    log = tmp_path / "sent.log"
    out = _cli("stream", path, "--fast", "--interface", "virtual", "--log", log)
    assert out.returncode == 2 and "not a finite number" in out.stderr, out.stderr
    assert not log.exists() or log.read_text() == ""


def test_an_ended_run_keeps_no_heartbeat(tmp_path):
    writer = _write(tmp_path, 5)
    assert RunFolder.open(writer.path).status == "completed"
    assert not (writer.path / "heartbeat").exists()
