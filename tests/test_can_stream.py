"""Streaming on python-can's virtual bus: recorded logs read back equal, the joint emulator
sees every step once, the statistics are right, and bus problems give one clear error."""

import re
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import can
import numpy as np
import pytest

from hqpbench.can import (
    BusConfig,
    CommandProtocol,
    JointSimulator,
    JointTrajectory,
    Streamer,
    open_bus,
)
from hqpbench.can.dbc_profile import ServingSimulator
from hqpbench.can.session import CanSettings, recorder
from hqpbench.exceptions import CanBusError
from hqpbench.experiment import load_experiment, run_experiment

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "experiments" / "scenario1_prioritized.yaml"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    config = load_experiment(SCENARIO, [("steps", 30)])
    return run_experiment(config, out_dir=tmp_path_factory.mktemp("runs")).path


@pytest.fixture(scope="module")
def trajectory(run_dir):
    return JointTrajectory.from_run(run_dir)


@pytest.fixture()
def channel():
    return f"test-{uuid.uuid4().hex[:8]}"


def _protocol(traj):
    return CommandProtocol.default(traj.joints, traj.lower, traj.upper, traj.velocity_limit)


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf"])
def test_recorded_frames_read_back_equal_what_was_sent(tmp_path, trajectory, suffix):
    channel = "rec-9999999"  # BLF stores channel numbers in 16 bits: a name ending in 9999999 must not matter
    path = tmp_path / f"frames{suffix}"
    protocol = _protocol(trajectory)
    settings = CanSettings(bus=BusConfig("virtual", channel), log=str(path))
    with Streamer(open_bus(settings.bus), protocol, recorders=recorder(settings.log), owns_bus=True) as streamer:
        bus = streamer.bus
        streamer.replay(trajectory, speed=None)
    assert streamer.bus is None
    with pytest.raises(can.CanOperationError, match="closed bus"):  # shut down with the streamer
        bus.send(can.Message(arbitration_id=1, data=b"", is_extended_id=False))
    sent = [f for k in range(trajectory.steps) for f in protocol.encode_step(k, trajectory.positions[k],
                                                                             trajectory.velocities[k])]
    read = [(m.arbitration_id, bytes(m.data)) for m in can.LogReader(str(path))]
    assert read == sent


def test_end_to_end_with_the_joint_emulator(trajectory, channel):
    protocol = _protocol(trajectory)
    with ServingSimulator(JointSimulator(open_bus(BusConfig("virtual", channel)), protocol, reply_every=1)) as sim, \
            Streamer(open_bus(BusConfig("virtual", channel)), protocol, reply_every=1, owns_bus=True) as streamer:
        started = time.perf_counter()
        streamer.replay(trajectory, speed=4.0)  # dt = 10 ms / 4
        elapsed = time.perf_counter() - started
        streamer.wait_for_answers(timeout=5.0)
    assert not any(t.name == "hqpbench-joint-sim" for t in threading.enumerate())  # the emulator stopped
    sent, seen = streamer.stats.summary(), sim.stats.summary()
    n = trajectory.steps
    assert sent["cycles"] == n and sent["frames"] == n * 29
    assert seen["frames"] == n * 29 and seen["cycles"] == n and (seen["first_step"], seen["last_step"]) == (0, n - 1)
    assert seen["missing_steps"] == seen["repeated_steps"] == seen["incomplete_cycles"] == seen["unknown_frames"] == 0
    assert sent["answered_cycles"] == n and sent["missing_replies"] == 0 and sent["repeated_replies"] == 0
    assert sent["latency_ms"] is not None and sent["latency_ms"]["median"] > 0  # every answer was timed
    # paced, not flooded: never ahead of the schedule (a lower bound a loaded machine cannot break;
    # how close to it the stream stays is measured by `hqpbench bench can`)
    assert elapsed >= (n - 1) * trajectory.dt / 4.0 * (1 - 1e-3)
    np.testing.assert_allclose(sim.position, trajectory.positions[-1], atol=0.5e-6 + 1e-12)  # applied the last step


def test_the_emulator_counts_missing_and_repeated_steps(trajectory, channel):
    protocol = _protocol(trajectory)
    sim = JointSimulator(open_bus(BusConfig("virtual", channel)), protocol, reply_every=None)
    try:
        for step in (0, 1, 3, 3, 4):  # step 2 lost, step 3 twice; step 4 without its commands
            frames = protocol.encode_step(step, trajectory.positions[0], trajectory.velocities[0])
            for fid, payload in frames if step != 4 else frames[-1:]:
                sim.handle(can.Message(arbitration_id=fid, data=payload, is_extended_id=False))
    finally:
        sim.bus.shutdown()
    stats = sim.stats.summary()
    assert stats["cycles"] == 5 and stats["missing_steps"] == 1 and stats["repeated_steps"] == 1
    assert stats["incomplete_cycles"] == 1


def test_unknown_interface_and_missing_channel_are_clear():
    with pytest.raises(CanBusError, match=r"unknown CAN interface 'vcan'; python-can knows: .*socketcan.*virtual"):
        open_bus(BusConfig("vcan", "vcan0"))
    if not Path("/sys/class/net/nosuchcan9").exists():
        with pytest.raises(CanBusError, match=r"cannot open CAN interface 'socketcan', channel 'nosuchcan9'.*is "
                                              r"nosuchcan9 up\?"):
            open_bus(BusConfig("socketcan", "nosuchcan9"))


def test_cli_stream_and_bus_errors(run_dir, tmp_path, channel):
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "stream", str(run_dir), "--interface", "virtual",
                          "--channel", channel, "--with-joint-sim", "--speed", "5", "--log", str(tmp_path / "s.log")],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "missing_steps        0" in out.stdout and "cycles               30" in out.stdout
    lines = (tmp_path / "s.log").read_text().splitlines()
    assert len(lines) == 30 * 29
    assert all(line.endswith(" T") for line in lines)  # candump marks frames this side sent T, received R
    assert all(not m.is_rx for m in can.LogReader(str(tmp_path / "s.log")))
    bad = subprocess.run([sys.executable, "-m", "hqpbench.cli", "stream", str(run_dir), "--interface", "socketcan",
                          "--channel", "nosuchcan9"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert bad.returncode == 5 and "Traceback" not in bad.stderr
    assert bad.stderr.startswith("error: cannot open CAN interface 'socketcan', channel 'nosuchcan9'")


def test_live_streaming_during_a_run(tmp_path, channel):
    log = tmp_path / "live.log"
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "run", str(SCENARIO), "-o", str(tmp_path / "runs"),
                          "--set", "steps=20", "--quiet", "--can", "--interface", "virtual", "--channel", channel,
                          "--log", str(log)], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    (run,) = (tmp_path / "runs").iterdir()
    traj = JointTrajectory.from_run(run)
    protocol = _protocol(traj)
    frames = [(m.arbitration_id, bytes(m.data)) for m in can.LogReader(str(log))]
    expected = [f for k in range(traj.steps) for f in protocol.encode_step(k, traj.positions[k], traj.velocities[k])]
    assert frames == expected  # live frames are exactly the run's stored trajectory
    assert "CAN stream" in out.stdout


class _BrokenBus(can.BusABC):
    def __init__(self, fail_after):
        super().__init__(channel="broken")
        self.sent, self.fail_after = 0, fail_after

    def send(self, msg, timeout=None):
        self.sent += 1
        if self.sent > self.fail_after:
            raise can.CanOperationError("bus off")

    def _recv_internal(self, timeout):
        return None, False


def test_a_bus_error_while_streaming_fails_the_run_but_keeps_its_folder(tmp_path, trajectory):
    streamer = Streamer(_BrokenBus(fail_after=29 * 5 + 3), _protocol(trajectory))
    config = load_experiment(SCENARIO, [("steps", 20)])

    def live(info):
        streamer.send_step(info.step, info.q_next[6:], info.qdot[6:])

    try:
        with pytest.raises(CanBusError, match="CAN bus error at step 5: bus off"):
            run_experiment(config, out_dir=tmp_path, on_step=live)
    finally:
        streamer.bus.shutdown()
    (run,) = tmp_path.iterdir()
    import json

    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["status"] == "failed" and "CAN bus error at step 5" in manifest["error"]
    assert manifest["steps_completed"] == 6  # step 5 was computed; its frames could not all be sent


def test_stream_takes_its_bus_from_the_runs_can_section(tmp_path, channel):
    log = tmp_path / "from-config.asc"
    config = load_experiment(SCENARIO, [("steps", 8), ("can", {"interface": "virtual", "channel": channel,
                                                              "log": str(log)})])
    run = run_experiment(config, out_dir=tmp_path / "runs").path
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "stream", str(run), "--fast"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    assert len(list(can.LogReader(str(log)))) == 8 * 29


def test_can_section_mistakes_name_the_key(tmp_path):
    import yaml

    from hqpbench.exceptions import InputFileError

    data = yaml.safe_load(SCENARIO.read_text())
    data["can"] = {"interface": "virtual", "bitrat": 500000}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    from hqpbench.experiment.config import CAN_KEYS

    wanted = (r"bad.yaml: can.bitrat: unknown key; did you mean 'bitrate'\? valid keys: "
              + re.escape(", ".join(sorted(CAN_KEYS))) + "$")
    with pytest.raises(InputFileError, match=wanted):
        load_experiment(path)


class _LaggingJoints:
    """A joint side that answers each SYNC only ``lag`` SYNCs later (then the rest at the end),
    with the real JointSimulator's frames: answers lag by more than the 8-bit counter's 256."""

    def __init__(self, bus, protocol, lag: int):
        self.sim = JointSimulator(bus, protocol, reply_every=None)  # decodes; we answer ourselves
        self.bus, self.protocol, self.lag = bus, protocol, lag
        self.queue: list[tuple[int, int]] = []  # (step, counter) received, not answered yet
        self.answered: list[int] = []

    def _answer(self, step, counter):
        for i in range(len(self.protocol.joints)):
            frame_id, payload = self.protocol.encode_state(i, 0.0, 0.0, counter)
            self.bus.send(can.Message(arbitration_id=frame_id, data=payload, is_extended_id=False))
        self.answered.append(step)

    def serve(self, cycles: int):
        while len(self.queue) + len(self.answered) < cycles:
            msg = self.bus.recv(timeout=5.0)
            assert msg is not None, "the streamer stopped sending"
            if self.protocol.kind(msg.arbitration_id) == "sync":
                self.queue.append(self.protocol.decode_sync(bytes(msg.data)))
                if len(self.queue) > self.lag:
                    self._answer(*self.queue.pop(0))
        for step, counter in self.queue:
            self._answer(step, counter)


def test_answers_lagging_more_than_256_cycles_are_matched_to_their_cycle(trajectory, channel):
    """The counter wraps every 256 cycles; the answers are 300 cycles late. Every cycle is still
    answered exactly once, none is missing or repeated, and the late ones are counted apart:
    each answered after its counter was sent again."""
    protocol = _protocol(trajectory)
    cycles, lag = 700, 300
    joints = _LaggingJoints(open_bus(BusConfig("virtual", channel)), protocol, lag)
    server = threading.Thread(target=joints.serve, args=(cycles,), daemon=True)
    server.start()
    with Streamer(open_bus(BusConfig("virtual", channel)), protocol, reply_every=1, owns_bus=True) as streamer:
        for k in range(cycles):
            row = k % trajectory.steps
            streamer.send_step(k, trajectory.positions[row], trajectory.velocities[row])
            time.sleep(0.0002)  # let the joint side keep its lag of whole cycles
        server.join(timeout=60)
        streamer.wait_for_answers(timeout=5.0)
        joints.bus.shutdown()
    summary = streamer.stats.summary()
    assert joints.answered == list(range(cycles))  # the joint side's own count
    assert summary["answered_cycles"] == cycles == len(streamer.stats.latency)
    assert summary["missing_replies"] == summary["incomplete_replies"] == summary["repeated_replies"] == 0
    # cycle s was answered when the streamer had sent s + lag + 1 cycles (or at the end): late when
    # that is 256 or more newer than s, counted here from the lag, not from the streamer's code
    newest_at_answer = [min(s + lag, cycles - 1) for s in range(cycles)]
    expected_late = sum(n - s >= 256 for s, n in enumerate(newest_at_answer))
    assert abs(summary["late_replies"] - expected_late) <= 2  # the thread may answer a cycle or two early
    assert summary["late_replies"] > 0


def test_both_sides_count_the_same_answered_cycles(run_dir):
    """stream --fast --with-joint-sim, classic and FD: the streamer's answered cycles are the
    emulator's, nothing missing on either side."""
    for fd in ([], ["--fd"]):
        out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "stream", str(run_dir), "--interface", "virtual",
                              "--fast", "--with-joint-sim", *fd], capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        streamer, emulator = out.stdout.split("joint emulator")
        answered = [int(line.split()[1]) for part in (streamer, emulator) for line in part.splitlines()
                    if line.strip().startswith("answered_cycles")]
        assert answered == [30, 30], out.stdout
        assert "missing_replies      0" in streamer and "repeated_replies     0" in streamer
        assert "missing_steps        0" in emulator


def test_an_unpaced_cycles_lateness_is_none_and_the_summary_reads_it():
    """docs/plugins.md's profile appends what Pacer.wait returns; unpaced (stream --fast) that is
    None, which StreamStats.summary could not take (a plugin written as documented crashed)."""
    from hqpbench.can.stats import StreamStats
    from hqpbench.can.streamer import Pacer

    stats = StreamStats()
    unpaced = Pacer(None)
    stats.jitter += [unpaced.wait(k) for k in range(3)]
    assert stats.jitter == [None, None, None] and stats.summary()["jitter_ms"] is None
    paced = Pacer(0.001)
    stats.jitter += [paced.wait(k) for k in range(3)]
    summary = stats.summary()["jitter_ms"]
    assert summary is not None and summary["max"] >= 0.0
