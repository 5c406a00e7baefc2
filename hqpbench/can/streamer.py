"""Send joint commands on a bus at the control rate, record them, and measure the stream.

Replays pre-encode every frame before the first is sent (a refused command stops the replay
before anything moves); live streaming encodes each step as it comes. Pacing sleeps until
shortly before each deadline and spins the rest, so that the send jitter stays well under a
millisecond on a loaded machine.
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict, deque
from collections.abc import Iterable

import numpy as np

from ..exceptions import CanBusError
from .protocol import CommandProtocol
from .stats import StreamStats
from .trajectory import JointTrajectory

SPIN = 0.0005  # [s] spin instead of sleeping for the last half millisecond


class Pacer:
    """Deadlines start + k * interval: sleep until SPIN before each, then spin; records jitter."""

    def __init__(self, interval: float | None):
        self.interval = interval
        self.start: float | None = None

    def wait(self, k: int) -> float | None:
        """Block until the deadline of cycle k; the lateness [s] (None without pacing)."""
        if self.interval is None:
            return None
        now = time.perf_counter()
        if self.start is None:
            self.start = now
        deadline = self.start + k * self.interval
        remaining = deadline - now
        if remaining > SPIN:
            time.sleep(remaining - SPIN)
        while time.perf_counter() < deadline:
            pass
        return time.perf_counter() - deadline


def replay_steps(link, trajectory, speed: float | None = 1.0, cycles: int | None = None,
                 period: float | None = None):
    """A stored trajectory through any link's ``send_step``, paced at its period (``period`` or
    the run's dt) / ``speed`` (None: unpaced); past its end it starts again, steps numbered on."""
    n = trajectory.steps
    pacer = Pacer(None if speed is None else (period or trajectory.dt) / speed)
    for k in range(n if cycles is None else cycles):
        link.send_step(k, trajectory.positions[k % n], trajectory.velocities[k % n], pacer)
    return link.stats


class Streamer:
    """Streams steps on ``bus``; ``recorders`` are python-can listeners (e.g. can.Logger)."""

    def __init__(self, bus, protocol: CommandProtocol, channel: str | None = None, recorders: Iterable = (),
                 reply_every: int | None = None, reply_joints: int | None = None, owns_bus: bool = False,
                 keep_states: bool = False):
        """``reply_every``: the joint side answers every n-th step with ``reply_joints`` joint
        states (None: all joints); no ``reply_every``: nobody answers, no latency is measured.
        ``owns_bus``: ``close`` also shuts the bus down (``open_streamer`` opens one so).
        ``keep_states``: keep each cycle's answered positions for ``measured`` (closed loop)."""
        import can

        self._can = can
        self.bus, self.protocol, self.channel = bus, protocol, channel
        self.owns_bus = owns_bus
        self.recorders = list(recorders)
        per_cycle = min(reply_joints or len(protocol.joints), len(protocol.joints))
        self.stats = StreamStats(expected_replies=per_cycle if reply_every else 0, reply_every=reply_every or 1)
        # counter -> the cycles sent with it and not yet fully answered, oldest first: (step, send
        # time, joints answered). A state frame carries only the 8-bit counter; the joint side
        # answers in order, so it belongs to the oldest such cycle still lacking that joint,
        # however many times the counter has wrapped since (answers lagging by > 256 cycles)
        self._outstanding: dict[int, deque] = defaultdict(deque)
        self._newest = -1  # the newest step sent
        self._lock = threading.Lock()
        self._answered = threading.Condition(self._lock)
        self.keep_states = keep_states
        self._states: dict[int, np.ndarray] = {}  # step -> the positions its answers carried (nan: none yet)
        self._given_up = -1  # the newest step measured() has returned: an answer to it or older is late
        self.late_answers = np.zeros(len(protocol.joints), dtype=int)  # per joint, answers after their cycle's wait
        self._notifier = can.Notifier(bus, [self._on_reply], timeout=0.1) if reply_every else None

    # -- replies ----------------------------------------------------------------------------
    def _on_reply(self, msg) -> None:
        if self.protocol.kind(msg.arbitration_id) != "state":
            return
        joint, position, _, counter = self.protocol.decode_joint(msg.arbitration_id, bytes(msg.data))
        now = time.perf_counter()
        with self._lock:
            queue = self._outstanding.get(counter)
            entry = next((e for e in queue if joint not in e[2]), None) if queue else None
            if entry is None:
                self.stats.unmatched += 1
                return
            step, sent, joints = entry
            joints.add(joint)
            self.stats.replies[step] = len(joints)
            if self.keep_states:
                if step <= self._given_up:  # the loop went on without it: late, not missing
                    self.late_answers[joint] += 1
                else:
                    self._states.setdefault(step, np.full(len(self.protocol.joints), np.nan))[joint] = position
                    self._answered.notify_all()
            if len(joints) == self.stats.expected_replies:
                self.stats.latency.append(now - sent)
                if self._newest - step >= 256:
                    self.stats.late += 1
                queue.remove(entry)

    # -- sending ----------------------------------------------------------------------------
    def _send(self, frames, step: int) -> None:
        t0 = time.perf_counter()
        can = self._can
        for i, (frame_id, payload) in enumerate(frames):
            fd = self.protocol.fd
            msg = can.Message(arbitration_id=frame_id, data=payload, is_extended_id=False, is_rx=False,
                              timestamp=time.time(), channel=self.channel, is_fd=fd,
                              bitrate_switch=fd)  # is_rx=False: logged as sent (T)
            if i == len(frames) - 1 and self.stats.expected_replies and step % self.stats.reply_every == 0:
                with self._lock:  # the SYNC: from now on the joint side may answer this step
                    self._outstanding[step % 256].append((step, time.perf_counter(), set()))
            if i == len(frames) - 1:
                self._newest = step
            try:
                self.bus.send(msg, timeout=0.1)
            except can.CanError as exc:
                raise CanBusError(f"CAN bus error at step {step}: {exc}") from None
            for recorder in self.recorders:
                recorder.on_message_received(msg)
        self.stats.frames += len(frames)
        self.stats.cycles += 1
        self.stats.busy.append(time.perf_counter() - t0)

    def _send_paced(self, frames, step: int, pacer: Pacer | None) -> None:
        lateness = pacer.wait(step) if pacer is not None else None
        if lateness is not None:
            self.stats.jitter.append(lateness)
        self._send(frames, step)

    def send_step(self, step: int, positions, velocities, pacer: Pacer | None = None) -> None:
        """Encode and send one step (live streaming), at its deadline when a pacer is given."""
        self._send_paced(self.protocol.encode_step(step, positions, velocities), step, pacer)

    def replay(self, trajectory: JointTrajectory, speed: float | None = 1.0, cycles: int | None = None,
               period: float | None = None) -> StreamStats:
        """Send a stored trajectory at its control rate times ``speed`` (None: as fast as possible).

        ``cycles`` may exceed the trajectory's length: it is then sent again from the start, with
        steps numbered on (for long benchmarks). ``period`` overrides the run's dt.
        """
        n = trajectory.steps
        total = n if cycles is None else cycles
        encoded = [self.protocol.encode_step(k, trajectory.positions[k % n], trajectory.velocities[k % n])
                   for k in range(total)]
        pacer = Pacer(None if speed is None else (period or trajectory.dt) / speed)
        for k, frames in enumerate(encoded):
            self._send_paced(frames, k, pacer)
        return self.stats

    def wait_for_answers(self, timeout: float = 2.0) -> None:
        """Wait until every answered cycle is complete, or ``timeout`` [s] passes with no answer
        arriving (a joint side still catching up keeps the wait going)."""
        if not self.stats.expected_replies:
            return
        last, seen = time.perf_counter(), -1
        while time.perf_counter() - last < timeout:
            with self._lock:
                outstanding = sum(len(q) for q in self._outstanding.values())
                received = sum(self.stats.replies.values())
            if not outstanding:
                return
            if received != seen:
                last, seen = time.perf_counter(), received
            time.sleep(0.01)

    def measured(self, step: int, timeout: float) -> np.ndarray:
        """The positions the joints answered for ``step`` [rad], waiting at most ``timeout`` [s]
        for all of them; nan for a joint whose answer has not come (closed loop)."""
        n = len(self.protocol.joints)
        deadline = time.perf_counter() + timeout
        with self._answered:
            while True:
                row = self._states.get(step)
                if row is not None and not np.isnan(row).any():
                    break
                left = deadline - time.perf_counter()
                if left <= 0:
                    break
                self._answered.wait(left)
            row = self._states.pop(step, None)
            self._given_up = max(self._given_up, step)
            for old in [s for s in self._states if s < step]:  # cycles never waited for
                del self._states[old]
        return row if row is not None else np.full(n, np.nan)

    def close(self) -> None:
        if self._notifier is not None:
            self._notifier.stop()
            self._notifier = None
        for recorder in self.recorders:
            recorder.stop()
        self.recorders = []
        if self.owns_bus and self.bus is not None:
            self.bus.shutdown()
            self.bus = None

    def __enter__(self) -> Streamer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
