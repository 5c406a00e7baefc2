"""summary.json: what a run achieved, computed from its folder alone (so a crashed run has one too)."""

from __future__ import annotations

import numpy as np

from ..thresholds import HARD_ROW_TOL, HARD_STATE_TOL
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
    # steps at which the level's set had no interior (its value moved with round-off), and the first
    out["no_interior"] = {h.split(":", 1)[1]: {"steps": int(np.sum(levels[h])),
                                               "first_step": int(np.argmax(levels[h])) if np.any(levels[h]) else None}
                          for h in levels.header if h.startswith("no_interior:")}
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
    out.update(hard_levels(run))
    error = tracking(run)
    if error is not None:  # a closed loop: how far the joints were from their commands
        out["tracking_error_max"] = {name: float(v) if np.isfinite(v) else None
                                     for name, v in zip(error.names, error.peak())}
    return out


def hard_level_names(run: RunFolder) -> list[str]:
    """The constraints level (when the experiment has one) and every level marked ``hard: true``."""
    config = run.config if isinstance(run.config, dict) else {}
    names = ["constraints"] if config.get("constraints") else []
    for i, level in enumerate(config.get("levels") or []):
        if isinstance(level, dict) and level.get("hard") is True:
            names.append(str(level.get("name", f"level {i + 1}")))
    return names


def hard_levels(run: RunFolder) -> dict:
    """Per hard level, the worst break of its rows at the commands sent (``worst_margin``, from
    levels.csv) and the worst rise of its inequality tasks' residuals over their start; the
    largest |qdot| of each joint; and ``violations``, one line each beyond the tolerances."""
    levels, tasks = run.levels, run.tasks
    out: dict = {"hard_levels": {}, "violations": []}
    level_of = {t.task: t.level for t in run.record.tasks if t.kind == "inequality"} if run.version >= 2 else {}
    for name in hard_level_names(run):
        column = f"worst_margin:{name}"
        entry: dict = {}
        if column in levels.header and len(levels):
            margin = np.where(np.isnan(levels[column]), np.inf, levels[column])
            k = int(np.argmin(margin))
            broken = float(max(0.0, -margin[k])) if np.isfinite(margin[k]) else 0.0
            entry["worst_row_violation"] = {"value": broken, "step": k}
            if broken > HARD_ROW_TOL:
                out["violations"].append(f"level {name}: a row broken by {broken:.3g} at the command of step {k}")
        states = {}
        for task in (t for t, level in level_of.items() if level == name and t in tasks.header):
            values = tasks[task]
            if len(values) < 2:
                continue
            k = int(np.argmax(values[1:])) + 1
            rise = float(values[k] - values[0])
            states[task] = {"initial": float(values[0]), "max": float(values[k]), "step": k}
            if rise > HARD_STATE_TOL:
                out["violations"].append(f"level {name}: {task} residual {float(values[k]):.3g} at state {k} "
                                         f"(it started at {float(values[0]):.3g})")
        if states:
            entry["tasks"] = states
        out["hard_levels"][name] = entry
    qdot = run.qdot
    if len(qdot):
        peak = np.abs(qdot.data[:, 1:])
        rows = np.argmax(peak, axis=0)
        out["max_qdot"] = {joint: {"value": float(peak[r, j]), "step": int(r)}
                           for j, (joint, r) in enumerate(zip(qdot.header[1:], rows))}
    return out
