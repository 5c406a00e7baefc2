"""One benchmark run: the sets and solvers chosen, the runner, the scores, the report."""

from __future__ import annotations

import logging
from pathlib import Path

from ..exceptions import InputFileError
from . import entrants, report, runner, scoring
from .problem import load_problem, read_index, save_set, set_names

log = logging.getLogger(__name__)
DEFAULT_SETS = ("closed_form", "adversarial", "robots", "scale")


def choose_solvers(names: list[str] | None) -> list[str]:
    known = entrants.registry()
    if not names:
        return [n for n in entrants.DEFAULT if n in known]
    unknown = [n for n in names if n not in known]
    if unknown:
        raise InputFileError("--solvers", None, f"unknown solver {', '.join(unknown)}; entered here: "
                             f"{', '.join(known)}")
    return list(names)


def run_benchmark(sets: list[str], solvers: list[str] | None, out_dir: str | Path, tier: str = "default",
                  time_limit: float = 10.0, record: str | None = None, command: str = "", progress=None) -> dict:
    """Run, score and write the report; rows already in ``out_dir/results.jsonl`` are kept."""
    from ..bench.machine import machine

    if tier not in scoring.TIERS:
        raise InputFileError("--tier", None, f"{tier!r}; valid: {', '.join(scoring.TIERS)}")
    folder = Path(out_dir)
    chosen = choose_solvers(solvers)
    indexes = [read_index(s) for s in sets]
    taken = None
    if record is not None:
        from .sets import VERSION, recorded

        problems = recorded(record)
        # what could not be certified, and why: which candidate failed which condition, by how much
        taken = {"folder": str(record), "problems": len(problems),
                 "certified": sum(p.certificate != "none" for p in problems),
                 "uncertified": [{"problem": p.name, "candidates": p.facts.get("candidates", {})}
                                 for p in problems if p.certificate == "none"]}
        indexes.append(read_index(save_set(folder / "recorded", "recorded", problems, VERSION,
                                           f"hqpbench benchmark --record {record}")))
    names = [i["set"] for i in indexes]
    if len(set(names)) != len(names):
        raise InputFileError("--set", None, f"a set is named twice: {', '.join(names)}")
    # every problem read (and refused, in one line) here, before any worker reads it
    problems = {(i["set"], e["name"]): load_problem(i["folder"], e) for i in indexes for e in i["problems"]}
    rows = runner.run(indexes, chosen, folder, time_limit, progress, problems)
    rows = [r for r in rows if (r["set"], r["problem"]) in problems and r["solver"] in chosen]
    summary = scoring.summarize(rows, problems, tier, time_limit)
    settings = {"command": command, "sets": {i["set"]: i.get("version") for i in indexes}, "tier": tier,
                "time_limit": time_limit, "solvers": chosen}
    files = report.write(folder, summary, rows, problems, settings, machine())
    out = {"summary": summary, "files": {k: str(v) for k, v in files.items()}, "rows": len(rows),
           "settings": settings}
    if taken is not None:
        out["recorded"] = taken
    return out


__all__ = ["run_benchmark", "set_names", "DEFAULT_SETS"]
