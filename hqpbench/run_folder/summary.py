"""summary.json: what a run achieved, computed from its folder alone (so a crashed run has one too)."""

from __future__ import annotations

import numpy as np

from .derived import gaze_angles, tracking
from .reader import RunFolder


def _stats(values: np.ndarray) -> dict:
    return {"median": float(np.median(values) * 1e3), "p95": float(np.percentile(values, 95) * 1e3)}


def summarize(run: RunFolder, status: str | None = None) -> dict:
    """Final, initial and worst residual of every task; worst margin of every inequality task and
    level; timing medians [ms]; status and steps."""
    tasks, margins, levels, timing = run.tasks, run.margins, run.levels, run.timing
    out = {"status": status or run.status, "steps_completed": run.steps, "duration": run.steps * run.dt}
    if len(tasks):
        out["tasks"] = {name: {"initial": float(tasks[name][0]), "final": float(tasks[name][-1]),
                               "max": float(np.max(tasks[name]))} for name in tasks.header[1:]}
    worst = {}
    for name in margins.header[1:]:
        values = margins[name]
        values = values[~np.isnan(values)]
        worst[name] = float(values.min()) if values.size else None
    for name in (h for h in levels.header if h.startswith("worst_margin:")):
        values = levels[name][~np.isnan(levels[name])]
        worst[f"level {name.split(':', 1)[1]}"] = float(values.min()) if values.size else None
    out["worst_margins"] = worst
    # steps at which a fallback solver answered, per level (the primary solver failed there)
    out["fallbacks"] = {h.split(":", 1)[1]: int(np.sum(levels[h])) for h in levels.header if h.startswith("fallback:")}
    if len(timing):
        out["timing_ms"] = {part: _stats(timing[part]) for part in timing.header[1:]}
    gaze = {}
    for entry in (run.scene.gaze if run.version >= 2 and run.scene is not None else ()):
        angles = gaze_angles(run, entry)
        if angles is not None and len(angles):
            gaze[entry["task"]] = {"initial": float(angles[0]), "final": float(angles[-1]),
                                   "min": float(angles.min())}
    if gaze:  # the angle a person reads beside the residual [m^2] (degrees)
        out["gaze_deg"] = gaze
    error = tracking(run)
    if error is not None:  # a closed loop: how far the joints were from their commands
        out["tracking_error_max"] = {name: float(v) if np.isfinite(v) else None
                                     for name, v in zip(error.names, error.peak())}
    return out
