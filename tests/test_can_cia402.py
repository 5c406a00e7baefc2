"""CiA 402 on the virtual bus: the master brings every emulated drive to "operation enabled" in
CSP, each step's RPDOs carry the run's positions (decoded here from the CiA 301 frame layout,
not with canopen), the drives follow, and a fault, a silent drive or a stuck state machine stop
the stream with an error naming the node."""

import json
import struct
import uuid
from pathlib import Path

import can
import numpy as np
import pytest

from hqpbench.can import BusConfig, CanSettings, Joints, JointTrajectory, LiveStream, drive_sim, get_profile, open_bus
from hqpbench.can.eds import COUNTS_PER_RADIAN, default_drives, eds_text
from hqpbench.exceptions import CanConfigError, DriveError
from hqpbench.experiment import load_experiment, run_experiment

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "experiments" / "scenario1_prioritized.yaml"


def _side(joints, settings, dt):
    """The cia402 profile for these joints (the drives need no limits)."""
    nan = np.full(len(joints), np.nan)
    return get_profile("cia402")(Joints(list(joints), nan, nan, nan), settings, dt)


def drives_beside(joints, settings, dt, fault=None):
    return _side(joints, settings, dt).emulator(fault=fault)


def open_cia402(joints, settings, dt, rate=None):
    return _side(joints, settings, dt).open(rate)


def assert_rpdo_stream(messages, positions, steps: int) -> None:
    """The stream as a decoder that knows only CiA 301 sees it: per cycle RPDO1 of nodes 1 to 28
    (0x200 + node, 4 bytes LE int32 counts), then a SYNC; every target within half an increment
    of ``positions[cycle]`` at the default counts per radian."""
    cycles, pending = 0, {}
    for msg in messages:
        cob = msg.arbitration_id
        if cob == 0x080 and cycles < steps and len(pending) == 28:  # a SYNC closes a cycle
            for node, counts in pending.items():
                assert abs(counts - positions[cycles][node - 1] * COUNTS_PER_RADIAN) <= 0.5 + 1e-9, (cycles, node)
            cycles, pending = cycles + 1, {}
        elif 0x201 <= cob <= 0x21C and len(msg.data) == 4:
            pending[cob - 0x200] = struct.unpack("<i", bytes(msg.data))[0]
    assert cycles == steps


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    config = load_experiment(SCENARIO, [("steps", 40), ("solver.backend", "direct")])
    return run_experiment(config, out_dir=tmp_path_factory.mktemp("runs")).path


@pytest.fixture(scope="module")
def trajectory(run):
    return JointTrajectory.from_run(run)


@pytest.fixture()
def settings():
    return CanSettings(bus=BusConfig("virtual", f"cia402-{uuid.uuid4().hex[:8]}"), profile="cia402")


def test_every_rpdo_carries_the_runs_position_and_the_drives_follow(trajectory, settings):
    log = open_bus(settings.bus)  # a third listener on the bus: what a candump would see
    frames = []
    notifier = can.Notifier(log, [frames.append], 0.1)
    try:
        with drives_beside(trajectory.joints, settings, trajectory.dt) as drives:
            with open_cia402(trajectory.joints, settings, trajectory.dt) as master:
                assert all(d.state == drive_sim.ENABLED_WORD for d in drives.drives.values())
                master.replay(trajectory, speed=4.0)
                master.wait_for_answers()
        stats = master.stats.summary()
        assert stats["cycles"] == trajectory.steps and stats["answered_cycles"] == trajectory.steps
        assert drives.stats.summary()["missing_rpdos"] == 0
        final = np.array([d.actual for d in drives.drives.values()]) / COUNTS_PER_RADIAN
        np.testing.assert_allclose(final, trajectory.positions[-1], atol=1.0 / COUNTS_PER_RADIAN)
        np.testing.assert_allclose(master.position, final, atol=1e-12)  # what the TPDOs reported
    finally:
        notifier.stop()
        log.shutdown()
    assert_rpdo_stream(frames, trajectory.positions, trajectory.steps)


def test_a_cycle_answered_after_the_next_sync_is_late_not_lost(trajectory, settings, monkeypatch):
    """The drives hold their answers to SYNC 5 for three periods, so they arrive after SYNCs 6
    to 8 have gone out: every cycle still counts as answered, and the latency shows the wait."""
    import time

    original = drive_sim.DriveEmulator._on_sync
    seen = {"syncs": 0}

    def slow(self, can_id, data, timestamp):
        seen["syncs"] += 1
        if seen["syncs"] == 5:
            time.sleep(3 * trajectory.dt)
        original(self, can_id, data, timestamp)

    monkeypatch.setattr(drive_sim.DriveEmulator, "_on_sync", slow)
    with drives_beside(trajectory.joints, settings, trajectory.dt):
        with open_cia402(trajectory.joints, settings, trajectory.dt) as master:
            master.replay(trajectory, speed=1.0, cycles=12)
            master.wait_for_answers()
    stats = master.stats.summary()
    assert stats["cycles"] == stats["answered_cycles"] == 12
    assert stats["latency_ms"]["max"] >= 2e3 * trajectory.dt  # SYNC 5 answered after SYNC 7 at least


def test_a_faulting_drive_stops_the_stream_naming_its_node(trajectory, settings):
    with drives_beside(trajectory.joints, settings, trajectory.dt, fault=(3, 10, "fault")):
        with open_cia402(trajectory.joints, settings, trajectory.dt) as master:
            with pytest.raises(DriveError, match=rf"node 3 \(joint {trajectory.joints[2]}\): (EMCY 0x5530|statusword)"):
                master.replay(trajectory, speed=1.0)
    assert 10 <= master.stats.cycles < trajectory.steps


def test_a_silent_drive_stops_the_stream_after_three_heartbeats(trajectory, settings):
    with drives_beside(trajectory.joints, settings, trajectory.dt, fault=(5, 2, "heartbeat")):
        with open_cia402(trajectory.joints, settings, trajectory.dt) as master:
            with pytest.raises(DriveError, match=r"node 5 \(joint .*\): no heartbeat for 0\.[3-9]\d s"):
                master.replay(trajectory, cycles=200, speed=1.0)  # 2 s at dt = 10 ms


def test_a_drive_stuck_in_its_state_machine_is_named_with_its_state(trajectory, settings, monkeypatch):
    stuck = dict(drive_sim.TRANSITIONS)
    del stuck[(drive_sim.READY_WORD, 0x07)]  # "switch on" ignored: the drive stays ready to switch on
    monkeypatch.setattr(drive_sim, "TRANSITIONS", stuck)
    with drives_beside(trajectory.joints, settings, trajectory.dt):
        with pytest.raises(DriveError, match=r"node 1 \(joint .*\): stuck in 'ready to switch on', waiting for "
                                             r"'switched on'"):
            open_cia402(trajectory.joints, settings, trajectory.dt)


def test_a_live_run_to_a_faulting_drive_fails_with_its_folder_naming_the_node(tmp_path, settings):
    config = load_experiment(SCENARIO, [("steps", 60), ("solver.backend", "direct")])
    from hqpbench.robot import actuated_joints

    joints, lower, upper, velocity, first = actuated_joints(config.robot)
    with drives_beside(joints, settings, config.dt, fault=(7, 20, "fault")):
        live = LiveStream.open(Joints(list(joints), lower, upper, velocity), first, settings, config.dt)
        try:
            with pytest.raises(DriveError, match="node 7"):
                run_experiment(config, out_dir=tmp_path, on_step=live)
        finally:
            live.close()
    (folder,) = tmp_path.iterdir()
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["status"] == "failed" and "node 7" in manifest["error"]


def test_the_eds_is_a_cia402_csp_drive_canopen_reads(tmp_path):
    import canopen

    path = tmp_path / "robot.eds"
    path.write_text(eds_text("robot", default_drives(["a", "b"]), 0.005))
    od = canopen.import_od(str(path), 2)
    assert od[0x1000].default == 0x00020192  # device profile 402
    assert od[0x1400][1].default == 0x202 and od[0x1800][1].default == 0x182  # PDO COB-IDs of node 2
    assert od[0x1600][1].default == 0x607A0020  # RPDO1: target position, 32 bits
    assert (od[0x1A00][1].default, od[0x1A00][2].default) == (0x60410010, 0x60640020)
    assert (od[0x60C2][1].default, od[0x60C2][2].default) == (5, -3)  # 5 x 10^-3 s
    assert od[0x608F][1].default == 2**19


def test_a_joints_units_direction_and_node_come_from_the_can_section(trajectory, tmp_path):
    """can.drives: joint 0 on node 40, reversed, 10x finer, offset 0.1 rad; the RPDO of node 40
    carries -10 x counts_per_rad x (q - 0.1), decoded here."""
    from hqpbench.experiment.config import can_section
    from hqpbench.yamlio import Node

    joint = trajectory.joints[0]
    section = can_section(Node({"profile": "cia402", "interface": "virtual", "channel": f"units-{uuid.uuid4().hex[:6]}",
                                "drives": {joint: {"node": 40, "counts_per_rad": 10 * COUNTS_PER_RADIAN,
                                                   "direction": -1, "offset": 0.1}}}, "exp.yaml", "can"))
    settings = CanSettings.from_section(section)
    log = open_bus(settings.bus)
    frames = []
    notifier = can.Notifier(log, [frames.append], 0.1)
    try:
        with drives_beside(trajectory.joints, settings, trajectory.dt), \
                open_cia402(trajectory.joints, settings, trajectory.dt) as master:
            master.replay(trajectory, speed=None, cycles=3)
    finally:
        notifier.stop()
        log.shutdown()
    sent = [struct.unpack("<i", bytes(m.data))[0] for m in frames if m.arbitration_id == 0x200 + 40]
    want = [-10 * COUNTS_PER_RADIAN * (trajectory.positions[k][0] - 0.1) for k in range(3)]
    assert len(sent) == 3 and all(abs(a - b) <= 0.5 + 1e-6 for a, b in zip(sent, want))


@pytest.mark.parametrize("drives, message", [
    ({"nope": {"node": 3}}, "not a joint of the robot"),
    ({"RLEG_JOINT0": {"node": 2}}, r"node id\(s\) \[2\] given to two joints"),
])
def test_a_bad_drive_table_is_refused_before_anything_is_sent(trajectory, drives, message):
    settings = CanSettings(bus=BusConfig("virtual", "x"), profile="cia402", drives=drives)
    from hqpbench.exceptions import CanConfigError

    with pytest.raises(CanConfigError, match=message):
        open_cia402(trajectory.joints, settings, trajectory.dt)


def _classic_bits(n: int) -> int:
    # a classic data frame with an 11-bit id: SOF, id, RTR, IDE, r0, DLC (19), data, CRC (15),
    # CRC delimiter, ACK slot and delimiter, EOF (10), and a stuff bit after every 4 of the 34 + 8 n
    # bits that are stuffed (worst case), then 3 bits of interframe space
    return 19 + 8 * n + 15 + 10 + (34 + 8 * n - 1) // 4 + 3


def test_the_cia402_budget_is_the_worst_case_bits_of_its_frames():
    can0 = BusConfig("socketcan", "can0")
    joints = [f"j{i}" for i in range(28)]

    def bus_budget(rate, bus, check=True):
        return _side(joints, CanSettings(bus=bus, profile="cia402"), 0.01).budget(rate, check)

    bits = 28 * _classic_bits(4) + _classic_bits(0) + 28 * _classic_bits(6)  # RPDOs, SYNC, TPDOs
    result = bus_budget(100.0, can0)
    assert result["bits_nominal"] == bits
    assert result["load"] == pytest.approx(bits * 100 / 1e6)
    assert result["max_rate"] == pytest.approx(0.7 * 1e6 / bits)
    # at 1 kHz a bus within 70 % carries k drives with k (bits of RPDO + TPDO) + SYNC <= 700 bits
    per_bus = max(k for k in range(1, 29) if k * (_classic_bits(4) + _classic_bits(6)) + _classic_bits(0) <= 700)
    assert bus_budget(1000.0, can0, check=False)["buses"] == -(-28 // per_bus)
    with pytest.raises(CanConfigError, match=r"cia402: 28 drives at 1000 Hz: .*1 Mbit/s.* load the bus \d+ %.*"
                                             rf"up to \d+ Hz.*over {-(-28 // per_bus)} buses$"):
        bus_budget(1000.0, can0)
    assert bus_budget(1000.0, BusConfig("udp_multicast", "239.74.163.2"))["load"] > 1  # reported, not refused


def test_a_cia402_stream_the_bus_cannot_carry_is_refused_before_the_bus_opens(run):
    """1 kHz (dt 0.01 at --speed 10) on can0: refused with exit 2 naming the rate a bus carries;
    this machine has no can0, so an attempt to open it first would have ended in exit 5."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "hqpbench.cli", "stream", str(run), "--profile", "cia402",
                           "--interface", "socketcan", "--channel", "can0", "--speed", "10"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert "28 drives at 1000 Hz" in done.stderr and "split the drives over 10 buses" in done.stderr


def _drives_process(group: str, *extra: str):
    import subprocess
    import sys

    drives = subprocess.Popen([sys.executable, "-m", "hqpbench.cli", "joint-sim", "--robot", "hrp2_standin",
                               "--profile", "cia402", "--interface", "udp_multicast", "--channel", group, "--dt",
                               "0.01", "--duration", "120", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    ready = drives.stderr.readline()
    assert "CiA 402 drive emulator for 28 joints" in ready, ready + drives.stderr.read()
    return drives


def _run_cli(tmp_path, group: str, steps: int):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "hqpbench.cli", "run", str(SCENARIO), "--set", f"steps={steps}",
                           "--backend", "direct", "--quiet", "-o", str(tmp_path), "--can", "--profile", "cia402",
                           "--interface", "udp_multicast", "--channel", group], capture_output=True, text=True,
                          timeout=300)


def test_run_can_cia402_drives_another_process_through_the_cli(tmp_path):
    """hqpbench run --can --profile cia402, the drives in a second process (udp_multicast joins
    the two without kernel CAN): every step reaches every drive, one SYNC each, none missing."""
    group = "239.74.163.11"  # a group of this test's own
    drives = _drives_process(group, "--cycles", "30")
    try:
        done = _run_cli(tmp_path, group, 30)
        out, err = drives.communicate(timeout=120)
    finally:
        if drives.poll() is None:
            drives.kill()
    assert done.returncode == 0, done.stderr
    stats = {line.split()[0]: int(line.split()[-1]) for line in out.splitlines() if line.startswith("  ")}
    assert stats["cycles"] == 30 and stats["rpdos"] == 30 * 28 and stats["missing_rpdos"] == 0, out + err
    (folder,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    assert json.loads((folder / "manifest.json").read_text())["status"] == "completed"


def test_run_can_cia402_to_a_faulting_drive_exits_5_with_a_failed_folder_naming_it(tmp_path):
    group = "239.74.163.12"
    drives = _drives_process(group, "--fault", "9:12")
    try:
        done = _run_cli(tmp_path, group, 60)
    finally:
        drives.kill()
        drives.communicate(timeout=60)
    assert done.returncode == 5, done.stderr
    assert "node 9" in done.stderr and "Traceback" not in done.stderr
    (folder,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["status"] == "failed" and "node 9" in manifest["error"]


def test_a_drive_whose_eds_maps_the_velocity_offset_receives_qdot_beside_each_target(trajectory, tmp_path):
    """With 0x60B1 mapped in the EDS's RPDO1 (hqpbench eds --velocity-offset), every RPDO is 8
    bytes: the target within one increment of q_k+1, the velocity offset within one increment/s
    of qdot_k, decoded here from the bus."""
    eds = tmp_path / "offset.eds"
    # heartbeats every second: the mapping is under test, not the supervision, and on a loaded
    # machine 28 emulated drives sharing this process once fell silent for 0.3 s (3 x 100 ms)
    eds.write_text(eds_text("robot", default_drives(trajectory.joints), trajectory.dt, velocity_offset=True,
                            heartbeat_ms=1000))
    settings = CanSettings(bus=BusConfig("virtual", f"cia402-{uuid.uuid4().hex[:8]}"), profile="cia402", eds=str(eds))
    log = open_bus(settings.bus)
    frames = []
    notifier = can.Notifier(log, [frames.append], 0.1)
    try:
        with drives_beside(trajectory.joints, settings, trajectory.dt) as drives:
            with open_cia402(trajectory.joints, settings, trajectory.dt) as master:
                assert all(master.velocity_offset)
                master.replay(trajectory, speed=4.0)
                master.wait_for_answers()
            last = {node: d.velocity_offset for node, d in drives.drives.items()}
    finally:
        notifier.stop()
        log.shutdown()
    cycle, pending, checked = 0, {}, 0
    for msg in frames:
        if msg.arbitration_id == 0x080 and len(pending) == 28:
            for node, (counts, velocity) in pending.items():
                assert abs(counts - trajectory.positions[cycle][node - 1] * COUNTS_PER_RADIAN) <= 0.5 + 1e-9
                assert abs(velocity - trajectory.velocities[cycle][node - 1] * COUNTS_PER_RADIAN) <= 0.5 + 1e-9
                checked += 1
            cycle, pending = cycle + 1, {}
        elif 0x201 <= msg.arbitration_id <= 0x21C:
            assert len(msg.data) == 8
            pending[msg.arbitration_id - 0x200] = struct.unpack("<ii", bytes(msg.data))
    assert cycle == trajectory.steps and checked == 28 * trajectory.steps
    assert np.abs(trajectory.velocities[-1]).max() > 0  # the check saw moving joints
    for node, velocity in last.items():  # the drives stored what they received
        assert velocity == round(trajectory.velocities[-1][node - 1] * COUNTS_PER_RADIAN)


def test_the_velocity_offset_is_counted_in_the_budget(tmp_path):
    from hqpbench.can.eds import maps_velocity_offset

    plain, offset = tmp_path / "plain.eds", tmp_path / "offset.eds"
    drives = default_drives([f"j{i}" for i in range(28)])
    plain.write_text(eds_text("robot", drives, 0.01))
    offset.write_text(eds_text("robot", drives, 0.01, velocity_offset=True))
    assert not maps_velocity_offset(str(plain)) and maps_velocity_offset(str(offset))
    bits = 28 * _classic_bits(8) + _classic_bits(0) + 28 * _classic_bits(6)
    settings = CanSettings(bus=BusConfig("socketcan", "can0"), profile="cia402", eds=str(offset))
    assert _side([d.joint for d in drives], settings, 0.01).budget(100.0, check=False)["bits_nominal"] == bits


@pytest.mark.parametrize("text", ["garbage\n[x", "[FileInfo]\nFileName=x.eds\n"])
def test_a_file_that_is_not_a_csp_eds_is_one_line_naming_it(run, tmp_path, text):
    import subprocess
    import sys

    eds = tmp_path / "bad.eds"
    eds.write_text(text)
    done = subprocess.run([sys.executable, "-m", "hqpbench.cli", "stream", str(run), "--profile", "cia402", "--eds",
                           str(eds), "--interface", "virtual", "--with-joint-sim"], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert str(eds) in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_the_heartbeat_period_is_the_eds_own_and_supervised_as_such(trajectory, tmp_path):
    """0x1017 from the EDS (hqpbench eds --heartbeat-ms): the master gives every drive that
    producer time and counts silence in its periods, as its message says."""
    eds = tmp_path / "slow.eds"
    eds.write_text(eds_text("robot", default_drives(trajectory.joints), trajectory.dt, heartbeat_ms=250))
    settings = CanSettings(bus=BusConfig("virtual", f"cia402-{uuid.uuid4().hex[:8]}"), profile="cia402", eds=str(eds))
    with drives_beside(trajectory.joints, settings, trajectory.dt, fault=(5, 2, "heartbeat")) as drives:
        with open_cia402(trajectory.joints, settings, trajectory.dt) as master:
            assert set(master.heartbeat_ms.values()) == {250}
            assert {d.node.sdo[0x1017].raw for d in drives.drives.values()} == {250}  # written by SDO
            with pytest.raises(DriveError, match=r"node 5 \(joint .*\): no heartbeat for .* \(producer time 250 ms\)"):
                master.replay(trajectory, cycles=400, speed=1.0)  # 4 s at dt = 10 ms


def test_the_eds_names_the_file_it_is_written_to(tmp_path):
    import configparser
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "eds", "-o", str(tmp_path / "robot.eds")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    eds = configparser.ConfigParser(strict=False)
    eds.read(tmp_path / "robot.eds")
    assert eds["FileInfo"]["FileName"] == "robot.eds"
