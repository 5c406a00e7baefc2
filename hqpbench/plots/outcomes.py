"""What a run achieved, in the terms the paper states its outcomes: how far each hand ends from
its target, how far the gaze is off (degrees), when it was acquired, when the hand entered the
vision field. Read from the run folder alone (recorded frames and scene.json).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from ..numtext import exact
from ..run_folder import RunFolder
from ..run_folder.derived import gaze_angles

ACQUIRED_DEG = 1.0  # the gaze counts as acquired within this angle


def outcomes(run: RunFolder) -> dict:
    """One row: the run's outcome in the paper's terms."""
    t = run.q.data[:, 0]
    row = {"experiment": run.name, "status": run.status, "duration_s": float(t[-1])}
    scene = run.scene
    names, frames = run.poses("frames") if scene is not None else ([], None)
    for target in scene.targets if scene is not None else ():
        if target["frame"] in names:
            hand = frames[:, names.index(target["frame"]), :3]
            row[f"{target['task']}: final distance [m]"] = float(np.linalg.norm(hand[-1] - target["position"]))
    angles = gaze_angles(run)
    if angles is not None:
        row["gaze: min [deg]"] = float(angles.min())
        row["gaze: final [deg]"] = float(angles[-1])
        within = np.flatnonzero(angles < ACQUIRED_DEG)
        row["gaze: acquired at [s]"] = float(t[within[0]]) if within.size else None
    for field in scene.vision_fields if scene is not None else ():
        residual = run.tasks[field["task"]]
        inside = np.flatnonzero(residual > 1e-6)
        row["vision field: entered at [s]"] = float(t[inside[0]]) if inside.size else None
    pair_names, pairs = run.pairs()
    for i, name in enumerate(pair_names):
        if "HEAD" in name and "upper_bar" in name:
            row["head-bar: min distance [m]"] = float(pairs[:, i, 0].min())
    return row


def outcome_table(paths) -> tuple[list[str], list[dict]]:
    rows = [outcomes(RunFolder.open(p)) for p in paths]
    header = []
    for row in rows:
        header += [k for k in row if k not in header]
    return header, rows


def _cell(value) -> str:
    if value is None:
        return "never"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def write_outcomes(paths, out_dir: Path, name: str = "outcomes") -> list[Path]:
    """``name``.csv (exact numbers) and ``name``.md (a table for people) of the runs' outcomes."""
    header, rows = outcome_table(paths)
    out_dir.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow(["" if row.get(k) is None else (exact(row[k]) if isinstance(row[k], float)
                                                         else row[k]) for k in header])
    csv_path = out_dir / f"{name}.csv"
    csv_path.write_text(buf.getvalue())
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(row.get(k)) if k in row else "" for k in header) + " |" for row in rows]
    md_path = out_dir / f"{name}.md"
    md_path.write_text("\n".join(lines) + "\n")
    return [csv_path, md_path]
