"""Real SocketCAN: one process streams over vcan0, a second process receives it (the joint
emulator), and candump checks the frames where it is installed. Runs where vcan0 exists: in
CI, inside the VM of ../shared/tools/vcan-vm (``pytest -m vcan``); skipped elsewhere."""

import contextlib
import json
import os
import shutil
import struct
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


@pytest.fixture(scope="module")
def short_run(tmp_path_factory) -> Path:
    """One short run for every test here (computing it costs the VM's emulated CPU a minute)."""
    # direct backend: under the VM's emulated CPU, numpy's sort inside cvxpy's canonicalisation
    # crashed (SIGSEGV in np.unique); the trajectory, not the solver, is under test here
    return run_experiment(load_experiment(ROOT / "experiments" / "scenario1_prioritized.yaml", [("steps", STEPS)]),
                          out_dir=tmp_path_factory.mktemp("runs"), backend="direct").path


@contextlib.contextmanager
def _candump(tmp_path, *interfaces):
    """``candump -L vcan0`` (or the ``interfaces`` given) while the block runs; yields its log's
    path (None without can-utils), complete once the block has ended."""
    if not shutil.which("candump"):
        yield None
        return
    path = tmp_path / "candump.log"
    with open(path, "w") as log:  # -L writes the candump .log format
        candump = subprocess.Popen(["candump", "-L", *(interfaces or ("vcan0",))], stdout=log)
        try:
            yield path
        finally:
            time.sleep(0.5)
            candump.terminate()
            candump.wait(timeout=10)


def test_stream_over_vcan0_to_a_second_process(tmp_path, short_run):
    run = short_run
    with _candump(tmp_path) as dump:
        receiver = subprocess.Popen(_cli("joint-sim", "--run", str(run), "--interface", "socketcan", "--channel",
                                         "vcan0", "--cycles", str(STEPS), "--duration", "240", "--idle-timeout", "20",
                                         "--reply-every", "0"),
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
    assert stats["cycles"] == str(STEPS) and stats["frames"] == str(STEPS * 29), out + err + sender.stderr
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


def test_fd_profile_over_vcan0_to_a_second_process(tmp_path, short_run):
    """The FD profile on real SocketCAN: vcan0 with the CAN FD MTU (72), a second process
    receiving, candump recording; every packed frame decoded here from the documented layout."""
    from test_can_fd import assert_fd_stream

    for args in (["link", "set", "vcan0", "down"], ["link", "set", "vcan0", "mtu", "72"],
                 ["link", "set", "vcan0", "up"]):
        done = subprocess.run(["ip", *args], capture_output=True, text=True)
        if done.returncode != 0:
            pytest.skip(f"cannot give vcan0 the CAN FD MTU: ip {' '.join(args)}: {done.stderr.strip()}")
    run = short_run
    with _candump(tmp_path) as dump:
        receiver = subprocess.Popen(_cli("joint-sim", "--run", str(run), "--interface", "socketcan", "--channel",
                                         "vcan0", "--fd", "--cycles", str(STEPS), "--duration", "240",
                                         "--idle-timeout", "20", "--reply-every", "0"),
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
    assert stats["cycles"] == str(STEPS) and stats["frames"] == str(STEPS * 4), out + err + sender.stderr
    assert stats["missing_steps"] == stats["repeated_steps"] == stats["incomplete_cycles"] == "0"
    traj = JointTrajectory.from_run(run)
    for log in [tmp_path / "sent.log"] + ([dump] if dump is not None else []):
        assert_fd_stream(list(can.LogReader(str(log))), traj.positions, STEPS)


def test_cia402_over_vcan0_to_drives_in_a_second_process(tmp_path, short_run):
    """The CiA 402 profile on real SocketCAN: the emulated drives in one process, the master in
    another; candump's record decoded here: 28 RPDOs (0x200 + node, int32 counts) then a SYNC
    per cycle, every target within one increment of the run's position."""
    from test_can_cia402 import assert_rpdo_stream

    from hqpbench.can.eds import default_drives, eds_text

    run = short_run
    # heartbeats every second (3 s of silence stop the stream): the VM's emulated CPU once stalled
    # the 28 emulated drives for 0.34 s, past the default 3 x 100 ms, though nothing was wrong
    eds = tmp_path / "vm.eds"
    eds.write_text(eds_text("robot", default_drives(JointTrajectory.from_run(run).joints), 0.01, heartbeat_ms=1000))
    with _candump(tmp_path) as dump:
        drives = subprocess.Popen(_cli("joint-sim", "--run", str(run), "--profile", "cia402", "--eds", str(eds),
                                       "--interface", "socketcan", "--channel", "vcan0", "--cycles", str(STEPS),
                                       "--duration", "1200", "--idle-timeout", "30"),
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
    assert stats["cycles"] == str(STEPS) and stats["rpdos"] == str(STEPS * 28) and stats["missing_rpdos"] == "0", \
        out + err + master.stderr
    if dump is not None:
        assert_rpdo_stream(list(can.LogReader(str(dump))), JointTrajectory.from_run(run).positions, STEPS)


HAVE_VCAN1 = Path("/sys/class/net/vcan1").exists()


@pytest.mark.skipif(not HAVE_VCAN1 and not os.environ.get("HQPBENCH_REQUIRE_VCAN"),
                    reason="no vcan1 interface (CI's VM makes vcan0 and vcan1; there it must not skip)")
def test_cia402_over_two_buses_vcan0_and_vcan1_to_drives_in_a_second_process(tmp_path, short_run):
    """28 CiA 402 drives split over two SocketCAN buses (the legs on vcan0, the rest on vcan1),
    the drives emulated in a second process on both; candump records both and every RPDO is
    decoded here (CiA 301 alone: 0x200 + node, int32 counts LE, each bus numbering its drives
    from node 1 in the joints' order), then a SYNC per cycle on each bus."""
    from hqpbench.can.eds import COUNTS_PER_RADIAN, default_drives, eds_text

    run = short_run
    traj = JointTrajectory.from_run(run)
    eds = tmp_path / "vm.eds"  # heartbeats every second: see the single-bus CiA 402 test
    eds.write_text(eds_text("robot", default_drives(traj.joints), 0.01, heartbeat_ms=1000))
    buses = ["--bus", "vcan0=RLEG_*,LLEG_*", "--bus", "vcan1=*"]
    with _candump(tmp_path, "vcan0", "vcan1") as dump:
        drives = subprocess.Popen(_cli("joint-sim", "--run", str(run), "--profile", "cia402", "--eds", str(eds),
                                       "--interface", "socketcan", *buses, "--cycles", str(STEPS),
                                       "--duration", "1200", "--idle-timeout", "30"),
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        ready = drives.stderr.readline()
        assert "CiA 402 drive emulator for 28 joints on interface 'socketcan', buses vcan0, vcan1" in ready, \
            ready + drives.stderr.read()
        master = subprocess.run(_cli("stream", str(run), "--profile", "cia402", "--eds", str(eds), "--interface",
                                     "socketcan", *buses, "--speed", "0.5"), capture_output=True, text=True,
                                cwd=ROOT, timeout=1200)
        assert master.returncode == 0, master.stderr
        out, err = drives.communicate(timeout=1200)
    assert drives.returncode == 0, err
    assert "drive emulator, bus vcan0" in out and "drive emulator, bus vcan1" in out, out
    if dump is None:
        return
    legs = [j for j in traj.joints if j.startswith(("RLEG_", "LLEG_"))]
    on_bus = {"vcan0": legs, "vcan1": [j for j in traj.joints if j not in legs]}
    frames = {"vcan0": [], "vcan1": []}
    for line in dump.read_text().splitlines():  # candump -L: (time) interface id#data
        _, channel, frame = line.split()
        frame_id, data = frame.split("#")
        frames[channel].append((int(frame_id, 16), bytes.fromhex(data)))
    for channel, names in on_bus.items():
        cycles, pending = 0, {}
        for cob, data in frames[channel]:
            if cob == 0x080 and len(pending) == len(names):  # the SYNC closes a cycle of this bus
                for node, counts in pending.items():
                    q = traj.positions[cycles, traj.joints.index(names[node - 1])]
                    assert abs(counts - q * COUNTS_PER_RADIAN) <= 0.5 + 1e-9, (channel, cycles, node)
                cycles, pending = cycles + 1, {}
            elif 0x201 <= cob <= 0x200 + len(names) and len(data) == 4:
                pending[cob - 0x200] = struct.unpack("<i", data)[0]
            else:  # nothing else on a bus but NMT, SYNC, EMCY, TPDOs, SDO start-up and heartbeats
                assert cob == 0x000 or 0x080 <= cob <= 0x1FF or 0x581 <= cob <= 0x67F or 0x701 <= cob <= 0x77F, \
                    (channel, hex(cob))
        assert cycles == STEPS, (channel, cycles)


def test_a_receiver_that_stalls_loses_no_frame_on_vcan0():
    """4000 frames sent while the receiving bus reads nothing: a plain SocketCAN socket keeps
    about 280 of them (the kernel's default receive buffer), a bus open_bus opened keeps all."""
    import socket

    from hqpbench.can.bus import BusConfig, open_bus

    n = 4000
    plain = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    plain.bind(("vcan0",))
    plain.setblocking(False)
    receiver = open_bus(BusConfig("socketcan", "vcan0"))
    sender = can.Bus(interface="socketcan", channel="vcan0")
    try:
        for i in range(n):  # in cycles of 28 frames, as a stream sends them (a burst of 4000 at once
            # would overflow the kernel's backlog of 1000 frames before any socket queues them)
            sender.send(can.Message(arbitration_id=0x100 + i % 28, data=i.to_bytes(4, "little"), is_extended_id=False))
            if i % 28 == 27:
                time.sleep(0.002)
        got = []
        while (msg := receiver.recv(timeout=0.5)) is not None:
            got.append(int.from_bytes(msg.data, "little"))
        kept_plain = 0
        with contextlib.suppress(BlockingIOError):
            while plain.recv(16):
                kept_plain += 1
    finally:
        sender.shutdown()
        receiver.shutdown()
        plain.close()
    assert got == list(range(n)), f"kept {len(got)} of {n} (a plain socket: {kept_plain})"
    assert kept_plain < n, kept_plain  # the default queue drops frames: the test can fail
