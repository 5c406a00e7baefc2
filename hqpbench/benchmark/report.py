"""What a benchmark run writes: ``results.csv`` (a row per problem, solver and mode),
``summary.json``, ``REPORT.md`` in the manner of qpbenchmark's (machine, versions, settings,
tables, figures, the worst failures) and one performance-profile figure per set."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from ..bench.table import markdown
from .scoring import ERROR_SHIFT, TIERS, TIME_SHIFT, errors, performance_profile, verdict


def _fmt(value, spec=".3g") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return format(value, spec)


def write_csv(path: Path, rows: list[dict], problems: dict, tol: float) -> None:
    with open(path, "w", newline="") as f:
        out = csv.writer(f)
        out.writerow(["set", "problem", "solver", "mode", "status", "verdict", "seconds", "value_error",
                      "hard_residual", "message"])
        for r in rows:
            p = problems[(r["set"], r["problem"])]
            err, hard = errors(r, p)
            out.writerow([r["set"], r["problem"], r["solver"], r["mode"], r["status"], verdict(r, p, tol),
                          "" if r["seconds"] is None else repr(r["seconds"]), "" if err is None else repr(err),
                          "" if hard is None else repr(hard), r.get("message", "")])


def accuracy_profiles(rows: list[dict], problems: dict, set_name: str, mode: str = "cold"):
    """Per solver, the shifted value error (error + 1e-12) of every certified problem of the set
    (inf when it gave no answer): a performance profile of accuracy."""
    chosen = [r for r in rows if r["set"] == set_name and r["mode"] == mode]
    names = sorted({r["problem"] for r in chosen if problems[(set_name, r["problem"])].certified})
    by = {(r["solver"], r["problem"]): r for r in chosen}
    out = {}
    for s in sorted({r["solver"] for r in chosen}):
        line = []
        for name in names:
            r = by.get((s, name))
            err = errors(r, problems[(set_name, name)])[0] if r is not None else None
            line.append(math.inf if err is None else err + ERROR_SHIFT)
        out[s] = line
    return out


def profiles(rows: list[dict], problems: dict, tol: float, time_limit: float, set_name: str, mode: str = "cold"):
    """Per solver, the time of every problem of the set (inf when not a success), same order."""
    chosen = [r for r in rows if r["set"] == set_name and r["mode"] == mode]
    names = sorted({r["problem"] for r in chosen})
    solvers = sorted({r["solver"] for r in chosen})
    by = {(r["solver"], r["problem"]): r for r in chosen}
    times = {}
    for s in solvers:
        line = []
        for name in names:
            r = by.get((s, name))
            ok = r is not None and verdict(r, problems[(set_name, name)], tol) == "success"
            line.append(r["seconds"] if ok else math.inf)
        times[s] = line
    return times


def write_figure(path: Path, times: dict[str, list[float]], title: str,
                 xlabel: str = "tau: time within a factor tau of the fastest solver") -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not times or not any(math.isfinite(t) for line in times.values() for t in line):
        return None
    taus = np.logspace(0, 4 if "time" in xlabel else 40, 400, base=2.0)  # errors span decades
    prof = performance_profile(times, taus)
    fig, ax = plt.subplots(figsize=(5.0, 3.4))
    for name, share in prof.items():
        ax.step(taus, share, where="post", label=name)
    ax.set_xscale("log", base=2)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("share of problems solved")
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def worst_failures(rows: list[dict], problems: dict, tol: float, keep: int = 4) -> dict[str, dict]:
    """Per solver: how many rows are not within the tier, and the ``keep`` worst: failures of
    different kinds (half of them at most), then the largest value errors."""
    out = {}
    for solver in sorted({r["solver"] for r in rows}):
        bad = []
        for r in rows:
            if r["solver"] != solver:
                continue
            p = problems[(r["set"], r["problem"])]
            v = verdict(r, p, tol)
            if v in ("success", "uncertified", "different problem"):
                continue
            err, _ = errors(r, p)
            bad.append((0 if err is None else 1, -(err or 0.0),
                        {"set": r["set"], "problem": r["problem"], "mode": r["mode"], "verdict": v,
                         "why": r.get("message") or f"value error {_fmt(err)}"}))
        if bad:
            # the failures with different messages first, then the largest value errors
            failures, seen = [], set()
            for b in sorted(bad, key=lambda b: (b[0], b[1])):
                key = b[2]["why"].split(":")[0] + b[2]["verdict"]
                if b[0] == 0 and key not in seen and len(failures) < (keep + 1) // 2:
                    seen.add(key)
                    failures.append(b[2])
            inaccurate = [b[2] for b in sorted(bad, key=lambda b: b[1]) if b[0] == 1][:keep - len(failures)]
            out[solver] = {"count": len(bad), "worst": failures + inaccurate}
    return out


def failure_lines(worst: dict[str, dict]) -> list[str]:
    lines = []
    for solver, entry in worst.items():
        lines.append(f"- {solver}: {entry['count']} not within the tier; worst:")
        lines += [f"  - {w['set']}/{w['problem']} ({w['mode']}): {w['verdict']}: {w['why']}" for w in entry["worst"]]
    return lines


def settings_lines(settings: dict, info: dict) -> list[str]:
    return [f"- Date: {info['date']}", f"- CPU: {info['cpu']}, {info['cores']} cores; {info['os']}",
            f"- Python {info['python']}, hqpbench {info['hqpbench']}; "
            + ", ".join(f"{k} {v}" for k, v in info["packages"].items() if v),
            f"- Command: `{settings['command']}`",
            f"- Sets: {', '.join(f'{k} (version {v})' for k, v in settings['sets'].items())}",
            f"- Tier: {settings['tier']} ({TIERS[settings['tier']]:g}); tiers "
            + ", ".join(f"{k} {v:g}" for k, v in TIERS.items()) + "; errors relative to max(1, |value|)",
            f"- Time limit: {settings['time_limit']:g} s a problem; shifted geometric means with shift "
            f"{TIME_SHIFT * 1e3:g} ms (runtime, a failure counted at the time limit, divided by the best "
            "solver's) and 1e-12 (errors, over the solved problems)"]


def tables(summary: list[dict], settings: dict, figures: dict | None = None, level: str = "##") -> list[str]:
    """A table per set and mode: success at every tier, times, errors, failures."""
    lines: list[str] = []
    for set_name in settings["sets"]:
        for mode in ("cold", "warm"):
            table = [s for s in summary if s["set"] == set_name and s["mode"] == mode]
            if not table:
                continue
            scored = table[0].get("scored")
            lines += [f"{level} {set_name}" + (" (sequences, warm)" if mode == "warm" else ""), "",
                      f"{table[0]['problems']} problems, {scored} scored for accuracy (certified, and the same "
                      "problem for the solver).", ""]
            head = ["solver", *(f"success {k}" for k in TIERS), "time (sgm, rel.)", "median ms",
                    "value error (sgm)", "hard residual (sgm)", "traded", "failed / timeout / crashed"]
            body = [[s["solver"], *(_fmt(None if s[f"success_{k}"] is None else 100 * s[f"success_{k}"], ".0f") + " %"
                                    for k in TIERS),
                     _fmt(s.get("sgm_time_rel")), _fmt(s.get("median_ms")), _fmt(s.get("sgm_error"), ".2g"),
                     _fmt(s.get("sgm_hard"), ".2g"), str(s.get("n_traded", 0)),
                     f"{s.get('n_failed', 0)} / {s.get('n_timeout', 0)} / {s.get('n_crashed', 0)}"]
                    for s in sorted(table, key=lambda s: (-(s[f"success_{settings['tier']}"] or 0), s["sgm_time"]))]
            lines += [markdown(head, body), ""]
            if figures and (set_name, mode) in figures:
                lines += [f"![performance profile]({figures[(set_name, mode)].name})", ""]
            if figures and (set_name, mode, "accuracy") in figures:
                lines += [f"![accuracy profile]({figures[(set_name, mode, 'accuracy')].name})", ""]
    return lines


def report(summary: list[dict], worst: dict, settings: dict, info: dict, figures: dict) -> str:
    lines = ["# HQP benchmark report", "", *settings_lines(settings, info), "", *tables(summary, settings, figures),
             "## Worst failures", "", *failure_lines(worst)]
    return "\n".join(lines) + "\n"


def docs_table(doc: dict) -> str:
    """docs/benchmark.md's view of a run's summary.json: settings, tables, worst failures."""
    return "\n".join([*settings_lines(doc["settings"], doc["machine"]), "",
                      *tables(doc["summary"], doc["settings"], level="###"), "### Worst failures", "",
                      *failure_lines(doc["worst"])])


def write(folder: Path, summary, rows, problems, settings, info) -> dict[str, Path]:
    tol = TIERS[settings["tier"]]
    write_csv(folder / "results.csv", rows, problems, tol)
    figures = {}
    for set_name in settings["sets"]:
        for mode in ("cold", "warm"):
            times = profiles(rows, problems, tol, settings["time_limit"], set_name, mode)
            path = write_figure(folder / f"profile_{set_name}_{mode}.png", times,
                                f"{set_name} ({mode}), tier {settings['tier']}")
            if path is not None:
                figures[(set_name, mode)] = path
            accuracy = accuracy_profiles(rows, problems, set_name, mode)
            path = write_figure(folder / f"accuracy_{set_name}_{mode}.png", accuracy,
                                f"{set_name} ({mode}): value error (+1e-12)", "tau: error within a factor tau of "
                                "the least")
            if path is not None:
                figures[(set_name, mode, "accuracy")] = path
    worst = worst_failures(rows, problems, tol)
    (folder / "summary.json").write_text(json.dumps({"machine": info, "settings": settings, "summary": summary,
                                                     "worst": worst}, indent=1, default=str) + "\n")
    (folder / "REPORT.md").write_text(report(summary, worst, settings, info, figures))
    return {"report": folder / "REPORT.md", "results": folder / "results.csv", "summary": folder / "summary.json"}
