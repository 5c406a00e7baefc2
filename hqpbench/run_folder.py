"""The run folder: a documented, self-describing format read by plots, can and users' scripts.

This module is the contract itself and imports nothing of hqpbench: the control loop writes
with it, ``plots`` and ``can`` read with it, without importing the loop.

Layout (format_version 1)::

    RUN/
      manifest.json   versions, git commit and dirty flag, source digest, platform, command, start/end, status
                      (running | completed | failed | interrupted), error, steps completed,
                      the tasks table (level, task, type, kind, rows), the joint names, and
                      actuated_joints: names, first q column, lower/upper/velocity limits
      config.yaml     the resolved experiment (after --set overrides)
      overrides.yaml  the --set overrides, in order
      series.npz      every series below as arrays, plus the column names
      q.csv           t [s], then q per joint (free-flyer first) [m or rad]: steps + 1 rows
                      (a failed run keeps the state it failed at; an interrupted one stops at
                      the last state whose residuals were recorded)
      qdot.csv        t, qdot per joint [m/s or rad/s]; one row per solved step
      tasks.csv       t, residual of every task (||f|| or ||max(0, g)||); steps + 1 rows
      levels.csv      t, optimal value of every level, saturated inequalities per level, total
      timing.csv      step, kinematics, build, solve, total [s] (the only non-deterministic file)
      summary.json    final residuals, worst constraint margins, timing medians, status

Everything but timing.csv and manifest.json is byte-identical for the same experiment file and
hqpbench version. NPZ entries carry a fixed date so that the file is too.
"""

from __future__ import annotations

import io
import json
import re
import zipfile
from datetime import datetime
from pathlib import Path

import numpy as np
import yaml

FORMAT_VERSION = 1
SERIES_FILES = ("q.csv", "qdot.csv", "tasks.csv", "levels.csv")


def new_run_dir(parent: str | Path, name: str) -> Path:
    """A fresh folder ``parent/name-YYYYmmdd-HHMMSS[-k]``; existing folders are never reused."""
    parent = Path(parent)
    parent.mkdir(parents=True, exist_ok=True)
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name) or "run"
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    for k in range(1000):
        path = parent / (f"{safe}-{stamp}" + (f"-{k}" if k else ""))
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
    raise FileExistsError(f"cannot create a new run folder in {parent}")


def write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")
    tmp.replace(path)  # atomic: a reader never sees half a manifest


def write_yaml(path: Path, data) -> None:
    path.write_text(yaml.safe_dump(data, sort_keys=False))


def write_csv(path: Path, header: list[str], columns: np.ndarray) -> None:
    """Columns as repr-exact floats ('%.17g'), so that the CSV equals the NPZ bit for bit."""
    with open(path, "w", newline="") as f:
        f.write(",".join(header) + "\n")
        for row in np.atleast_2d(columns):
            f.write(",".join("nan" if np.isnan(v) else format(v, ".17g") for v in row) + "\n")


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """(header, (rows, columns) array) of a series CSV; a header-only file gives zero rows."""
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if data.size == 0:
        data = np.zeros((0, len(header)))
    return header, data


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Like np.savez, with a fixed entry date so that equal arrays give equal bytes."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as zf:
        for name, array in arrays.items():
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.asanyarray(array), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            zf.writestr(info, buffer.getvalue())
