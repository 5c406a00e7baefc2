"""Stream the 28 joints of Scenario 1 on the virtual bus at 1 kHz to the joint emulator.

Reports frames lost, missing or repeated steps, the send jitter (|send start - deadline|) and
the latency from a SYNC to the last joint-state answer of that step.
"""

from __future__ import annotations

import tempfile
import time
import uuid
from pathlib import Path

from ..can import BusConfig, CanSettings, Joints, JointTrajectory, get_profile
from ..can.buses import BusGroup, make_profile, split_groups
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


def run_benchmark(run_dir: str | None, rate: float, duration: float, reply_every: int | None = 1,
                  reply_joints: int | None = 1, profile: str = "dbc", buses: int = 1) -> dict:
    """Any profile: its emulator in this process (a thread) or, where the profile asks for it
    (CANopen stacks), in a second process over udp_multicast; ``buses`` > 1 splits the joints
    over that many buses (consecutive joints, as even as can be), each with its own frames,
    SYNC and emulator."""
    def once(threads: bool) -> dict:
        if not get_profile(profile).emulator_in_process:
            return run_process_benchmark(run_dir, rate, duration, profile, buses, threads)
        return run_can_benchmark(run_dir, rate, duration, reply_every, reply_joints, profile, buses, threads)

    result = once(False)
    if buses > 1:  # the same stream again with a thread per bus, measured in the same run
        other = once(True)
        result["threads"] = {k: other[k] for k in ("sent", "received", "headroom", "sustainable",
                                                   "lost_frames" if result["in_process"] else "lost_rpdos")}
    return result


def run_can_benchmark(run_dir: str | None, rate: float, duration: float, reply_every: int | None,
                      reply_joints: int | None = 1, profile: str = "dbc", buses: int = 1,
                      threads: bool = False) -> dict:
    with tempfile.TemporaryDirectory(prefix="hqpbench-can-") as tmp:
        path, traj = (Path(run_dir), JointTrajectory.from_run(run_dir)) if run_dir else _scenario1_trajectory(tmp)
    name = f"bench-{uuid.uuid4().hex[:8]}"
    groups = split_groups(list(traj.joints), buses, name) if buses > 1 else ()
    settings = CanSettings(bus=BusConfig("virtual", name), reply_every=reply_every,
                           reply_joints=reply_joints, profile=profile, buses=groups).check_profile()
    side = make_profile(Joints.of_trajectory(traj), settings, 1.0 / rate)
    load = side.budget(rate, check=False)  # what a real bus of 1 / 5 Mbit/s would carry
    cycles = int(round(rate * duration))
    with side.emulator() as sim, (side.open(threads=True) if threads else side.open()) as streamer:
        streamer.replay(traj, speed=1.0, cycles=cycles, period=1.0 / rate)
        streamer.wait_for_answers(timeout=5.0)
        for _ in range(100):  # let the emulator drain its queue (5 s at most)
            if sim.stats.summary()["frames"] >= streamer.stats.summary()["frames"]:
                break
            time.sleep(0.05)
    sent = streamer.stats.summary()
    received = sim.stats.summary()
    period_ms = 1e3 / rate
    busy = sent["busy_ms"]  # sending a cycle's frames, pacing excluded (the emulator shares the process)
    return {"run": str(path), "profile": profile, "in_process": True, "budget": load, "rate": rate, "buses": buses,
            "reply_joints": reply_joints, "duration": duration,
            "joints": len(traj.joints), "sent": sent, "period_ms": period_ms,
            "headroom": 1.0 - busy["p99"] / period_ms,
            "sustainable": sent["jitter_ms"]["p99"] < 1.0 and busy["p99"] < period_ms,
            "received": received, "lost_frames": sent["frames"] - received["frames"]}


def _buses_text(result: dict) -> str:
    n = result.get("buses", 1)
    return f" split over {n} buses (one thread sends them in turn)" if n > 1 else ""


def _limit_line(result: dict) -> list[str]:
    """When a rate is not kept: what a frame costs this process, against the period."""
    if result["sustainable"]:
        return []
    s = result["sent"]
    per_cycle = s["frames"] / s["cycles"] if s["cycles"] else 0
    if not per_cycle:
        return []
    cost = s["busy_ms"]["median"] / per_cycle * 1e3
    line = (f"  what limits it: sending costs {cost:.0f} us a frame in this process (encoding and python-can's "
            f"send, median), {per_cycle:.0f} frames a cycle need {s['busy_ms']['median']:.2f} ms of a "
            f"{result['period_ms']:.3f} ms period")
    if s["busy_ms"]["median"] < result["period_ms"]:
        line += f"; the median cycle fits, the slow ones do not (p99 {s['busy_ms']['p99']:.2f} ms)"
    return [line]


def _threads_line(result: dict) -> list[str]:
    """With several buses: the same stream sent from a thread per bus, beside one thread's."""
    other = result.get("threads")
    if other is None:
        return []
    one, many = result["sent"]["busy_ms"], other["sent"]["busy_ms"]
    return [f"  a thread per bus instead, the same stream measured after it: sending a cycle median "
            f"{many['median']:.3f}, p99 {many['p99']:.3f} ms (one thread: {one['median']:.3f}, {one['p99']:.3f}); "
            f"p99 jitter {other['sent']['jitter_ms']['p99']:.3f} ms; "
            + ("sustainable" if other["sustainable"] else "not sustainable either" if not result["sustainable"]
               else "NOT sustainable")]


def format_report(result: dict) -> str:
    s, r, b = result["sent"], result["received"], result["budget"]
    j, lat = s["jitter_ms"], s["latency_ms"]
    lines = [
        f"CAN stream of {result['joints']} joints at {result['rate']:.0f} Hz for {result['duration']:.1f} s on the "
        f"virtual bus{_buses_text(result)}, profile {result['profile']} ({result['run']})",
        f"  on a real bus{' (the busiest)' if result.get('buses', 1) > 1 else ''}: "
        f"{b['frames_per_cycle']} frames a cycle, {b['bits_nominal']} bits at "
        f"{b['nominal_bitrate'] / 1e6:g} Mbit/s + {b['bits_data']} at {b['data_bitrate'] / 1e6:g} Mbit/s (worst-case "
        f"stuffing): load {100 * b['load']:.0f} % (bound {100 * b['max_load']:.0f} %)",
        f"  cycles sent {s['cycles']}, frames sent {s['frames']}, received by the emulator {r['frames']}: "
        f"lost {result['lost_frames']}",
        f"  emulator: missing steps {r['missing_steps']}, repeated {r['repeated_steps']}, "
        f"incomplete cycles {r['incomplete_cycles']}",
        f"  send jitter [ms]: median {j['median']:.3f}, p99 {j['p99']:.3f}, max {j['max']:.3f}   (target: p99 < 1 ms)",
        f"  sending a cycle [ms] (encode + send, pacing excluded; the emulator shares the process): median "
        f"{s['busy_ms']['median']:.3f}, p99 {s['busy_ms']['p99']:.3f} of a {result['period_ms']:.3f} ms period: "
        f"headroom {100 * result['headroom']:.0f} % at p99",
    ]
    if not result["sustainable"]:
        lines.append(f"  NOT SUSTAINABLE at {result['rate']:.0f} Hz on this machine: a cycle takes "
                     f"{s['busy_ms']['p99']:.3f} ms at p99 (p99 jitter {j['p99']:.3f} ms); the stream falls "
                     "behind. Lower the rate or the frames per cycle")
        lines += _limit_line(result)
    lines += _threads_line(result)
    if lat is not None:
        answered = result["reply_joints"] or result["joints"]
        lines.append(f"  latency SYNC -> {answered} joint state(s) [ms] (every {s['reply_every']} steps): median "
                     f"{lat['median']:.3f}, p99 {lat['p99']:.3f}, max {lat['max']:.3f}; "
                     f"missing answers {s['missing_replies']}")
    return "\n".join(lines)


def run_process_benchmark(run_dir: str | None, rate: float, duration: float, profile: str = "cia402",
                          buses: int = 1, threads: bool = False) -> dict:
    """The profile's emulator (28 CiA 402 drives) in a second process (python-can's udp_multicast
    bus joins the two processes without kernel CAN), the master here streaming at ``rate``."""
    import signal
    import subprocess
    import sys

    from can.interfaces.udp_multicast import UdpMulticastBus

    from ..exceptions import DriveError

    with tempfile.TemporaryDirectory(prefix="hqpbench-can-") as tmp:
        path, traj = (Path(run_dir), JointTrajectory.from_run(run_dir)) if run_dir else _scenario1_trajectory(tmp)
        period = 1.0 / rate
        cycles = int(round(rate * duration))
        bus = BusConfig("udp_multicast", UdpMulticastBus.DEFAULT_GROUP_IPv4)
        groups = ()
        if buses > 1:  # a port a bus (open_bus: GROUP:PORT), as Linux shares a port's groups
            groups = tuple(BusGroup(f"{bus.channel}:{43113 + b}", g.joints)
                           for b, g in enumerate(split_groups(list(traj.joints), buses)))
        settings = CanSettings(bus=bus, profile=profile, buses=groups)
        side = make_profile(Joints.of_trajectory(traj), settings, period)
        bus_args = [a for g in groups for a in ("--bus", f"{g.channel}={','.join(g.joints)}")]
        drives = subprocess.Popen([sys.executable, "-m", "hqpbench.cli", "joint-sim", "--robot", "hrp2_standin",
                                   "--profile", profile, "--interface", bus.interface, "--channel", bus.channel,
                                   *bus_args,
                                   "--dt", str(period), "--cycles", str(cycles), "--duration", str(duration + 60)],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            ready = drives.stderr.readline()
            if "drive emulator" not in ready:
                raise RuntimeError(f"the drive emulator did not start: {ready}{drives.stderr.read()}")
            stopped = None
            with (side.open(threads=True) if threads else side.open()) as master:
                try:
                    master.replay(traj, speed=1.0, cycles=cycles, period=period)
                    master.wait_for_answers(timeout=5.0)
                except DriveError as exc:  # the supervision did its job: that is the finding
                    stopped = str(exc)
            try:  # it stops by itself after its cycles; a SYNC it missed would keep it waiting
                out, _ = drives.communicate(timeout=0.0 if stopped is not None else 3.0)
            except subprocess.TimeoutExpired:
                drives.send_signal(signal.SIGINT)  # the emulator prints its statistics, then exits
                out, _ = drives.communicate(timeout=120)
        finally:
            if drives.poll() is None:
                drives.kill()
    emulated = _first_table(out)
    sent = master.stats.summary()
    wire = side.budget(rate, check=False)  # what a real 1 Mbit/s bus would carry
    busy = sent["busy_ms"]
    return {"run": str(path), "profile": profile, "in_process": False, "rate": rate, "duration": duration,
            "buses": buses,
            "joints": len(traj.joints),
            "sent": sent, "received": emulated, "period_ms": period * 1e3, "stopped": stopped, "bus": wire,
            "headroom": 1.0 - busy["p99"] / (period * 1e3),
            "lost_rpdos": sent["cycles"] * len(traj.joints) - emulated.get("rpdos", 0) if not stopped else None,
            "sustainable": stopped is None and sent["jitter_ms"]["p99"] < 1.0 and busy["p99"] < period * 1e3}


def _first_table(out: str) -> dict:
    """The emulator's totals: the first table it printed (each bus's own follow it)."""
    table: dict = {}
    for line in out.splitlines():
        if line.startswith("  "):
            key, value = line.split()[0], line.split()[-1]
            table[key] = int(value) if value.lstrip("-").isdigit() else value
        elif table:
            break
    return table


def format_cia402_report(result: dict) -> str:
    s, r = result["sent"], result["received"]
    j, b, lat = s["jitter_ms"], s["busy_ms"], s["latency_ms"]
    lines = [
        f"CiA 402 CSP stream to {result['joints']} drives at {result['rate']:.0f} Hz for {result['duration']:.1f} s; "
        f"the drives emulated in a second process (udp_multicast){_buses_text(result)} ({result['run']})",
        f"  cycles sent {s['cycles']}, frames {s['frames']} (an RPDO per drive and a SYNC); the drives received "
        f"{r.get('rpdos')} RPDOs in {r.get('cycles')} SYNCs: lost {result['lost_rpdos']}, missing at a SYNC "
        f"{r.get('missing_rpdos')}, late SYNCs {r.get('late_syncs')}",
        f"  send jitter [ms]: median {j['median']:.3f}, p99 {j['p99']:.3f}, max {j['max']:.3f}   (target: p99 < 1 ms)",
        f"  sending a cycle [ms]: median {b['median']:.3f}, p99 {b['p99']:.3f} of a {result['period_ms']:.3f} ms "
        f"period: headroom {100 * result['headroom']:.0f} % at p99",
    ]
    if lat is not None:
        lines.append(f"  SYNC -> last drive's TPDO [ms]: median {lat['median']:.3f}, p99 {lat['p99']:.3f}, "
                     f"max {lat['max']:.3f}; cycles answered by every drive {s['answered_cycles']}")
    lines += _threads_line(result)
    if result["stopped"]:
        lines.append(f"  the master stopped the stream after {s['cycles']} cycles: {result['stopped']}")
    w = result["bus"]
    lines.append(f"  on a real {w['nominal_bitrate'] / 1e6:g} Mbit/s bus: {w['bits_nominal']} bits a cycle (worst-case "
                 f"stuffing), load {100 * w['load']:.0f} % at {result['rate']:.0f} Hz; one bus carries these drives "
                 f"up to {w['max_rate']:.0f} Hz within {100 * w['max_load']:.0f} %"
                 + (f"; {result['rate']:.0f} Hz needs {w['buses']} buses" if w["load"] > w["max_load"] else ""))
    if not result["sustainable"]:
        lines.append(f"  NOT SUSTAINABLE at {result['rate']:.0f} Hz on this machine: a cycle takes {b['p99']:.3f} ms "
                     f"at p99 (p99 jitter {j['p99']:.3f} ms)")
        lines += _limit_line(result)
    return "\n".join(lines)


def format_any(result: dict) -> str:
    return format_report(result) if result["in_process"] else format_cia402_report(result)


DOCS_FILES = ("bench_can_dbc.json", "bench_can_fd.json", "bench_can_cia402.json")  # docs/can.md's table


def docs_table(docs: list[dict]) -> str:
    """docs/can.md's table, one row a file ``bench can -o`` wrote."""
    from .machine import describe
    from .table import markdown

    rows = []
    for doc in docs:
        r = doc["result"]
        s = r["sent"]
        lost = r["lost_frames"] if r["in_process"] else r["lost_rpdos"]
        latency = s["latency_ms"]["median"] if s["latency_ms"] else None
        where = "" if r["in_process"] else " (emulator in a second process)"
        rows.append([f"{r['profile']} at {r['rate']:g} Hz{where}",
                     f"{s['frames']:,}", "stopped" if lost is None else str(lost), f"{s['jitter_ms']['p99']:.3f} ms",
                     f"{s['busy_ms']['median']:.3f} / {s['busy_ms']['p99']:.3f} ms (of {r['period_ms']:g} ms)",
                     "" if latency is None else f"{latency:.2f} ms", "yes" if r["sustainable"] else "no"])
    lines = [f"- `{doc['command']}` ({describe(doc['machine'])})" for doc in docs] + [""]
    lines.append(markdown(["profile", "frames sent", "lost", "send jitter p99", "cycle median / p99",
                           "SYNC -> answer median", "sustained"], rows))
    return "\n".join(lines)
