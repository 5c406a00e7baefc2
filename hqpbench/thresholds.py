"""The one threshold of "violated" and "active" for inequality rows, shared by the solver's
reports, the run folders and the viewer (numpy only: every layer may import it)."""

from __future__ import annotations

import numpy as np

#: a row c x <= d is violated when c x - d > VIOLATION_TOL max(1, |d|), and active (binding)
#: when c x - d >= -VIOLATION_TOL max(1, |d|): the one threshold of reports, run folders and the
#: viewer. 1e-7 is DAQP's primal tolerance: below it a solver cannot tell a row met from one
#: broken (a warm answer broke a row by 8.5e-8 where the cold one met it).
VIOLATION_TOL = 1e-7


def violated_rows(residual: np.ndarray, bound: np.ndarray, tol: float = VIOLATION_TOL) -> np.ndarray:
    """Mask of the rows with ``residual - bound > tol max(1, |bound|)`` (residual = C x)."""
    return residual - bound > tol * np.maximum(1.0, np.abs(bound))


def active_rows(residual: np.ndarray, bound: np.ndarray, tol: float = VIOLATION_TOL) -> np.ndarray:
    """Mask of the rows with ``residual - bound >= -tol max(1, |bound|)``: met with equality or broken."""
    return residual - bound >= -tol * np.maximum(1.0, np.abs(bound))


#: a hard level (the constraints, or one marked hard) is violated by a step when one of its rows
#: is broken at the command sent by more than this [the row's unit: rad/s, m/s], or by a state
#: when one of its inequality tasks' residual rises this much above its value at the start [m or
#: rad]: the run's summary lists it and ``run --strict`` fails on it
HARD_ROW_TOL = 1e-6
HARD_STATE_TOL = 1e-3

__all__ = ["HARD_ROW_TOL", "HARD_STATE_TOL", "VIOLATION_TOL", "active_rows", "violated_rows"]
