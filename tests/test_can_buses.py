"""Several buses (can.buses): every joint on exactly one bus, each bus its own frames, SYNC,
budget and statistics; frames decoded here with cantools from the robot's DBC (an independent
reader), the closed loop over two buses checked against the open-loop run."""

import math
import re

import can
import cantools
import numpy as np
import pytest
from run_cli import hqpbench, one_line_refusal
from test_hil_closed_loop import CLOSED, DBC_RESOLUTION, STEPS, _run

from hqpbench.can import BusConfig, CanSettings, Joints, JointTrajectory
from hqpbench.can.buses import BusGroup, assign, bus_log, make_profile, split_groups
from hqpbench.can.eds import COUNTS_PER_RADIAN
from hqpbench.can.protocol import SYNC_ID, shipped_dbc
from hqpbench.can.timing import frame_bits
from hqpbench.exceptions import CanConfigError

LEGS = "RLEG_*,LLEG_*"
NAMES = ["RLEG_JOINT0", "RLEG_JOINT1", "LLEG_JOINT0", "CHEST_JOINT0", "HEAD_JOINT0"]


def _groups(*pairs):
    return tuple(BusGroup(c, tuple(p.split(","))) for c, p in pairs)


def test_each_joint_goes_to_the_first_bus_that_names_it():
    assert assign(NAMES, _groups(("a", "RLEG_*,LLEG_*"), ("b", "*"))) == [[0, 1, 2], [3, 4]]
    with pytest.raises(CanConfigError, match="bus 'b' carries no joint"):
        assign(NAMES, _groups(("a", "*"), ("b", "HEAD_*")))


@pytest.mark.parametrize("groups, message", [
    ((("a", "RLEG_*"),), r"3 joint\(s\) on no bus \(LLEG_JOINT0, CHEST_JOINT0, HEAD_JOINT0\)"),
    ((("a", "ARM_*"), ("b", "*")), "'ARM_\\*' matches no joint"),
    ((("a", "RLEG_*"), ("a", "*")), "channel 'a' is listed twice"),
])
def test_a_bus_layout_that_cannot_be_is_one_message(groups, message):
    with pytest.raises(CanConfigError, match=message):
        assign(NAMES, _groups(*groups))


def test_bus_logs_and_even_splits():
    assert bus_log("out/sent.log", "vcan0") == "out/sent.vcan0.log"
    assert bus_log("sent.asc", "239.74.163.2:43114") == "sent.239_74_163_2_43114.asc"
    groups = split_groups([f"j{i}" for i in range(28)], 10)
    sizes = [len(g.joints) for g in groups]
    assert sum(sizes) == 28 and max(sizes) - min(sizes) <= 1 and len({g.channel for g in groups}) == 10
    with pytest.raises(CanConfigError, match="--buses 29"):
        split_groups([f"j{i}" for i in range(28)], 29)
    assert BusGroup.parse("vcan1=RLEG_*, LLEG_*") == BusGroup("vcan1", ("RLEG_*", "LLEG_*"))
    with pytest.raises(CanConfigError, match="CHANNEL=PATTERN"):
        BusGroup.parse("vcan1")


def _joints(n=28):
    names = [f"J{i}" for i in range(n)]
    return Joints(names, -np.ones(n), np.ones(n), 2 * np.ones(n))


def test_each_bus_is_budgeted_for_its_own_joints_and_sync():
    """dbc at 1 kHz, answers every cycle: a bus of m joints carries m commands, a SYNC and m
    answers; the load from the frame sizes in closed form (44 + 8n bits, a stuff bit per 4 of
    the 34 + 8n stuffed ones, 3 of interframe space)."""
    joints = _joints()
    groups = split_groups(joints.names, 3, "x")
    settings = CanSettings(bus=BusConfig("socketcan", "can0"), buses=groups, reply_every=1)
    loads = make_profile(joints, settings, 0.001).budget(1000.0, check=False)

    def bits(n):
        return 44 + 8 * n + (34 + 8 * n - 1) // 4 + 3

    assert bits(8) == frame_bits(8, False)[0] == 135
    assert [b["channel"] for b in loads["per_bus"]] == ["x-0", "x-1", "x-2"]
    for b, group in zip(loads["per_bus"], groups):
        m = len(group.joints)
        assert b["frames_per_cycle"] == 2 * m + 1
        assert b["bits_nominal"] == 2 * m * bits(8) + bits(6)  # the SYNC carries 6 bytes
        assert b["load"] == pytest.approx(b["bits_nominal"] / 1e6 * 1000)
    assert loads["load"] == max(b["load"] for b in loads["per_bus"])
    with pytest.raises(CanConfigError, match="dbc: 10 joints at 1000 Hz"):  # each bus refused on its own
        make_profile(joints, settings, 0.001).budget(1000.0)


def test_fault_injection_needs_a_single_bus():
    settings = CanSettings(profile="cia402", buses=split_groups(_joints().names, 2), fault=(1, 5, "fault"))
    with pytest.raises(CanConfigError, match="can.fault with can.buses"):
        make_profile(_joints(), settings, 0.01)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out, run = _run(tmp_path_factory.mktemp("open"))
    assert out.returncode == 0, out.stderr
    return run


def test_two_buses_carry_their_own_joints_decoded_with_the_robots_dbc(tmp_path, short_run):
    out = hqpbench("stream", str(short_run.path), "--with-joint-sim", "--interface", "virtual", "--bus",
                   f"legs={LEGS}", "--bus", "rest=*", "--log", str(tmp_path / "sent.log"), "--speed", "100",
                   timeout=300)
    assert out.returncode == 0, out.stderr
    assert re.search(r"^legs: bus budget: 25 frames a cycle", out.stderr, re.M)  # 12 commands, SYNC, 12 answers
    traj = JointTrajectory.from_run(short_run.path)
    db = cantools.database.load_file(str(shipped_dbc("hrp2_standin")), strict=True)
    legs = [j for j in traj.joints if j.startswith(("RLEG_", "LLEG_"))]
    rest = [j for j in traj.joints if j not in legs]
    for channel, names in (("legs", legs), ("rest", rest)):
        frames = list(can.LogReader(str(tmp_path / f"sent.{channel}.log")))
        assert len(frames) == STEPS * (len(names) + 1)
        for k in range(STEPS):
            cycle = frames[k * (len(names) + 1):(k + 1) * (len(names) + 1)]
            sync = db.decode_message(SYNC_ID, bytes(cycle[-1].data))
            assert cycle[-1].arbitration_id == SYNC_ID and sync["step"] == k and sync["joints"] == len(names)
            for frame, name in zip(cycle[:-1], names):  # the joint's own message of the whole robot's DBC
                message = db.get_message_by_frame_id(frame.arbitration_id)
                assert message.name == f"JOINT_CMD_{name}"
                position = db.decode_message(frame.arbitration_id, bytes(frame.data))["position"]
                assert abs(position - traj.positions[k, traj.joints.index(name)]) <= DBC_RESOLUTION / 2 + 1e-12
    # the totals add the buses up; each bus has its own table
    totals = _table(out.stdout, "streamed")
    assert totals["buses"] == "2" and totals["frames"] == str(STEPS * 29 + STEPS)  # a SYNC a bus
    assert _table(out.stdout, "streamed", "bus legs")["frames"] == str(STEPS * (len(legs) + 1))
    assert _table(out.stdout, "joint emulator", "bus rest")["cycles"] == str(STEPS)


def _table(stdout: str, title: str, suffix: str | None = None) -> dict:
    lines = stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(title)
                 and (line.endswith(suffix) if suffix else not re.search(r", bus \S+$", line)))
    table = {}
    for line in lines[start + 1:]:
        if not line.startswith("  "):
            break
        table[line.split()[0]] = line.split()[-1]
    return table


@pytest.mark.parametrize("profile, quantum", [("dbc", DBC_RESOLUTION), ("cia402", 1.0 / COUNTS_PER_RADIAN)])
def test_the_closed_loop_over_two_buses_is_the_open_loop_within_the_resolution(tmp_path, short_run, profile,
                                                                               quantum):
    out, run = _run(tmp_path, *CLOSED, "--profile", profile, "--bus", f"legs={LEGS}", "--bus", "rest=*")
    assert out.returncode == 0, out.stderr
    assert [b["channel"] for b in run.manifest["hil"]["buses"]] == ["legs", "rest"]
    commanded, measured = run.series("commanded").data[:, 1:], run.series("measured").data[:, 1:]
    assert np.abs(measured - commanded).max() <= quantum / 2 + 1e-12
    cols = slice(1 + run.record.actuated_joints.first_column, None)
    drift = np.abs(run.q.data[:, cols] - short_run.q.data[:, cols]).max(axis=1)
    assert np.all(drift <= np.arange(STEPS + 1) * quantum / 2 + 1e-12), drift
    assert "CAN stream, bus legs" in out.stdout and "CAN stream, bus rest" in out.stdout


def test_buses_in_the_experiment_file_and_their_refusals(tmp_path, short_run):
    import yaml

    base = yaml.safe_load((short_run.path / "config.yaml").read_text())

    def write(name, buses):
        path = tmp_path / name
        path.write_text(yaml.safe_dump({**base, "can": {"interface": "virtual", "buses": buses}}))
        return path

    out = hqpbench("validate", str(write("two.yaml", [{"channel": "legs", "joints": ["RLEG_*", "LLEG_*"]},
                                                     {"channel": "rest", "joints": ["*"]}])), timeout=120)
    assert out.returncode == 0, out.stderr
    for bad, message in (([{"channel": "legs"}], "joints"), ([{"channel": "legs", "joints": []}], "at least one joint"),
                         ([], "at least one bus")):
        one_line_refusal(hqpbench("validate", str(write("bad.yaml", bad)), timeout=120), "can.buses", message)
    path = write("nobus.yaml", [{"channel": "legs", "joints": ["RLEG_*"]}])
    one_line_refusal(hqpbench("run", str(path), "--can", "--with-joint-sim", "--quiet", "-o", str(tmp_path),
                              timeout=300), "can.buses", "on no bus")


def test_bench_can_over_several_buses_reports_each_buss_frames(tmp_path, short_run):
    out = hqpbench("bench", "can", str(short_run.path), "--buses", "3", "--rate", "200", "--duration", "0.5",
                   "--json", timeout=600)
    assert out.returncode == 0, out.stderr
    import json

    result = json.loads(out.stdout)
    cycles = result["sent"]["cycles"]
    assert result["buses"] == 3 and cycles == 100
    assert result["sent"]["frames"] == cycles * (28 + 3) and result["lost_frames"] == 0
    assert len(result["budget"]["per_bus"]) == 3
    assert sum(b["frames_per_cycle"] for b in result["budget"]["per_bus"]) == 28 + 3 + 3  # one answer a bus
    assert math.isfinite(result["headroom"])
    threads = result["threads"]  # the same stream from a thread per bus, measured in the same run
    assert threads["sent"]["frames"] == cycles * (28 + 3) and threads["lost_frames"] == 0
