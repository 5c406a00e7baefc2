"""Numbers as text in the tables people read (CSV exports, sweep and tuning tables).

A float is written as the shortest text that reads back to the same double (Python's repr:
0.05, not '%.17g''s 0.050000000000000003), so a CSV stays bit-exact and readable. Times
k dt are rounded to the digits dt itself has (7.14, not 7.140000000000001)."""

from __future__ import annotations

import math

import numpy as np


def exact(value) -> str:
    """The shortest round-trip text of a float ('nan', 'inf', '-inf' as such)."""
    v = float(value)
    if math.isnan(v):
        return "nan"
    return repr(v)


def step_times(count: int, dt: float) -> np.ndarray:
    """k dt for k < count, each rounded to dt's own decimals (plus the digits k adds), so that
    the times print as a person would write them."""
    text = repr(float(dt))
    if "e" in text or "E" in text:  # 1e-05: the decimals the exponent gives
        mantissa, exponent = text.lower().split("e")
        decimals = max(0, len(mantissa.split(".")[1]) if "." in mantissa else 0) - int(exponent)
    else:
        decimals = len(text.split(".")[1]) if "." in text else 0
    t = np.arange(count) * float(dt)
    return np.round(t, min(decimals, 15)) if decimals < 15 else t
