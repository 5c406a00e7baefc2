"""A joint-side emulator: receives the commands, applies them on each SYNC, answers with the
joint states, and counts what arrived (missing, repeated or incomplete cycles)."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from .drive_model import DriveModel, Drives
from .protocol import CommandProtocol


@dataclass
class JointSimStats:
    frames: int = 0
    cycles: int = 0
    steps: list[int] = field(default_factory=list)
    missing: int = 0  # steps skipped between two SYNCs
    repeated: int = 0  # SYNCs of a step already seen
    incomplete: int = 0  # SYNCs without a command of that counter for every joint
    unknown: int = 0  # frames the DBC does not describe
    answered: int = 0  # SYNCs answered with joint states (the streamer's answered_cycles, when none is lost)
    dropped: int = 0  # answer frames lost on purpose (drop_rate)

    def summary(self) -> dict:
        return {"frames": self.frames, "cycles": self.cycles, "first_step": self.steps[0] if self.steps else None,
                "last_step": self.steps[-1] if self.steps else None, "missing_steps": self.missing,
                "repeated_steps": self.repeated, "incomplete_cycles": self.incomplete,
                "unknown_frames": self.unknown, "answered_cycles": self.answered, "dropped_answers": self.dropped}


class JointSimulator:
    """Joints that take their commands at the SYNC through a drive model (ideal by default:
    the commanded position itself) and report the measured state."""

    def __init__(self, bus, protocol: CommandProtocol, reply_every: int | None = 1, reply_joints: int | None = None,
                 models: list[DriveModel] | None = None, dt: float = 0.01, seed: int = 0, drop_rate: float = 0.0,
                 answer_delay: float = 0.0):
        """``reply_every``: answer the SYNC of every n-th step (None: never); ``reply_joints``:
        with that many joint states, taken in turn (None: all). 28 state frames per cycle at
        1 kHz would saturate one Python process; one joint per cycle reports each joint every
        28 cycles. ``models``: one drive model per joint (``drive_model``), ``dt`` the period
        [s] it is stepped with, ``seed`` its measurement noise's and its losses': each answer
        frame is lost with probability ``drop_rate`` (a bus that loses frames); ``answer_delay``
        [s] sends each cycle's answers that long after its SYNC (a slow joint side)."""
        self.bus, self.protocol, self.reply_every = bus, protocol, reply_every
        self.reply_joints = reply_joints
        self._next_joint = 0
        n = len(protocol.joints)
        self.models, self.dt, self.seed = list(models or [DriveModel()] * n), dt, seed
        self._drives: Drives | None = None  # made at the first SYNC, from its commands
        self.drop_rate = drop_rate
        self.answer_delay = answer_delay
        self._losses = np.random.default_rng(seed + 1)  # its own stream: the noise stays the same
        self.command = np.zeros(n)
        self.command_velocity = np.zeros(n)
        self.position = np.zeros(n)
        self.velocity = np.zeros(n)
        self._pending: dict[int, tuple[float, float, int | None]] = {}
        self.stats = JointSimStats()
        self._last_step: int | None = None

    def handle(self, msg) -> None:
        import can

        self.stats.frames += 1
        kind = self.protocol.kind(msg.arbitration_id)
        if kind == "command":
            for index, pos, vel, counter in self.protocol.decode_frame(msg.arbitration_id, bytes(msg.data)):
                self._pending[index] = (pos, vel, counter)
        elif kind == "sync":
            step, counter = self.protocol.decode_sync(bytes(msg.data))
            self._apply(step, counter)
            if self.reply_every and step % self.reply_every == 0:
                self.stats.answered += 1
                frames = []
                for i in self._answered():
                    if self.drop_rate and self._losses.random() < self.drop_rate:
                        self.stats.dropped += 1
                        continue
                    frame_id, payload = self.protocol.encode_state(i, self.position[i], self.velocity[i], counter)
                    frames.append(can.Message(arbitration_id=frame_id, data=payload, is_extended_id=False))
                if self.answer_delay:
                    timer = threading.Timer(self.answer_delay, self._send_all, (frames,))
                    timer.daemon = True
                    timer.start()
                else:
                    self._send_all(frames)
        elif kind is None:
            self.stats.unknown += 1

    def _send_all(self, frames) -> None:
        for msg in frames:
            try:
                self.bus.send(msg)
            except Exception:  # noqa: BLE001 - a delayed answer may meet the bus already shut: lost
                return

    def _answered(self) -> list[int]:
        n = len(self.protocol.joints)
        if self.reply_joints is None or self.reply_joints >= n:
            return list(range(n))
        first = self._next_joint
        self._next_joint = (first + self.reply_joints) % n
        return [(first + i) % n for i in range(self.reply_joints)]

    def _apply(self, step: int, counter: int) -> None:
        s = self.stats
        if self._last_step is not None:
            if step <= self._last_step:
                s.repeated += 1
            elif step > self._last_step + 1:
                s.missing += step - self._last_step - 1
        complete = len(self._pending) == len(self.protocol.joints) and all(
            c is None or c == counter for _, _, c in self._pending.values())
        if not complete:
            s.incomplete += 1
        for i, (pos, vel, _) in self._pending.items():
            self.command[i], self.command_velocity[i] = pos, vel
        self._pending.clear()
        if self._drives is None:
            self._drives = Drives(self.models, self.command, self.seed)
        self.position[:] = self._drives.step(self.command, self.dt)
        # ideal joints report the commanded velocity, as they always did; a modelled drive its own
        self.velocity[:] = self.command_velocity if self._drives.ideal else self._drives.velocity
        s.cycles += 1
        s.steps.append(step)
        self._last_step = max(step, self._last_step if self._last_step is not None else step)

    def run(self, duration: float | None = None, cycles: int | None = None, idle_timeout: float | None = None,
            stop=None) -> JointSimStats:
        """Serve until ``duration`` [s], ``cycles`` SYNCs, ``idle_timeout`` [s] without frames,
        or ``stop`` (a threading.Event) is set."""
        start = last = time.perf_counter()
        while True:
            now = time.perf_counter()
            if duration is not None and now - start >= duration:
                break
            if cycles is not None and self.stats.cycles >= cycles:
                break
            if stop is not None and stop.is_set():
                break
            if idle_timeout is not None and self.stats.frames and now - last >= idle_timeout:
                break
            msg = self.bus.recv(timeout=0.05)
            if msg is not None:
                last = time.perf_counter()
                self.handle(msg)
        return self.stats
