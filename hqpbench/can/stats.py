"""What the sending side of every profile measures: one record, one summary.

The dbc and fd streamers and the CiA 402 master fill the same fields, so that ``stream``,
``run --can`` and ``bench can`` print and compare one table whatever the profile.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class StreamStats:
    cycles: int = 0
    frames: int = 0
    jitter: list[float] = field(default_factory=list)  # [s] send start - deadline, per cycle
    busy: list[float] = field(default_factory=list)  # [s] encoding and sending a cycle's frames (no pacing)
    latency: list[float] = field(default_factory=list)  # [s] SYNC sent -> last state reply
    replies: dict[int, int] = field(default_factory=dict)  # step -> answers received (state frames, TPDOs)
    expected_replies: int = 0  # per answered cycle, 0 when nobody answers
    reply_every: int = 1  # the joint side answers the steps that are multiples of this
    late: int = 0  # cycles answered only after their 8-bit counter was sent again (lag >= 256 cycles)
    unmatched: int = 0  # state frames no outstanding cycle expects (a repeated or stray answer)

    def summary(self) -> dict:
        # an unpaced cycle (stream --fast) has no lateness: Pacer.wait returned None for it
        jitter = np.abs(np.array([j for j in self.jitter if j is not None], dtype=float)) * 1e3
        latency = np.array(self.latency) * 1e3
        expected = range(0, self.cycles, self.reply_every) if self.expected_replies else []
        complete = [s for s, n in self.replies.items() if n >= self.expected_replies]
        missing = [s for s in expected if s not in self.replies]
        incomplete = [s for s, n in self.replies.items() if n < self.expected_replies]

        def stats(values):
            if not len(values):
                return None
            return {"median": float(np.median(values)), "p99": float(np.percentile(values, 99)),
                    "max": float(np.max(values))}

        return {"cycles": self.cycles, "frames": self.frames, "jitter_ms": stats(jitter),
                "busy_ms": stats(np.array(self.busy) * 1e3),
                "latency_ms": stats(latency), "answered_cycles": len(complete), "reply_every": self.reply_every,
                "missing_replies": len(missing), "incomplete_replies": len(incomplete),
                "late_replies": self.late, "repeated_replies": self.unmatched}
