"""One renderer for every table a benchmark prints: columns aligned on their values, the unit
in the header, numbers right-aligned, text left-aligned."""

from __future__ import annotations

from collections.abc import Sequence


def _cell(value, fmt: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    return format(value, fmt)


def render(headers: Sequence[str], rows: Sequence[Sequence], formats: Sequence[str] | None = None,
           indent: str = "  ") -> str:
    """``headers`` (units in them, e.g. "solve med [ms]"), ``rows`` of values, one format spec a
    column for numbers (default ".4g"). Each column is as wide as its widest cell."""
    formats = list(formats) if formats is not None else [".4g"] * len(headers)
    cells = [[_cell(v, f) for v, f in zip(row, formats)] for row in rows]
    numeric = [all(not isinstance(row[j], str) for row in rows) if rows else False for j in range(len(headers))]
    widths = [max([len(h)] + [len(r[j]) for r in cells]) for j, h in enumerate(headers)]

    def line(values):
        parts = [v.rjust(w) if numeric[j] else v.ljust(w) for j, (v, w) in enumerate(zip(values, widths))]
        return (indent + "  ".join(parts)).rstrip()

    return "\n".join([line(list(headers))] + [line(r) for r in cells])


def markdown(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A Markdown table of text cells (what the docs show of a benchmark file)."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)
