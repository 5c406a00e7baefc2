"""A study's results as tables: the extremes of each metric, and Parquet for large studies.

Both read the study folder's ``results.jsonl`` (the durable record), so they work on a folder
being written, interrupted or finished, and never reload a robot.
"""

from __future__ import annotations

import json
import math
from pathlib import Path


def finished_rows(folder: str | Path) -> list[dict]:
    """The last row of every variant in ``results.jsonl`` (a cut last line is skipped)."""
    rows: dict[str, dict] = {}
    try:
        text = (Path(folder) / "results.jsonl").read_text()
    except (OSError, UnicodeDecodeError):
        return []
    for line in text.splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict) and isinstance(row.get("id"), str):
            rows[row["id"]] = row
    return list(rows.values())


def extremes(rows: list[dict], names: list[str] | None = None) -> list[tuple[str, float, str, float, str]]:
    """Per metric, (name, least value, its variant, greatest value, its variant) over the
    completed rows; a metric no completed row has a finite value of is left out."""
    done = [r for r in rows if r.get("status") == "completed"]
    if names is None:
        names = sorted({k for r in done for k in (r.get("metrics") or {})})
    out = []
    for name in names:
        values = [(v, r["id"]) for r in done for v in [(r.get("metrics") or {}).get(name)]
                  if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)]
        if values:
            (lo, lo_id), (hi, hi_id) = min(values), max(values)
            out.append((name, float(lo), lo_id, float(hi), hi_id))
    return out


def without_value(rows: list[dict], names: list[str]) -> list[tuple[str, int, int]]:
    """Per metric, (name, completed rows without a finite value, completed rows): a ``time_to``
    never crossed, a margin that never applied. Only metrics some row lacks are listed."""
    done = [r for r in rows if r.get("status") == "completed"]
    out = []
    for name in names:
        empty = sum(1 for r in done for v in [(r.get("metrics") or {}).get(name)]
                    if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)))
        if empty:
            out.append((name, empty, len(done)))
    return out


TEXT = ("id", "status", "run", "error")


def _column(values: list, text: bool = False):
    """One Parquet column: float64 when every value is a number or missing, else text."""
    import pyarrow as pa

    if not text and all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in values):
        return pa.array([math.nan if v is None else float(v) for v in values], type=pa.float64())
    return pa.array([None if v is None else (v if isinstance(v, str) else json.dumps(v)) for v in values],
                    type=pa.string())


def write_parquet(folder: str | Path, params: list[str], metrics: list[str]) -> Path | None:
    """``results.parquet`` beside results.csv when pyarrow is installed (``hqpbench[tables]``):
    the same rows and columns, numbers as float64; None without pyarrow."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    rows = sorted(finished_rows(folder), key=lambda r: (r.get("variant", 0), r["id"]))
    columns = {"variant": [r.get("variant") for r in rows], "id": [r["id"] for r in rows],
               "status": [r.get("status") for r in rows]}
    for p in params:
        columns[p] = [(r.get("params") or {}).get(p) for r in rows]
    for m in metrics:
        columns[m] = [(r.get("metrics") or {}).get(m) for r in rows]
    for key in ("steps", "seconds", "run", "error"):
        columns[key] = [r.get(key) for r in rows]
    columns["error"] = [(e or "").splitlines()[0] if e else "" for e in columns["error"]]
    columns["run"] = [r or "" for r in columns["run"]]
    table = pa.table({k: _column(v, k in TEXT) for k, v in columns.items()})
    path = Path(folder) / "results.parquet"
    tmp = path.with_suffix(".parquet.tmp")
    pq.write_table(table, tmp)
    tmp.replace(path)
    return path


def docs_file(folder: str | Path) -> dict:
    """What the docs keep of a finished sweep: its command, when and where it ran (from its
    manifest) and its finished rows (``docs/data/*.json``; ``bench.table.grid_report`` draws them)."""
    manifest = json.loads((Path(folder) / "manifest.json").read_text())
    keep = ("kind", "name", "command", "started", "ended", "status", "platform", "python", "hqpbench_version", "git",
            "engine", "counts")
    study = {k: manifest.get(k) for k in keep}
    if study["command"]:  # the program as a user types it, not the path it ran from
        study["command"] = [Path(study["command"][0]).name, *study["command"][1:]]
    if study["kind"] == "tune":  # what a trial is scored by, from the folder's copy of the file
        import yaml

        spec = yaml.safe_load((Path(folder) / "tune.yaml").read_text()) or {}
        study["objectives"], study["constraints"] = spec.get("objectives", []), spec.get("constraints", [])
    return {"sweep": study, "rows": finished_rows(folder)}
