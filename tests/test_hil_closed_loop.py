"""Hardware in the loop, closed: each step starts from the positions the joints answered.

Checked against independent computations: with ideal drives the closed loop is the open loop up
to the protocol's resolution; with a first-order lag every recorded step obeys the discrete
first-order response y_k = y_k-1 + (1 - exp(-dt / tau)) (u_k - y_k-1); a joint that stops
answering stops the run after max_missing cycles, naming the joint and the cycle.
"""

import dataclasses
import json
import math
import re

import numpy as np
import pytest
from run_cli import hqpbench, one_line_refusal

from hqpbench.can.drive_model import DriveModel, Drives, models_for
from hqpbench.can.eds import COUNTS_PER_RADIAN
from hqpbench.exceptions import CanConfigError
from hqpbench.run_folder import RunFolder

STEPS = 40
DBC_RESOLUTION = 1e-6  # [rad] the default protocol's position signals (command and state)


def _run(tmp_path, *args):
    tmp_path.mkdir(parents=True, exist_ok=True)
    out = hqpbench("run", "scenario1_prioritized", "--set", f"steps={STEPS}", "--set", "solver.backend=direct",
                   "--quiet", "-o", str(tmp_path), *args, cwd=tmp_path, timeout=600)
    assert "Traceback" not in out.stderr, out.stderr
    folder = re.search(r"run folder: (\S+)", out.stdout)
    return out, RunFolder.open(tmp_path / folder.group(1)) if folder else None  # a failed run prints none


CLOSED = ("--can", "--closed-loop", "--with-joint-sim", "--interface", "virtual", "--set", "can.speed=null")


@pytest.fixture(scope="module")
def open_loop(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("open"))[1]


@pytest.mark.parametrize("profile, quantum", [("dbc", DBC_RESOLUTION), ("cia402", 1.0 / COUNTS_PER_RADIAN)])
def test_ideal_drives_close_the_loop_on_the_open_loop_run_within_the_resolution(tmp_path, open_loop, profile,
                                                                                 quantum):
    out, run = _run(tmp_path, *CLOSED, "--profile", profile)
    assert out.returncode == 0, out.stderr
    assert run.manifest["hil"]["closed_loop"] and run.manifest["hil"]["profile"] == profile
    assert "controller" in run.manifest["hil"]["free_flyer"] and run.version == 3
    commanded, measured = run.series("commanded"), run.series("measured")
    assert commanded.header[1:] == list(run.record.actuated_joints.names) and len(measured) == STEPS
    error = np.abs(measured.data[:, 1:] - commanded.data[:, 1:])
    assert error.max() <= quantum / 2 + 1e-12  # each answer is the command, quantised once
    assert max(run.summary["tracking_error_max"].values()) == pytest.approx(error.max())
    # the next step starts from the measurement: q_k+1 in the run is what was measured
    cols = slice(1 + run.record.actuated_joints.first_column, None)
    np.testing.assert_array_equal(run.q.data[1:, cols], measured.data[:, 1:])
    # and the whole run stays within the quantisation the steps accumulate of the open loop's
    drift = np.abs(run.q.data[:, cols] - open_loop.q.data[:, cols]).max(axis=1)
    assert np.all(drift <= np.arange(STEPS + 1) * quantum / 2 + 1e-12), drift


def test_a_lagging_drive_answers_the_first_order_response_of_its_commands(tmp_path):
    tau = 0.05
    out, run = _run(tmp_path, *CLOSED, "--set", f"can.drive_model.time_constant={tau}")
    assert out.returncode == 0, out.stderr
    u, y = run.series("commanded").data[:, 1:], run.series("measured").data[:, 1:]
    alpha = 1.0 - math.exp(-run.dt / tau)
    # the drive starts at its first command; then y_k = y_k-1 + alpha (u_k - y_k-1), up to the
    # resolution of the command and of the answer
    predicted = y[:-1] + alpha * (u[1:] - y[:-1])
    assert np.abs(y[1:] - predicted).max() <= 1.5 * DBC_RESOLUTION
    assert np.abs(y - u).max() > 100 * DBC_RESOLUTION  # the lag is there: not the ideal joint
    assert run.manifest["hil"]["drive_model"] == {"time_constant": tau}
    # the viewer and the figures show it: the largest error over the joints, per step
    from view_runs import page_data

    from hqpbench.plots.run_figures import tracking
    from hqpbench.view import write_view

    data = page_data(write_view([run.path], tmp_path / "view.html"))["runs"][0]
    assert any(p["title"].startswith("tracking error") for p in data["plots"])
    drawn = tracking(run, tmp_path / "figures", ("png",))
    assert any(p.suffix == ".png" for p in drawn)
    table = np.genfromtxt(next(p for p in drawn if p.suffix == ".csv"), delimiter=",", names=True)
    np.testing.assert_allclose(table["largest"], np.abs(y - u).max(axis=1))
    # and the video writes the error of the step that reached each state under its picture
    from hqpbench.view.video import caption, main_residuals, tracking_by_state

    by_state = tracking_by_state(run)
    for k in (1, STEPS // 2, STEPS):
        line = caption(run, k, main_residuals(run), by_state)[-1]
        assert line == f"tracking error: {np.abs(y[k - 1] - u[k - 1]).max():.3g} rad"
    assert not any("tracking" in line for line in caption(run, 0, [], by_state))  # q_0: nothing measured yet


def test_the_drive_model_step_response_is_the_closed_form():
    """One joint, a step from 0 to 1 rad held: the discrete response 1 - exp(-k dt / tau),
    then a dead time shifting it by its cycles, and a velocity limit capping each step."""
    dt, tau = 0.01, 0.04
    lag = Drives([DriveModel(time_constant=tau)], [0.0])
    got = [lag.step([1.0], dt)[0] for _ in range(30)]
    np.testing.assert_allclose(got, 1.0 - np.exp(-np.arange(1, 31) * dt / tau), rtol=0, atol=1e-12)
    dead = Drives([DriveModel(time_constant=tau, dead_time=3)], [0.0])
    shifted = [dead.step([1.0], dt)[0] for _ in range(30)]
    np.testing.assert_allclose(shifted[3:], got[:27], atol=1e-12)
    assert shifted[:3] == [0.0, 0.0, 0.0]
    limited = Drives([DriveModel(max_velocity=2.0)], [0.0])
    assert [limited.step([1.0], dt)[0] for _ in range(3)] == pytest.approx([0.02, 0.04, 0.06])
    quantised = Drives([DriveModel(quantum=0.01, backlash=0.1)], [0.0])
    assert quantised.step([0.03], dt)[0] == 0.0  # inside the backlash: the load has not moved
    assert quantised.step([0.5], dt)[0] == pytest.approx(0.45)  # pushed, a half gap behind


def test_drive_models_by_pattern_and_bad_keys_are_one_message():
    joints = ["RARM_JOINT0", "RARM_JOINT1", "LLEG_JOINT0"]
    models = models_for(joints, {"time_constant": 0.02}, {"RARM_*": {"dead_time": 2}})
    assert [m.dead_time for m in models] == [2, 2, 0] and {m.time_constant for m in models} == {0.02}
    with pytest.raises(CanConfigError, match="matches no joint"):
        models_for(joints, {}, {"HEAD_*": {"dead_time": 1}})
    with pytest.raises(CanConfigError, match=r"can.drive_model: unknown key\(s\) lag; valid: time_constant"):
        models_for(joints, {"lag": 1.0}, {})


def test_a_joint_that_stops_answering_stops_the_run_naming_it(tmp_path, monkeypatch):
    """The emulator drops RARM_JOINT2's answers from cycle 10: three cycles hold its last
    measurement (max_missing 3), the fourth stops the run, failed, naming joint and cycle."""
    from hqpbench.can import joint_sim
    from hqpbench.experiment import load_experiment, run_experiment
    from hqpbench.experiment.emulated import hil_facts
    from hqpbench.experiment.shipped import experiment_path
    from hqpbench.hil import open_live_stream

    original = joint_sim.JointSimulator._answered

    def dropping(self):
        out = original(self)
        gone = self.protocol.joints.index("RARM_JOINT2")
        return [i for i in out if not (i == gone and self.stats.cycles > 10)]

    monkeypatch.setattr(joint_sim.JointSimulator, "_answered", dropping)
    config = load_experiment(experiment_path("scenario1_prioritized"),
                             [("steps", 30), ("solver.backend", "direct"), ("can.speed", None)])
    live = open_live_stream(config, with_emulator=True, interface="virtual", channel="drop-test", closed_loop=True,
                            profile=None, eds=None, bitrate=None, fd=None, dbc=None, log=None)
    live.settings = dataclasses.replace(live.settings, answer_timeout=0.02)
    from hqpbench.exceptions import CanProtocolError

    try:
        with pytest.raises(CanProtocolError, match=r"RARM_JOINT2 has not answered for 4 cycles \(max_missing 3\), "
                                                   r"at cycle 13"):
            run_experiment(config, out_dir=tmp_path, on_step=live, feedback=live.feedback, hil=hil_facts(live))
    finally:
        live.close()
    (folder,) = tmp_path.iterdir()  # the run folder, whole, says so
    run = RunFolder.open(folder)
    assert run.status == "failed" and "RARM_JOINT2" in run.manifest["error"] and "cycle 13" in run.manifest["error"]
    measured = run.series("measured")
    assert len(measured) == 14 and np.isnan(measured.data[-1, 1:]).all()  # the stopping cycle: unknown
    j = measured.header.index("RARM_JOINT2")
    assert np.all(measured.data[10:13, j] == measured.data[9, j])  # held while missing
    assert list(live.missing[[live.names.index("RARM_JOINT2")]]) == [4]


def test_closed_loop_options_that_cannot_apply_are_refused(tmp_path):
    out = hqpbench("run", "scenario1_prioritized", "--closed-loop", cwd=tmp_path)
    assert out.returncode == 2 and "--closed-loop: not read by a run without --can" in one_line_refusal(out)
    out = hqpbench("run", "scenario1_prioritized", *CLOSED, "--set", "can.reply_every=2", cwd=tmp_path)
    assert out.returncode == 2 and "closed loop: every joint answers every cycle" in one_line_refusal(out)
    out = hqpbench("validate", "scenario1_prioritized", "--set", "can.drive_model.lag=1", cwd=tmp_path)
    assert out.returncode == 2 and "can.drive_model" in one_line_refusal(out) and "lag" in out.stderr


def test_a_format_2_folder_is_read_as_before(tmp_path, open_loop):
    """A version-2 folder is a version-3 folder without the closed-loop streams."""
    import shutil

    old = tmp_path / "old"
    shutil.copytree(open_loop.path, old)
    manifest = json.loads((old / "manifest.json").read_text())
    manifest["format_version"] = 2
    (old / "manifest.json").write_text(json.dumps(manifest))
    run = RunFolder.open(old)
    assert run.version == 2 and run.steps == STEPS and "measured" not in run.streams
    np.testing.assert_array_equal(run.q.data, open_loop.q.data)


def test_a_drive_that_faults_mid_run_stops_it_naming_the_node_and_the_step(tmp_path):
    out, run = _run(tmp_path, *CLOSED, "--profile", "cia402", "--set", "can.fault={node: 3, cycle: 15}")
    assert out.returncode == 5, out.stderr  # a drive error: exit 5, as documented
    assert "error: node 3 (joint RLEG_JOINT2)" in out.stderr
    (folder,) = tmp_path.glob("scenario1_prioritized-*")
    run = RunFolder.open(folder)
    assert run.status == "failed" and "node 3" in run.manifest["error"]
    step = int(re.match(r"step (\d+):", run.manifest["error"]).group(1))
    assert 13 <= step <= 17 and run.steps == step  # the fault's cycle, give or take the answer in flight


def test_a_bus_that_loses_answers_degrades_within_max_missing_and_stops_beyond(tmp_path):
    lossy = (*CLOSED, "--set", "can.drop_rate=0.05", "--set", "can.answer_timeout=0.01", "--set", "can.seed=1")
    out, run = _run(tmp_path / "held", *lossy, "--set", "can.max_missing=50")
    assert out.returncode == 0 and run.status == "completed", out.stderr
    dropped = int(re.search(r"dropped_answers\s+(\d+)", out.stdout).group(1))
    missing = re.search(r"answers missing per joint: (.*)", out.stdout).group(1)
    counts = re.findall(r"(\w+) (\d+)(?: \((\d+) came late\))?", missing)
    assert dropped > 0 and sum(int(m) for _, m, _ in counts) >= dropped
    out, run = _run(tmp_path / "strict", *lossy, "--set", "can.max_missing=0")
    assert out.returncode == 3 and run is None, out.stdout  # a failed run: exit 3
    assert re.search(r"closed loop: \w+ has not answered for 1 cycles \(max_missing 0\), at cycle \d+", out.stderr)


def test_late_answers_are_told_apart_from_lost_ones(tmp_path):
    """The emulator answers every SYNC 0.2 s late: each cycle's 0.1 s wait gives up, the answers
    that come after are counted as late (not lost), and beyond max_missing the run stops saying
    so. Answers within the wait are no loss at all."""
    slow = (*CLOSED, "--set", "can.answer_delay=0.2", "--set", "can.max_missing=3")
    out, run = _run(tmp_path / "late", *slow)
    assert out.returncode == 3 and run is None, out.stdout
    stopped = re.search(r"closed loop: (\w+) has not answered for 4 cycles \(max_missing 3\), at cycle (\d+); "
                        r"(\d+) of its answers came after their cycle's 0.1 s wait \(late, not lost\)", out.stderr)
    assert stopped, out.stderr
    assert int(stopped.group(2)) == 3 and 1 <= int(stopped.group(3)) <= 3  # cycles 0-3 waited for, answered late
    assert re.search(r"answers missing per joint: \w+ 4 \(\d came late\)", out.stdout), out.stdout
    out, run = _run(tmp_path / "in_time", *CLOSED, "--set", "can.answer_delay=0.02")
    assert out.returncode == 0 and run.status == "completed", out.stderr
    assert "answers missing per joint: none" in out.stdout


def test_a_second_process_emulates_the_drive_model_given_on_its_command_line(tmp_path):
    """joint-sim --drive-model in its own process (udp_multicast, a port of this test's own),
    run --can --closed-loop here: every recorded step obeys the first-order response."""
    import random
    import subprocess
    import sys

    from run_cli import stop_processes

    channel = f"239.74.163.2:{random.randint(43200, 43999)}"
    tau = 0.05
    sim = subprocess.Popen([sys.executable, "-m", "hqpbench.cli", "joint-sim", "--interface", "udp_multicast",
                            "--channel", channel, "--drive-model", f"time_constant={tau}", "--idle-timeout", "10",
                            "--duration", "300"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ready = sim.stderr.readline()
        assert "joint emulator for 28 joints" in ready, ready + sim.stderr.read()
        out, run = _run(tmp_path, "--can", "--closed-loop", "--interface", "udp_multicast", "--channel", channel,
                        "--set", "can.speed=null", "--set", "can.answer_timeout=2")
        assert out.returncode == 0, out.stderr
    finally:
        stop_processes([sim])
    u, y = run.series("commanded").data[:, 1:], run.series("measured").data[:, 1:]
    alpha = 1.0 - math.exp(-run.dt / tau)
    assert np.abs(y[1:] - (y[:-1] + alpha * (u[1:] - y[:-1]))).max() <= 1.5 * DBC_RESOLUTION
    assert np.abs(y - u).max() > 100 * DBC_RESOLUTION
