"""Several buses: a robot's joints split over CAN buses (one per limb is common).

``can.buses`` lists the buses, each a channel and the joints it carries (fnmatch patterns,
the first matching bus takes a joint; every joint on exactly one bus). Each bus gets a profile
of its own for its joints: its own frames, its own SYNC, its own budget (refused above the
bound like a single bus) and its own statistics. A cycle's frames go out bus after bus from
one thread, before the next cycle starts, or (``threads``) from a thread per bus started
together; ``bench can --buses N`` measures both side by side (docs/can.md). Any profile
works: the composite only splits the joint vector and joins the answers, so a plugin's
profile gets several buses for free.
"""

from __future__ import annotations

import fnmatch
import re
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..exceptions import CanConfigError
from .profile import Joints


@dataclass(frozen=True)
class BusGroup:
    """One bus of ``can.buses``: its channel and the joints it carries (fnmatch patterns)."""

    channel: str
    joints: tuple[str, ...]

    @classmethod
    def parse(cls, text: str) -> BusGroup:
        """``CHANNEL=PATTERN,PATTERN`` (the command line's ``--bus``)."""
        channel, sep, patterns = text.partition("=")
        joints = tuple(p.strip() for p in patterns.split(",") if p.strip())
        if not sep or not channel.strip() or not joints:
            raise CanConfigError(f"--bus {text!r}: give CHANNEL=PATTERN[,PATTERN...], e.g. --bus vcan0='RLEG_*,LLEG_*'")
        return cls(channel.strip(), joints)


def assign(names: list[str], groups, where: str = "can.buses") -> list[list[int]]:
    """The joint indices of each bus: a joint goes to the first bus with a pattern it matches."""
    channels = [g.channel for g in groups]
    twice = sorted({c for c in channels if channels.count(c) > 1})
    if twice:
        raise CanConfigError(f"{where}: channel {twice[0]!r} is listed twice; give each bus its own channel")
    for g in groups:
        for pattern in g.joints:
            if not any(fnmatch.fnmatchcase(n, pattern) for n in names):
                raise CanConfigError(f"{where}: {g.channel}: {pattern!r} matches no joint (joints: "
                                     f"{', '.join(names[:6])}{' ...' if len(names) > 6 else ''})")
    out: list[list[int]] = [[] for _ in groups]
    unplaced = []
    for i, name in enumerate(names):
        bus = next((b for b, g in enumerate(groups) if any(fnmatch.fnmatchcase(name, p) for p in g.joints)), None)
        (unplaced.append(name) if bus is None else out[bus].append(i))
    if unplaced:
        raise CanConfigError(f"{where}: {len(unplaced)} joint(s) on no bus ({', '.join(unplaced[:5])}"
                             f"{' ...' if len(unplaced) > 5 else ''}); add them to a bus, e.g. with the pattern '*'")
    empty = [g.channel for g, idx in zip(groups, out) if not idx]
    if empty:
        raise CanConfigError(f"{where}: bus {empty[0]!r} carries no joint (the buses before it took its joints)")
    return out


def bus_log(path: str | None, channel: str) -> str | None:
    """Each bus records to its own file: ``sent.log`` -> ``sent.vcan0.log``."""
    if path is None:
        return None
    p = Path(path)
    return str(p.with_name(f"{p.stem}.{re.sub(r'[^A-Za-z0-9_-]+', '_', channel)}{p.suffix}"))


def split_groups(names: list[str], count: int, prefix: str = "hqpbench-bus") -> tuple[BusGroup, ...]:
    """``count`` buses of consecutive joints (as even as can be), on channels ``prefix-0`` ...
    (``bench can --buses``)."""
    if not 1 <= count <= len(names):
        raise CanConfigError(f"--buses {count}: give 1 to {len(names)} (one joint a bus at most)")
    cuts = np.array_split(np.arange(len(names)), count)
    return tuple(BusGroup(f"{prefix}-{b}", tuple(names[i] for i in idx)) for b, idx in enumerate(cuts))


class MultiBusProfile:
    """A profile's class on each bus of ``settings.buses``, each for its own joints; the same
    five answers as one profile (``budget``, ``open``, ``emulator``, ``name``, ``settings``)."""

    def __init__(self, cls, joints: Joints, settings, dt: float):
        if settings.fault is not None:
            raise CanConfigError("can.fault with can.buses: a node number does not say which bus; "
                                 "inject the fault on a single bus")
        self.cls, self.joints, self.settings, self.dt = cls, joints, settings, dt
        self.name, self.emulator_name = cls.name, cls.emulator_name
        self.emulator_in_process = cls.emulator_in_process
        self.parts: list[tuple[np.ndarray, object]] = []
        whole = cls(joints, replace(settings, buses=()), dt)  # every joint's settings checked once, here
        for group, idx in zip(settings.buses, assign(list(joints.names), settings.buses)):
            names = {joints.names[i] for i in idx}
            own = replace(whole.settings, bus=replace(settings.bus, channel=group.channel), buses=(),
                          log=bus_log(settings.log, group.channel),
                          drives={j: v for j, v in settings.drives.items() if j in names})
            idx = np.asarray(idx, dtype=int)
            self.parts.append((idx, whole.part(idx, own)))

    @property
    def channels(self) -> list[str]:
        return [p.settings.bus.channel for _, p in self.parts]

    def budget(self, rate: float, check: bool = True) -> dict:
        """Every bus's budget (each refused above the bound on its own) under ``per_bus``,
        the busiest one's figures at the top."""
        loads = [dict(p.budget(rate, check), channel=p.settings.bus.channel) for _, p in self.parts]
        worst = max(loads, key=lambda load: load["load"])
        return {**worst, "per_bus": loads}

    def open(self, rate: float | None = None, threads: bool = False) -> MultiLink:
        """Every bus's link; ``threads``: each bus sends from a thread of its own, all started
        together each cycle (``bench can --buses`` measures both ways)."""
        if rate is not None:
            self.budget(rate)
        links = _all_or_none([profile.open for _, profile in self.parts])
        return MultiLink(links, [idx for idx, _ in self.parts], len(self.joints.names), self.channels, threads)

    def emulator(self, log: bool = False, fault: tuple | None = None) -> MultiEmulator:
        if fault is not None:
            raise CanConfigError("--fault with several buses: a node number does not say which bus")
        emulators = _all_or_none([lambda p=profile: p.emulator(log=log) for _, profile in self.parts])
        return MultiEmulator(emulators, self.channels)


class MultiStats:
    """The buses' statistics: ``summary()`` over all buses (counts added, cycles the fewest any
    bus sent), ``per_bus()`` each bus's own."""

    MIN_KEYS = ("cycles", "answered_cycles", "first_step")
    MAX_KEYS = ("last_step", "reply_every")

    def __init__(self, parts, channels: list[str]):
        self.parts, self.channels = parts, list(channels)

    @property
    def cycles(self) -> int:
        return min(s.cycles for s in self.parts)

    def per_bus(self) -> dict[str, dict]:
        return {c: s.summary() for c, s in zip(self.channels, self.parts)}

    def summary(self) -> dict:
        buses = list(self.per_bus().values())
        out: dict = {"buses": len(buses)}
        for key, first in buses[0].items():
            values = [b[key] for b in buses]
            if key.endswith("_ms"):  # a timing statistic: from the buses' samples, not their summaries
                out[key] = _merged_stats(self.parts, key)
            elif any(v is None for v in values):
                out[key] = first
            elif key in self.MIN_KEYS:
                out[key] = min(values)
            elif key in self.MAX_KEYS:
                out[key] = max(values)
            else:
                out[key] = sum(values)
        return out


def _merged_stats(parts, key: str) -> dict | None:
    """A timing statistic over the buses: a cycle's busy time is every bus's added (they are sent
    one after the other), its jitter the first bus's (the pacer waits there), latency pooled."""
    lists = {"busy_ms": [np.asarray(getattr(p, "busy", []), float) for p in parts],
             "jitter_ms": [np.asarray(getattr(parts[0], "jitter", []), float)],
             "latency_ms": [np.asarray(getattr(p, "latency", []), float) for p in parts]}.get(key)
    if not lists or not all(len(v) for v in lists):
        return None
    if key == "busy_ms":
        n = min(len(v) for v in lists)
        values = sum(v[:n] for v in lists) * 1e3
    else:
        values = np.abs(np.concatenate(lists)) * 1e3 if key == "jitter_ms" else np.concatenate(lists) * 1e3
    return {"median": float(np.median(values)), "p99": float(np.percentile(values, 99)), "max": float(np.max(values))}


class MultiLink:
    """The links of every bus as one: a step's joint vector split over the buses, the answers
    joined back in the joints' order."""

    def __init__(self, links, indices, joints: int, channels: list[str], threads: bool = False):
        self.links, self.indices, self.n = list(links), list(indices), joints
        self.stats = MultiStats([link.stats for link in self.links], channels)
        self._pool = None
        if threads:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(len(self.links), thread_name_prefix="hqpbench-bus")

    def send_step(self, step: int, positions, velocities=None, pacer=None) -> None:
        positions = np.asarray(positions, dtype=float)
        velocities = None if velocities is None else np.asarray(velocities, dtype=float)
        if self._pool is not None:
            self._send_together(step, positions, velocities, pacer)
            return
        for b, (link, idx) in enumerate(zip(self.links, self.indices)):
            # the pacer waits once, before the first bus: the others follow in the same cycle
            link.send_step(step, positions[idx], None if velocities is None else velocities[idx],
                           pacer if b == 0 else None)

    def _send_together(self, step, positions, velocities, pacer) -> None:
        lateness = pacer.wait(step) if pacer is not None else None
        if lateness is not None:  # the first bus's record, as when it waits itself
            self.links[0].stats.jitter.append(lateness)
        jobs = [self._pool.submit(link.send_step, step, positions[idx], None if velocities is None else velocities[idx])
                for link, idx in zip(self.links, self.indices)]
        for job in jobs:
            job.result()  # a bus's error is raised here, in the loop's thread

    def replay(self, trajectory, speed: float | None = 1.0, cycles: int | None = None, period: float | None = None):
        from .streamer import replay_steps

        return replay_steps(self, trajectory, speed, cycles, period)

    def measured(self, step: int, timeout: float) -> np.ndarray:
        """Every bus's answers for cycle ``step``, all within ``timeout`` [s] in all."""
        deadline = time.perf_counter() + timeout
        out = np.full(self.n, np.nan)
        for link, idx in zip(self.links, self.indices):
            out[idx] = link.measured(step, max(0.0, deadline - time.perf_counter()))
        return out

    @property
    def late_answers(self) -> np.ndarray:
        out = np.zeros(self.n, dtype=int)
        for link, idx in zip(self.links, self.indices):
            out[idx] = getattr(link, "late_answers", np.zeros(len(idx), dtype=int))
        return out

    def wait_for_answers(self, timeout: float = 2.0) -> None:
        deadline = time.perf_counter() + timeout
        for link in self.links:
            link.wait_for_answers(max(0.0, deadline - time.perf_counter()))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
        _close_all(self.links)

    def __enter__(self) -> MultiLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class MultiEmulator:
    """Every bus's emulator, serving until closed."""

    def __init__(self, emulators, channels: list[str]):
        self.emulators = list(emulators)
        self.stats = MultiStats([e.stats for e in self.emulators], channels)

    def close(self) -> None:
        _close_all(self.emulators)

    def __enter__(self) -> MultiEmulator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _all_or_none(openers) -> list:
    """Every bus's side opened, or none: those already open are closed when one fails."""
    opened = []
    try:
        for open_one in openers:
            opened.append(open_one())
    except BaseException:
        for item in opened:
            try:
                item.close()
            except BaseException:  # noqa: BLE001 - the first failure is the one to report
                pass
        raise
    return opened


def _close_all(items) -> None:
    first = None
    for item in items:
        try:
            item.close()
        except BaseException as exc:  # noqa: BLE001 - every bus is closed; the first error is raised
            first = first or exc
    if first is not None:
        raise first


def make_profile(joints: Joints, settings, dt: float):
    """The settings' profile for ``joints``: one bus, or one per bus of ``settings.buses``."""
    from .profiles import get_profile

    cls = get_profile(settings.profile)
    return MultiBusProfile(cls, joints, settings, dt) if settings.buses else cls(joints, settings, dt)
