"""Real SocketCAN: one process streams over vcan0, a second process receives it (the joint
emulator), and candump checks the frames where it is installed. Runs where vcan0 exists: in
CI, inside the VM of ../shared/tools/vcan-vm (``pytest -m vcan``); skipped elsewhere."""

import contextlib
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from hqpbench.can import CommandProtocol, JointTrajectory
from hqpbench.experiment import load_experiment, run_experiment

ROOT = Path(__file__).resolve().parents[1]
HAVE_VCAN = Path("/sys/class/net/vcan0").exists()
if not HAVE_VCAN and os.environ.get("HQPBENCH_REQUIRE_VCAN"):  # CI's VM run must not skip silently
    raise RuntimeError("HQPBENCH_REQUIRE_VCAN is set but there is no vcan0")
pytestmark = [pytest.mark.vcan, pytest.mark.skipif(not HAVE_VCAN, reason="no vcan0 interface on this machine")]
STEPS = 12


def _cli(*args):
    return [sys.executable, "-m", "hqpbench.cli", *args]


def _short_run(tmp_path) -> Path:
    # direct backend: under the VM's emulated CPU, numpy's sort inside cvxpy's canonicalisation
    # crashed (SIGSEGV in np.unique); the trajectory, not the solver, is under test here
    return run_experiment(load_experiment(ROOT / "experiments" / "scenario1_prioritized.yaml", [("steps", STEPS)]),
                          out_dir=tmp_path / "runs", backend="direct").path


@contextlib.contextmanager
def _candump(tmp_path):
    """``candump -L vcan0`` while the block runs; yields its log's path (None without can-utils),
    complete once the block has ended."""
    if not shutil.which("candump"):
        yield None
        return
    path = tmp_path / "candump.log"
    with open(path, "w") as log:  # -L writes the candump .log format
        candump = subprocess.Popen(["candump", "-L", "vcan0"], stdout=log)
        try:
            yield path
        finally:
            time.sleep(0.5)
            candump.terminate()
            candump.wait(timeout=10)


def test_stream_over_vcan0_to_a_second_process(tmp_path):
    run = _short_run(tmp_path)
    with _candump(tmp_path) as dump:
        receiver = subprocess.Popen(_cli("joint-sim", "--run", str(run), "--interface", "socketcan", "--channel",
                                         "vcan0", "--cycles", str(STEPS), "--duration", "240", "--reply-every", "0"),
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        ready = receiver.stderr.readline()  # printed once its bus is open
        assert "joint emulator for 28 joints" in ready, ready + receiver.stderr.read()
        time.sleep(0.5)
        sender = subprocess.run(_cli("stream", str(run), "--interface", "socketcan", "--channel", "vcan0",
                                     "--speed", "0.5", "--log", str(tmp_path / "sent.log")),
                                capture_output=True, text=True, cwd=ROOT, timeout=300)
        assert sender.returncode == 0, sender.stderr
        out, err = receiver.communicate(timeout=300)
    assert receiver.returncode == 0, err
    stats = {line.split()[0]: line.split()[-1] for line in out.splitlines() if line.startswith("  ")}
    assert stats["cycles"] == str(STEPS) and stats["frames"] == str(STEPS * 29)
    assert stats["missing_steps"] == stats["repeated_steps"] == stats["incomplete_cycles"] == "0"

    traj = JointTrajectory.from_run(run)
    protocol = CommandProtocol.default(traj.joints, traj.lower, traj.upper, traj.velocity_limit)
    expected = [f for k in range(STEPS) for f in protocol.encode_step(k, traj.positions[k], traj.velocities[k])]
    sent = [(m.arbitration_id, bytes(m.data)) for m in can.LogReader(str(tmp_path / "sent.log"))]
    assert sent == expected
    if dump is not None:
        seen = [(m.arbitration_id, bytes(m.data)) for m in can.LogReader(str(dump))]
        assert seen == expected
    json.loads((run / "manifest.json").read_text())  # the run folder is intact


def test_missing_channel_is_a_clear_error_on_a_can_kernel():
    out = subprocess.run(_cli("joint-sim", "--interface", "socketcan", "--channel", "vcan9", "--cycles", "1"),
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 5 and "Traceback" not in out.stderr
    assert "cannot open CAN interface 'socketcan', channel 'vcan9'" in out.stderr


def test_fd_profile_over_vcan0_to_a_second_process(tmp_path):
    """The FD profile on real SocketCAN: vcan0 with the CAN FD MTU (72), a second process
    receiving, candump recording; every packed frame decoded here from the documented layout."""
    from test_can_fd import assert_fd_stream

    for args in (["link", "set", "vcan0", "down"], ["link", "set", "vcan0", "mtu", "72"],
                 ["link", "set", "vcan0", "up"]):
        done = subprocess.run(["ip", *args], capture_output=True, text=True)
        if done.returncode != 0:
            pytest.skip(f"cannot give vcan0 the CAN FD MTU: ip {' '.join(args)}: {done.stderr.strip()}")
    run = _short_run(tmp_path)
    with _candump(tmp_path) as dump:
        receiver = subprocess.Popen(_cli("joint-sim", "--run", str(run), "--interface", "socketcan", "--channel",
                                         "vcan0", "--fd", "--cycles", str(STEPS), "--duration", "240",
                                         "--reply-every", "0"),
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        ready = receiver.stderr.readline()
        assert "joint emulator for 28 joints" in ready, ready + receiver.stderr.read()
        time.sleep(0.5)
        sender = subprocess.run(_cli("stream", str(run), "--interface", "socketcan", "--channel", "vcan0", "--fd",
                                     "--speed", "0.5", "--log", str(tmp_path / "sent.log")),
                                capture_output=True, text=True, cwd=ROOT, timeout=300)
        assert sender.returncode == 0, sender.stderr
        assert "bus budget: 4 frames a cycle" in sender.stderr
        out, err = receiver.communicate(timeout=300)
    assert receiver.returncode == 0, err
    stats = {line.split()[0]: line.split()[-1] for line in out.splitlines() if line.startswith("  ")}
    assert stats["cycles"] == str(STEPS) and stats["frames"] == str(STEPS * 4)
    assert stats["missing_steps"] == stats["repeated_steps"] == stats["incomplete_cycles"] == "0"
    traj = JointTrajectory.from_run(run)
    for log in [tmp_path / "sent.log"] + ([dump] if dump is not None else []):
        assert_fd_stream(list(can.LogReader(str(log))), traj.positions, STEPS)


def test_cia402_over_vcan0_to_drives_in_a_second_process(tmp_path):
    """The CiA 402 profile on real SocketCAN: the emulated drives in one process, the master in
    another; candump's record decoded here: 28 RPDOs (0x200 + node, int32 counts) then a SYNC
    per cycle, every target within one increment of the run's position."""
    from test_can_cia402 import assert_rpdo_stream

    from hqpbench.can.eds import default_drives, eds_text

    run = _short_run(tmp_path)
    # heartbeats every second (3 s of silence stop the stream): the VM's emulated CPU once stalled
    # the 28 emulated drives for 0.34 s, past the default 3 x 100 ms, though nothing was wrong
    eds = tmp_path / "vm.eds"
    eds.write_text(eds_text("robot", default_drives(JointTrajectory.from_run(run).joints), 0.01, heartbeat_ms=1000))
    with _candump(tmp_path) as dump:
        drives = subprocess.Popen(_cli("joint-sim", "--run", str(run), "--profile", "cia402", "--eds", str(eds),
                                       "--interface", "socketcan", "--channel", "vcan0", "--cycles", str(STEPS),
                                       "--duration", "1200"),
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        ready = drives.stderr.readline()
        assert "CiA 402 drive emulator for 28 joints" in ready, ready + drives.stderr.read()
        master = subprocess.run(_cli("stream", str(run), "--profile", "cia402", "--eds", str(eds), "--interface",
                                     "socketcan", "--channel", "vcan0", "--speed", "0.5"), capture_output=True,
                                text=True, cwd=ROOT,
                                timeout=1200)
        assert master.returncode == 0, master.stderr
        out, err = drives.communicate(timeout=1200)  # the VM's emulated CPU makes 28 nodes' SDO start-up slow
    assert drives.returncode == 0, err
    stats = {line.split()[0]: line.split()[-1] for line in out.splitlines() if line.startswith("  ")}
    assert stats["cycles"] == str(STEPS) and stats["rpdos"] == str(STEPS * 28) and stats["missing_rpdos"] == "0"
    if dump is not None:
        assert_rpdo_stream(list(can.LogReader(str(dump))), JointTrajectory.from_run(run).positions, STEPS)
