"""Streaming while a run computes, and an emulator serving in the foreground.

``LiveStream`` is the control loop's step callback (``run_experiment(on_step=...)``): it sends
the actuated joints of q_k+1 and qdot_k through any profile's link, paced at dt / speed. It
knows nothing of the loop but the ``StepInfo`` fields it reads, so any loop (or script) can
drive it. ``serve`` keeps an emulator serving until a duration, a cycle count or an idle time
has passed, or Ctrl-C.
"""

from __future__ import annotations

import time

from .profile import Joints
from .profiles import get_profile
from .session import CanSettings
from .streamer import Pacer


class LiveStream:
    """Sends each step's joint commands as the loop computes it (the loop's ``on_step``)."""

    def __init__(self, link, pacer: Pacer, first: int, count: int):
        self.link, self.pacer, self.cols = link, pacer, slice(first, first + count)

    @property
    def stats(self):
        return self.link.stats

    @classmethod
    def open(cls, joints: Joints, first_column: int, settings: CanSettings, dt: float) -> LiveStream:
        """Check the profile's settings and budget and open its link before the run starts, so
        that a refused mapping or a missing interface costs no computation (a CiA 402 link also
        brings every drive to "operation enabled" first). ``first_column``: the first actuated
        q column."""
        profile = get_profile(settings.profile)(joints, settings, dt)
        rate = None if settings.speed is None else settings.speed / dt
        return cls(profile.open(rate), Pacer(None if rate is None else 1.0 / rate), first_column, len(joints.names))

    def __call__(self, info) -> None:
        self.link.send_step(info.step, info.q_next[self.cols], info.qdot[self.cols], self.pacer)

    def close(self) -> None:
        self.link.close()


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
