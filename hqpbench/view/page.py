"""``hqpbench view``: one self-contained HTML page of one or several runs, or of a study folder.

The page carries everything: the runs' packed data (``payload``), three.js r159 with its
OrbitControls and uPlot 1.6 (MIT, in ``static/``), and the viewer script. It opens from disk
with no server and no network.
"""

from __future__ import annotations

import csv
import html
import json
import logging
from importlib import resources
from pathlib import Path

from ..exceptions import RunFolderError
from ..run_folder import RunFolder
from .payload import MAX_FRAMES, run_payload

log = logging.getLogger(__name__)
STUDY_TABLES = ("results.csv", "trials.csv")  # a sweep's, a tuning study's
STUDY_FRAMES = 600  # states kept per run of a study page: many runs share one file
MAX_STUDY_RUNS = 200  # runs embedded in a study page; the table lists every row


def _static(name: str) -> str:
    return resources.files(__package__).joinpath("static", name).read_text(encoding="utf-8")


def _script(text: str) -> str:
    return text.replace("</script", "<\\/script")  # the only sequence that would end the element early


def _render(title: str, data: dict, note: str = "", study_html: str = "") -> str:
    return _static("template.html") % {
        "title": html.escape(title), "note": html.escape(note), "study": study_html,
        "viewer_style": ' style="display:none"' if data.get("study") else "",
        "uplot_css": _static("uPlot.min.css"), "viewer_css": _static("viewer.css"),
        "data": _script(json.dumps(data, separators=(",", ":"), allow_nan=False)),
        "three": _script(_static("three.min.js")), "orbit": _script(_static("OrbitControls.js")),
        "uplot": _script(_static("uPlot.iife.min.js")), "viewer": _script(_static("viewer.js")),
    }


def is_study(path: Path) -> bool:
    return any((path / name).is_file() for name in STUDY_TABLES) and (path / "runs").is_dir()


def _labels(runs: list[RunFolder]) -> list[str]:
    """Run names as the page shows them: the experiment's name, made unique if needed."""
    names = [run.name for run in runs]
    return [f"{n} [{run.name}]" if names.count(n) > 1 else n for n, run in zip(names, runs)]


def write_view(paths, out: str | Path | None = None, max_frames: int = MAX_FRAMES) -> Path:
    """The page of one or several runs (played side by side in sync), or of one study folder."""
    paths = [Path(p) for p in paths]
    if len(paths) == 1 and is_study(paths[0]):
        return write_study_view(paths[0], out)
    runs = [RunFolder.open(p) for p in paths]
    out = Path(out) if out is not None else paths[0] / "view.html"
    data = {"runs": [run_payload(run, label, max_frames) for run, label in zip(runs, _labels(runs))]}
    note = " | ".join(f"{r['name']}: {r['status']}, {r['steps']} steps" + (", thinned" if r["thinned"] else "")
                      for r in data["runs"])
    title = "hqpbench: " + " vs ".join(r["name"] for r in data["runs"])
    _write(out, _render(title, data, note))
    return out


def _read_table(path: Path) -> tuple[list[str], list[dict]]:
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise RunFolderError(f"{path}: cannot read the study table ({exc})") from None
    if not rows:
        raise RunFolderError(f"{path}: empty study table")
    header = rows[0]
    return header, [dict(zip(header, r)) for r in rows[1:]]


def write_study_view(path: Path, out: str | Path | None = None, max_frames: int = STUDY_FRAMES) -> Path:
    """A sweep's or tuning study's table; each row with a readable run opens it in the viewer."""
    table = next(path / n for n in STUDY_TABLES if (path / n).is_file())
    header, rows = _read_table(table)
    key = "id" if "id" in header else "number" if "number" in header else header[0]  # sweep, tune
    columns = [c for c in header if c not in ("run", "error", "digest")]
    runs, out_rows, skipped = {}, [], []
    for row in rows:
        rid = row.get(key, "")
        rel = row.get("run") or ""
        if rel and len(runs) < MAX_STUDY_RUNS:
            try:
                run = RunFolder.open(path / rel)
                runs[rid] = run_payload(run, f"{table.stem} {rid}", max_frames)
            except RunFolderError as exc:
                skipped.append(f"{rid}: {exc}")
        out_rows.append({"id": rid, "cells": {c: row.get(c, "") for c in columns}})
    for reason in skipped:
        log.warning("study page: row %s", reason)
    data = {"study": {"columns": columns, "rows": out_rows, "runs": runs}, "runs": []}
    note = (f"{len(rows)} rows, {len(runs)} runs embedded; click a row to open its run, shift-click to add it "
            "beside the open ones")
    study_html = '<div id="study"><table id="study-table"></table></div>'
    out = Path(out) if out is not None else path / "view.html"
    _write(out, _render(f"hqpbench: {path.name}", data, note, study_html))
    return out


def _write(out: Path, text: str) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".part")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(out)
    log.info("wrote %s (%.1f MB)", out, out.stat().st_size / 1e6)
