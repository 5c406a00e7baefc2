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


def grid_markdown(rows: list[dict], row_key: str, col_key: str, metric: str, scale: float = 1.0,
                  fmt: str = ".3g") -> str:
    """A 2-parameter sweep's metric as a markdown grid: ``row_key`` down, ``col_key`` across,
    each cell the metric times ``scale`` (blank where a variant has no value)."""
    rows_v = sorted({float(r[row_key]) for r in rows})
    cols_v = sorted({float(r[col_key]) for r in rows})
    cells = {(float(r[row_key]), float(r[col_key])): r.get(metric) for r in rows}
    body = []
    for rv in rows_v:
        line = [f"{rv:g}"]
        for cv in cols_v:
            value = cells.get((rv, cv))
            line.append("" if value in (None, "") or value != value else format(float(value) * scale, fmt))
        body.append(line)
    return markdown([f"{row_key} \\ {col_key}", *(f"{c:g}" for c in cols_v)], body)


def grid_report(doc: dict, row_key: str, col_key: str, metrics: list[tuple[str, float, str]]) -> str:
    """The docs' view of a sweep file (``study.tables.docs_file``): a grid per (metric, scale, unit), and
    the line saying when, where and with what it ran."""
    rows = [{**r.get("params", {}), **r.get("metrics", {})} for r in doc["rows"] if r.get("status") == "completed"]
    parts = []
    for name, scale, unit in metrics:
        parts.append(f"{name} [{unit}]:\n\n" + grid_markdown(rows, row_key, col_key, name, scale))
    s = doc["sweep"]
    parts.append(f"Measured {s['started'][:10]} on {s['platform']}, Python {s['python']}, "
                 f"{s['engine']['workers']} workers: `{' '.join(['hqpbench', *s['command'][1:]])}` "
                 f"({len(rows)} variants completed).")
    return "\n\n".join(parts)


#: docs/can.md's grids of experiments/hil/sweep_hil_lag.yaml (docs/data/sweep_hil_lag.json)
HIL_LAG_GRID = ("can.drive_model.dead_time", "can.drive_model.time_constant", [("feet", 1e3, "mm"),
                                                                             ("margin", 1e3, "mm")])
