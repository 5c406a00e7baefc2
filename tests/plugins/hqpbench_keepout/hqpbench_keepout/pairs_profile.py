"""A CAN profile of a user's own: two joints per classic frame, then a SYNC; the joints' side
answers each SYNC with one frame carrying the step. Built only from hqpbench's public pieces
(the profile base, the bus budget, the pacer, the stream statistics)."""

from __future__ import annotations

import struct
import threading
import time

from hqpbench.can import CanProfile, Pacer, StreamStats, open_bus
from hqpbench.can.session import open_recorded
from hqpbench.can.timing import bus_budget

BASE, SYNC, ANSWER = 0x300, 0x0F0, 0x380
PAIR = struct.Struct("<ii")  # two positions [micro-radians]
STEP = struct.Struct("<I")


def frames_of(step: int, positions) -> list[tuple[int, bytes]]:
    micro = [int(round(1e6 * float(q))) for q in positions] + [0]
    pairs = [(BASE + k, PAIR.pack(micro[2 * k], micro[2 * k + 1])) for k in range(len(positions) // 2
                                                                                 + len(positions) % 2)]
    return pairs + [(SYNC, STEP.pack(step))]


class _Side:
    """A bus with a notifier calling ``_on_frame``; both ends close the same way."""

    def __init__(self, bus):
        import can

        self.bus, self._can = bus, can
        self._notifier = can.Notifier(bus, [self._on_frame], timeout=0.1)

    def close(self) -> None:
        self._notifier.stop()
        self.bus.shutdown()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class PairsLink(_Side):
    def __init__(self, bus, joints: int):
        self.stats, self._sent, self._lock = StreamStats(expected_replies=1), {}, threading.Lock()
        super().__init__(bus)

    def _on_frame(self, msg) -> None:
        if msg.arbitration_id != ANSWER:
            return
        step = STEP.unpack(bytes(msg.data))[0]
        with self._lock:
            sent = self._sent.pop(step, None)
        if sent is not None:
            self.stats.replies[step] = 1
            self.stats.latency.append(time.perf_counter() - sent)

    def send_step(self, step: int, positions, velocities=None, pacer=None) -> None:
        lateness = pacer.wait(step) if pacer is not None else None
        if lateness is not None:
            self.stats.jitter.append(lateness)
        t0 = time.perf_counter()
        frames = frames_of(step, positions)
        for frame_id, data in frames:
            if frame_id == SYNC:
                with self._lock:
                    self._sent[step] = time.perf_counter()
            self.bus.send(self._can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
        self.stats.busy.append(time.perf_counter() - t0)
        self.stats.frames += len(frames)
        self.stats.cycles += 1

    def replay(self, trajectory, speed=1.0, cycles=None, period=None):
        pacer = Pacer(None if speed is None else (period or trajectory.dt) / speed)
        for k in range(trajectory.steps if cycles is None else cycles):
            self.send_step(k, trajectory.positions[k % trajectory.steps], None, pacer)
        return self.stats

    def wait_for_answers(self, timeout: float = 2.0) -> None:
        deadline = time.perf_counter() + timeout
        while time.perf_counter() < deadline and len(self.stats.replies) < self.stats.cycles:
            time.sleep(0.01)


class EmulatorStats:
    def __init__(self):
        self.cycles, self.frames = 0, 0

    def summary(self) -> dict:
        return {"cycles": self.cycles, "frames": self.frames}


class PairsEmulator(_Side):
    """Counts the frames, answers every SYNC with its step."""

    def __init__(self, bus):
        self.stats = EmulatorStats()
        super().__init__(bus)

    def _on_frame(self, msg) -> None:
        self.stats.frames += 1
        if msg.arbitration_id == SYNC:
            self.stats.cycles += 1
            self.bus.send(self._can.Message(arbitration_id=ANSWER, data=bytes(msg.data), is_extended_id=False))


class PairsProfile(CanProfile):
    name = "pairs"
    summary = "two joints per classic frame (int32 micro-radians), a SYNC with the step, one answer per SYNC"
    emulator_name = "pairs emulator"

    def _frames(self):
        n = len(self.joints.names)
        return [(8, False)] * (n // 2 + n % 2) + [(4, False), (4, False)]  # pairs, SYNC, the answer

    def budget(self, rate: float, check: bool = True) -> dict:
        return bus_budget(self._frames(), rate, self.settings.bus, check, what=f"pairs: {len(self.joints.names)} "
                          "joints")

    def open(self, rate: float | None = None) -> PairsLink:
        if rate is not None:
            self.budget(rate)
        return PairsLink(open_recorded(self.settings), len(self.joints.names))  # --log records its frames

    def emulator(self, log: bool = False, fault=None) -> PairsEmulator:
        return PairsEmulator(open_recorded(self.settings) if log else open_bus(self.settings.bus))
