"""The CAN FD profile: commands of ten joints per 64-byte frame, read back by a decoder written
here from the layout the module documents (not with the module's own database), end to end on
the virtual bus, and the bus budget against the known worst case of a classic frame."""

import struct
import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest

from hqpbench.can import BusConfig, CanSettings, Joints, JointTrajectory, LiveStream, get_profile
from hqpbench.can.dbc_profile import protocol_for
from hqpbench.can.timing import MAX_LOAD, frame_bits
from hqpbench.exceptions import CanConfigError
from hqpbench.experiment import load_experiment, run_experiment

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "experiments" / "scenario1_prioritized.yaml"


@pytest.fixture(scope="module")
def trajectory(tmp_path_factory):
    config = load_experiment(SCENARIO, [("steps", 30), ("solver.backend", "direct")])
    return JointTrajectory.from_run(run_experiment(config, out_dir=tmp_path_factory.mktemp("runs")).path)


def _decode(frame_id: int, data: bytes, n_joints: int) -> dict[int, tuple[float, float, int]]:
    """Joint index -> (position, velocity, counter) of a packed command frame: byte 0 the
    counter, then 6 bytes a joint (int32 position x 1e-6 rad, int16 velocity x 1e-3 rad/s), LE."""
    group = frame_id - 0x100
    out = {}
    for i in range(10):
        j = group * 10 + i
        if j >= n_joints:
            break
        pos, vel = struct.unpack_from("<ih", data, 1 + 6 * i)
        out[j] = (pos * 1e-6, vel * 1e-3, data[0])
    return out


def assert_fd_stream(messages, positions, steps: int) -> None:
    """Per cycle three packed command frames then a SYNC, in step order with its counter, and
    every joint's position within one increment of ``positions[step]`` (what a candump shows)."""
    assert len(messages) == 4 * steps
    step, seen = -1, {}
    for m in messages:
        if m.arbitration_id == 0x080:
            sync_step, counter = struct.unpack_from("<IB", bytes(m.data))
            assert sync_step == step + 1 and counter == sync_step % 256 and len(seen) == 28
            for j, (pos, _, c) in seen.items():
                assert c == counter and abs(pos - positions[sync_step][j]) <= 1e-6
            step, seen = sync_step, {}
        else:
            assert m.is_fd and len(m.data) == 64
            seen.update(_decode(m.arbitration_id, bytes(m.data), 28))
    assert step == steps - 1


def _settings(channel, **kw):
    return CanSettings(bus=BusConfig("virtual", channel, fd=True), **kw)


def test_twenty_eight_joints_take_three_fd_frames_and_the_sync(trajectory):
    protocol = protocol_for(Joints.of_trajectory(trajectory), _settings("x"))
    frames = protocol.encode_step(7, trajectory.positions[7], trajectory.velocities[7])
    assert [fid for fid, _ in frames] == [0x100, 0x101, 0x102, 0x080]
    assert [len(p) for p, in [(p,) for _, p in frames]][:3] == [64, 64, 64]
    got = {}
    for fid, payload in frames[:3]:
        got.update(_decode(fid, payload, 28))
    assert sorted(got) == list(range(28))
    for j, (pos, vel, counter) in got.items():
        assert counter == 7
        assert abs(pos - trajectory.positions[7][j]) <= 0.5e-6 + 1e-12  # within half an increment
        assert abs(vel - trajectory.velocities[7][j]) <= 0.5e-3 + 1e-12


def test_end_to_end_on_the_virtual_bus_every_frame_is_the_runs_trajectory(trajectory, tmp_path):
    log = tmp_path / "fd.log"
    channel = "fd-e2e"
    settings = _settings(channel, log=str(log), reply_every=1)
    side = get_profile("fd")(Joints.of_trajectory(trajectory), settings, trajectory.dt)
    with side.emulator() as sim, side.open() as streamer:
        streamer.replay(trajectory, speed=5.0)
        streamer.wait_for_answers(timeout=5.0)
    n = trajectory.steps
    assert sim.stats.summary()["cycles"] == n and sim.stats.summary()["incomplete_cycles"] == 0
    np.testing.assert_allclose(sim.position, trajectory.positions[-1], atol=0.5e-6 + 1e-12)
    messages = list(can.LogReader(str(log)))
    assert len(messages) == 4 * n and all(m.is_fd and m.bitrate_switch for m in messages)
    assert_fd_stream(messages, trajectory.positions, n)


def test_a_classic_frame_costs_the_known_worst_case_and_fd_carries_more_per_bit():
    assert frame_bits(8, fd=False) == (135, 0)  # 11-bit id, 8 bytes, every stuff bit, 3 bits IFS
    assert frame_bits(0, fd=False) == (55, 0) and frame_bits(6, fd=False) == (115, 0)
    nominal, data = frame_bits(64, fd=True)
    assert nominal == 34 and 8 * 64 < data < 8 * 64 * 1.4
    assert frame_bits(64, fd=True, brs=False) == (nominal + data, 0)


def test_a_load_above_the_bound_is_refused_on_a_real_bus_and_reported_on_the_virtual_one(trajectory):
    classic = CanSettings(bus=BusConfig("socketcan", "vcan0"))
    dbc = get_profile("dbc")(Joints.of_trajectory(trajectory), classic, 0.01)
    load = dbc.budget(100.0)  # 100 Hz: 28 x 135 bits + a 6-byte SYNC (115) = 39 %
    assert load["load"] == pytest.approx((28 * 135 + 115) * 100 / 1e6) and load["load"] < MAX_LOAD
    with pytest.raises(CanConfigError, match=r"dbc: 28 joints at 1000 Hz: 29 frames .*load the bus 39\d %.*above"):
        dbc.budget(1000.0)
    with pytest.raises(CanConfigError, match="above the 70 % bound"):
        LiveStream.open(Joints.of_trajectory(trajectory), 6, classic, dt=0.001)
    fd = CanSettings(bus=BusConfig("socketcan", "vcan0", fd=True, data_bitrate=5_000_000))
    packed = get_profile("fd")(Joints.of_trajectory(trajectory), fd, 0.001)
    assert packed.budget(1000.0)["load"] < MAX_LOAD  # 28 joints at 1 kHz fit one FD bus
    virtual = CanSettings(bus=BusConfig("virtual", "x"))
    unbounded = get_profile("dbc")(Joints.of_trajectory(trajectory), virtual, 0.001)
    assert unbounded.budget(1000.0)["load"] > 1  # reported, not refused


def test_the_cli_streams_fd_and_writes_the_fd_dbc(trajectory, tmp_path):
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "dbc", "--fd", "-o", str(tmp_path / "fd.dbc")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    import cantools

    db = cantools.database.load_file(str(tmp_path / "fd.dbc"))
    packed = [m for m in db.messages if m.name.startswith("JOINTS_CMD_")]
    assert len(packed) == 3 and all(m.is_fd and m.length == 64 for m in packed)
