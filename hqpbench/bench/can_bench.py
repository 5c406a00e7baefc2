"""Stream the 28 joints of Scenario 1 on the virtual bus at 1 kHz to the joint emulator.

Reports frames lost, missing or repeated steps, the send jitter (|send start - deadline|) and
the latency from a SYNC to the last joint-state answer of that step.
"""

from __future__ import annotations

import tempfile
import threading
import uuid
from pathlib import Path

from ..can import BusConfig, JointSimulator, JointTrajectory, Streamer, open_bus
from ..can.session import CanSettings, protocol_for
from ..exceptions import RunFolderError


def _scenario1_trajectory(tmp: str) -> tuple[Path, JointTrajectory]:
    """The newest readable Scenario 1 run in runs/, or a fresh one."""
    for path in sorted(Path("runs").glob("scenario1_prioritized-*"), reverse=True):
        try:
            return path, JointTrajectory.from_run(path)
        except (RunFolderError, OSError, ValueError):
            continue
    from ..experiment import load_experiment, run_experiment
    from ..experiment.shipped import experiment_path

    config = load_experiment(experiment_path("scenario1_prioritized"))
    path = run_experiment(config, out_dir=tmp, backend="direct").path  # only its trajectory is needed
    return path, JointTrajectory.from_run(path)


def run_can_benchmark(run_dir: str | None, rate: float, duration: float, reply_every: int | None,
                      reply_joints: int | None = 1) -> dict:
    with tempfile.TemporaryDirectory(prefix="hqpbench-can-") as tmp:
        path, traj = (Path(run_dir), JointTrajectory.from_run(run_dir)) if run_dir else _scenario1_trajectory(tmp)
    protocol = protocol_for(traj.joints, traj.lower, traj.upper, traj.velocity_limit, CanSettings())
    channel = f"bench-{uuid.uuid4().hex[:8]}"
    tx, rx = open_bus(BusConfig("virtual", channel)), open_bus(BusConfig("virtual", channel))
    sim = JointSimulator(rx, protocol, reply_every=reply_every, reply_joints=reply_joints)
    stop = threading.Event()
    thread = threading.Thread(target=sim.run, kwargs={"stop": stop}, daemon=True)
    cycles = int(round(rate * duration))
    try:
        thread.start()
        streamer = Streamer(tx, protocol, channel=channel, reply_every=reply_every, reply_joints=reply_joints)
        streamer.replay(traj, speed=1.0, cycles=cycles, period=1.0 / rate)
        streamer.wait_for_replies(timeout=5.0)
        for _ in range(100):  # let the emulator drain its queue (5 s at most)
            if sim.stats.frames >= streamer.stats.frames:
                break
            stop.wait(0.05)
        streamer.close()
    finally:
        stop.set()
        thread.join(timeout=5)
        tx.shutdown()
        rx.shutdown()
    sent = streamer.stats.summary()
    received = sim.stats.summary()
    return {"run": str(path), "rate": rate, "reply_joints": reply_joints, "duration": duration,
            "joints": len(traj.joints), "sent": sent,
            "received": received, "lost_frames": sent["frames"] - received["frames"]}


def format_report(result: dict) -> str:
    s, r = result["sent"], result["received"]
    j, lat = s["jitter_ms"], s["latency_ms"]
    lines = [
        f"CAN stream of {result['joints']} joints at {result['rate']:.0f} Hz for {result['duration']:.1f} s on the "
        f"virtual bus ({result['run']})",
        f"  cycles sent {s['cycles']}, frames sent {s['frames']}, received by the emulator {r['frames']}: "
        f"lost {result['lost_frames']}",
        f"  emulator: missing steps {r['missing_steps']}, repeated {r['repeated_steps']}, "
        f"incomplete cycles {r['incomplete_cycles']}",
        f"  send jitter [ms]: median {j['median']:.3f}, p99 {j['p99']:.3f}, max {j['max']:.3f}   (target: p99 < 1 ms)",
    ]
    if lat is not None:
        answered = result["reply_joints"] or result["joints"]
        lines.append(f"  latency SYNC -> {answered} joint state(s) [ms] (every {s['reply_every']} steps): median "
                     f"{lat['median']:.3f}, p99 {lat['p99']:.3f}, max {lat['max']:.3f}; "
                     f"missing answers {s['missing_replies']}")
    return "\n".join(lines)
