"""Append-only JSON-lines logs (a sweep's results, a benchmark's rows): what a kill leaves."""

from __future__ import annotations

import json
from pathlib import Path


def drop_cut_line(path: str | Path) -> None:
    """A kill mid-write leaves a last line without its newline: drop it, so that the next
    record starts on a line of its own (that record is written again)."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        return
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)


def read_records(path: str | Path) -> list[dict]:
    """Every whole record of the log, in order (a cut or foreign line is skipped)."""
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        return []
    out = []
    for line in text.splitlines():
        try:
            record = json.loads(line)
        except ValueError:
            continue
        if isinstance(record, dict):
            out.append(record)
    return out
