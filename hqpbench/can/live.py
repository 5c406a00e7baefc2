"""Streaming while a run computes, and an emulator serving in the foreground.

``LiveStream`` is the control loop's step callback (``run_experiment(on_step=...)``): it sends
the actuated joints of q_k+1 and qdot_k through any profile's link, paced at dt / speed. It
knows nothing of the loop but the ``StepInfo`` fields it reads, so any loop (or script) can
drive it. ``serve`` keeps an emulator serving until a duration, a cycle count or an idle time
has passed, or Ctrl-C.
"""

from __future__ import annotations

import time

import numpy as np

from .buses import make_profile
from .profile import Joints
from .session import CanSettings
from .streamer import Pacer


class LiveStream:
    """Sends each step's joint commands as the loop computes it (the loop's ``on_step``); in a
    closed loop, ``feedback`` gives the loop the positions the joints answered instead."""

    def __init__(self, link, pacer: Pacer, first: int, count: int, settings: CanSettings | None = None,
                 names=(), emulator=None):
        self.link, self.pacer, self.cols = link, pacer, slice(first, first + count)
        self.settings = settings or CanSettings()
        self.names = list(names)
        self.emulator = emulator  # the joints' side in this process (--with-joint-sim), closed with the stream
        self.last: np.ndarray | None = None  # the last measured positions, held for a missing answer
        self.missing_run = np.zeros(count, dtype=int)  # consecutive cycles without an answer, per joint
        self.missing = np.zeros(count, dtype=int)  # cycles without an answer, per joint, in all

    @property
    def closed_loop(self) -> bool:
        return self.settings.closed_loop

    @property
    def stats(self):
        return self.link.stats

    @classmethod
    def open(cls, joints: Joints, first_column: int, settings: CanSettings, dt: float,
             with_emulator: bool = False) -> LiveStream:
        """Check the profile's settings and budget and open its link before the run starts, so
        that a refused mapping or a missing interface costs no computation (a CiA 402 link also
        brings every drive to "operation enabled" first). ``first_column``: the first actuated
        q column."""
        profile = make_profile(joints, settings, dt)
        rate = None if settings.speed is None else settings.speed / dt
        if rate is not None:
            profile.budget(rate)  # refused before any bus opens
        emulator = profile.emulator() if with_emulator else None
        try:
            link = profile.open()
        except BaseException:
            if emulator is not None:
                emulator.close()
            raise
        return cls(link, Pacer(None if rate is None else 1.0 / rate), first_column, len(joints.names),
                   profile.settings, joints.names, emulator)

    def __call__(self, info) -> None:
        self.link.send_step(info.step, info.q_next[self.cols], info.qdot[self.cols], self.pacer)

    def feedback(self, info) -> np.ndarray:
        """q_k+1 for the loop: the actuated joints' measured positions answered for this cycle
        (a missing answer holds the joint's last one, ``max_missing`` cycles at most), the
        free-flyer as the controller integrated it (no drive measures it)."""
        from ..exceptions import CanProtocolError

        measured = self.link.measured(info.step, self.settings.answer_timeout)
        commanded = np.asarray(info.q_next[self.cols], dtype=float)
        held = self.last if self.last is not None else commanded  # before any answer: the command
        gone = np.isnan(measured)
        self.missing += gone
        self.missing_run = np.where(gone, self.missing_run + 1, 0)
        worst = int(np.argmax(self.missing_run))
        if self.missing_run[worst] > self.settings.max_missing:
            name = self.names[worst] if self.names else f"joint {worst}"
            late = int(self.late[worst])
            why = f"; {late} of its answers came after their cycle's {self.settings.answer_timeout:g} s wait " \
                  "(late, not lost)" if late else ""
            raise CanProtocolError(f"closed loop: {name} has not answered for {self.missing_run[worst]} cycles "
                                   f"(max_missing {self.settings.max_missing}), at cycle {info.step}{why}")
        measured = np.where(gone, held, measured)
        self.last = measured
        q = np.array(info.q_next, dtype=float)
        q[self.cols] = measured
        return q

    @property
    def late(self) -> np.ndarray:
        """Per joint, the answers that came after their cycle's wait (counted among ``missing``
        when the loop went on without them)."""
        late = getattr(self.link, "late_answers", None)
        return np.zeros(len(self.missing), dtype=int) if late is None else np.asarray(late, dtype=int)

    def close(self) -> None:
        try:
            self.link.close()
        finally:
            if self.emulator is not None:
                self.emulator.close()


def serve(emulator, duration: float | None = None, cycles: int | None = None, idle_timeout: float | None = None,
          poll: float = 0.05):
    """Block while ``emulator`` serves, until ``duration`` [s], ``cycles`` SYNCs, ``idle_timeout``
    [s] without a new cycle (once one came), or Ctrl-C; returns its stats."""
    start = last_change = time.monotonic()
    seen = -1
    try:
        while True:
            time.sleep(poll)
            now = time.monotonic()
            if emulator.stats.cycles != seen:
                seen, last_change = emulator.stats.cycles, now
            if duration is not None and now - start >= duration:
                break
            if cycles is not None and emulator.stats.cycles >= cycles:
                break
            if idle_timeout is not None and seen > 0 and now - last_change >= idle_timeout:
                break
    except KeyboardInterrupt:
        pass
    return emulator.stats
