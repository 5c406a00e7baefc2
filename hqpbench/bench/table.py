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
        line = [f"{rv:.3g}"]
        for cv in cols_v:
            value = cells.get((rv, cv))
            line.append("" if value in (None, "") or value != value else format(float(value) * scale, fmt))
        body.append(line)
    return markdown([f"{row_key} \\ {col_key}", *(f"{c:.3g}" for c in cols_v)], body)


def grid_report(doc: dict, row_key: str, col_key: str, metrics: list[tuple[str, float, str]]) -> str:
    """The docs' view of a sweep file (``study.tables.docs_file``): a grid per (metric, scale, unit), and
    the line saying when, where and with what it ran."""
    rows = [{**r.get("params", {}), **r.get("metrics", {})} for r in doc["rows"] if r.get("status") == "completed"]
    parts = []
    for name, scale, unit in metrics:
        values = [float(r[name]) * scale for r in rows if isinstance(r.get(name), (int, float)) and r[name] == r[name]]
        span = f", {min(values):.3g} to {max(values):.3g}" if values else ""
        parts.append(f"{name} [{unit}]{span}:\n\n" + grid_markdown(rows, row_key, col_key, name, scale))
    s = doc["sweep"]
    parts.append(f"Measured {s['started'][:10]} on {s['platform']}, Python {s['python']}, "
                 f"{s['engine']['workers']} workers: `{' '.join(['hqpbench', *s['command'][1:]])}` "
                 f"({len(rows)} variants completed{_wall(s)}).")
    return "\n\n".join(parts)


def _wall(study: dict) -> str:
    """", in N s" from a study's start and end (ISO times), or nothing when either is missing."""
    from datetime import datetime

    try:
        seconds = (datetime.fromisoformat(study["ended"]) - datetime.fromisoformat(study["started"])).total_seconds()
    except (KeyError, TypeError, ValueError):
        return ""
    return f" in {seconds:.0f} s"


#: docs/studies.md's grids of experiments/sweep_scenario2.yaml (docs/data/sweep_scenario2.json)
SCENARIO2_GRID = ("levels[2].tasks[0].epsilon", "levels[2].tasks[0].gain", [("held", 1.0, "s"),
                                                                           ("shaky", 1.0, "rad/s")])

#: docs/can.md's grids of experiments/hil/sweep_hil_lag.yaml (docs/data/sweep_hil_lag.json)
HIL_LAG_GRID = ("can.drive_model.dead_time", "can.drive_model.time_constant", [("feet", 1e3, "mm"),
                                                                             ("margin", 1e3, "mm")])


def _meets(metrics: dict, constraints: list[dict]) -> bool:
    for c in constraints:
        v = metrics.get(c["metric"])
        if not isinstance(v, (int, float)) or v != v:
            return False
        if ("max" in c and v > c["max"]) or ("min" in c and v < c["min"]):
            return False
    return True


def tuning_report(doc: dict, labels: dict[str, str], distance: tuple[str, float]) -> str:
    """The docs' view of a tuning file (``study.tables.docs_file`` of a tune folder): the first
    trial beside the best feasible one, and what the constraints excluded. ``labels`` name the
    metrics and parameters shown; ``distance`` = (metric, K) turns a potential K/2 d^2 into d."""
    import math

    s = doc["sweep"]
    (objective,) = s["objectives"]
    sign = 1.0 if objective.get("direction", "minimize") == "maximize" else -1.0
    goal, constraints = objective["metric"], s["constraints"]
    trials = sorted((r for r in doc["rows"] if r.get("status") == "completed"), key=lambda r: r["trial"])
    feasible = [r for r in trials if _meets(r["metrics"], constraints)]
    best = max(feasible, key=lambda r: (sign * r["metrics"][goal], -r["trial"]))
    first = trials[0]
    name, stiffness = distance

    def away(row) -> float:  # [m]
        return math.sqrt(2.0 * max(row["metrics"][name], 0.0) / stiffness)

    def limit(metric: str) -> str:
        bounds = [f"<= {c['max']:g}" for c in constraints if c["metric"] == metric and "max" in c]
        bounds += [f">= {c['min']:g}" for c in constraints if c["metric"] == metric and "min" in c]
        return f" ({', '.join(bounds)})" if bounds else ""

    rows = []
    for key, label in labels.items():
        if key in first["metrics"]:
            a, b = first["metrics"][key], best["metrics"][key]
            cells = [f"{a:.4g}", f"{b:.4g}"]
            if key == goal:
                cells[1] = f"**{cells[1]}**"
            rows.append([f"{label}{limit(key)}", *cells])
        else:
            rows.append([label, f"{first['params'][key]:.2g}", f"{best['params'][key]:.2g}"])
    table = markdown(["", f"trial {first['trial']} (the experiment's own values)", f"best: trial {best['trial']}"],
                     rows)
    lines = [f"Measured {s['started'][:10]} on {s['platform']}, Python {s['python']}, {s['engine']['workers']} "
             f"workers: `{' '.join(s['command'])}` ({len(trials)} trials{_wall(s)}, {len(feasible)} feasible).",
             "", table, ""]
    gain = sign * (best["metrics"][goal] - first["metrics"][goal])
    lines.append(f"- The best feasible trial improves {goal} by {gain:.3g} over trial {first['trial']}; it ends "
                 f"{1e3 * away(best):.2g} mm from the target (trial {first['trial']}: {1e3 * away(first):.2g} mm).")
    for c in constraints:
        bound = c.get("max", c.get("min"))
        out = [r for r in trials if not _meets(r["metrics"], [c])]
        if not out:
            lines.append(f"- Every trial meets {c['metric']} {limit(c['metric']).strip(' ()')}.")
            continue
        worst = max(out, key=lambda r: abs(r["metrics"][c["metric"]] - bound))
        said = f"- {len(out)} of the {len(trials)} trials miss {c['metric']} {limit(c['metric']).strip(' ()')}"
        if c["metric"] == name:
            said += f" (end more than {1e3 * math.sqrt(2.0 * bound / stiffness):.2g} mm from the target)"
        lines.append(f"{said}; the farthest has {worst['metrics'][c['metric']]:.3g} (trial {worst['trial']}).")
    infeasible = [r for r in trials if r not in feasible]
    if infeasible:
        top = max(infeasible, key=lambda r: (sign * r["metrics"][goal], -r["trial"]))
        lines.append(f"- The best infeasible trial (trial {top['trial']}) reaches {goal} {top['metrics'][goal]:.3g} "
                     f"but ends {1e2 * away(top):.2g} cm from the target.")
    return "\n".join(lines)


#: docs/studies.md's view of experiments/tune_scenario2.yaml (docs/data/tune_scenario2.json);
#: K = 0.02 is the attractor's stiffness in experiments/scenario2.yaml
TUNE_SCENARIO2 = ({"held": "held: the field holds for [s]", "reach": "reach: P_a at 30 s [m^2]",
                   "shaky": "shaky: total variation of qdot [rad/s]",
                   "levels[0].tasks[0].gain": "attractor gain lambda_1 [1/s]", "levels[0].rho": "attractor level rho",
                   "levels[2].tasks[0].gain": "vision-field gain lambda_3 [1/s]",
                   "levels[2].rho": "vision-field level rho",
                   "levels[2].tasks[0].epsilon": "vision-field epsilon [m/s]"},
                  ("reach", 2e-2))
