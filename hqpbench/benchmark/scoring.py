"""Scores of a benchmark run, computed from its rows and the problems' references alone.

- A solver's level values are the task costs ``||A_k x - b_k||^2 + ||max(0, C_k x - d_k)||^2``
  at its final point (each is the level's optimal value anywhere in the optimal sets below).
- Value error: the largest over levels of |v_k - v_k*| / max(1, |v_k*|).
- Hard residual: how much more the first level's rows are violated at x than at the
  reference, max(0, r(x) - r(x*)) with r the largest row violation, relative to max(1, |rhs|).
- Success at a tier: solved, value error and hard residual within the tier. Not a success, but
  told apart from "inaccurate": "traded", where the first level off by more than the tier is
  one the solver did better on (it gave up, within the tier, a little of a level above). Only
  certified problems are scored for accuracy; a solver that solves a different problem (a weighted QP, a
  rho = 0 solver on a stack with rho > 0) is scored "different problem" there, not wrong.
- Shifted geometric means, as qpbenchmark computes them: exp(mean(log(v + s))) - s, a failure
  counted at the time limit for runtimes; the table divides each by the best solver's, so the
  best is 1.0. Shifts: 1 ms for runtimes (these problems take milliseconds), 1e-12 for errors.
- Performance profiles (Dolan & More): per solver, the share of problems it solves within a
  factor tau of the best solver on that problem.
"""

from __future__ import annotations

import math

import numpy as np

TIERS = {"low": 1e-3, "default": 1e-6, "high": 1e-9}
TIME_SHIFT = 1e-3  # [s]
ERROR_SHIFT = 1e-12


def level_values(levels, x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    out = []
    for lv in levels:
        r, v = lv.A @ x - lv.b, np.maximum(0.0, lv.C @ x - lv.d)
        out.append(float(r @ r + v @ v))
    return np.array(out)


def hard_violation(level, x) -> float:
    x = np.asarray(x, dtype=float)
    eq = np.abs(level.A @ x - level.b) / np.maximum(1.0, np.abs(level.b))
    ineq = np.maximum(0.0, level.C @ x - level.d) / np.maximum(1.0, np.abs(level.d))
    return float(max(np.max(eq, initial=0.0), np.max(ineq, initial=0.0)))


def different_problem(solves: str, problem) -> bool:
    """Whether an entrant declaring ``solves`` solves another problem than this one."""
    if solves == "hqp":
        return False
    if solves == "rho = 0 only":
        return any(lv.rho != 0.0 for lv in problem.levels)
    return len(problem.levels) > 1  # weighted: one level is the same problem


def errors(row: dict, problem) -> tuple[float | None, float | None]:
    """(value error, hard residual) of a solved row against a certified problem, else Nones."""
    if row.get("x") is None or not problem.certified:
        return None, None
    x = np.asarray(row["x"], dtype=float)
    values = level_values(problem.levels, x)
    err = float(np.max(np.abs(values - problem.values) / np.maximum(1.0, np.abs(problem.values))))
    hard = max(0.0, hard_violation(problem.levels[0], x) - hard_violation(problem.levels[0], problem.x))
    return err, hard


def verdict(row: dict, problem, tol: float) -> str:
    """"success", "traded", "inaccurate", "different problem", "uncertified" or the row's failure."""
    if row["status"] != "solved":
        return row["status"]
    if different_problem(row.get("solves", "hqp"), problem):
        return "different problem"
    if not problem.certified:
        return "uncertified"
    err, hard = errors(row, problem)
    if err <= tol and hard <= tol:
        return "success"
    return "traded" if hard <= tol and traded(row, problem, tol) else "inaccurate"


def traded(row: dict, problem, tol: float) -> bool:
    """Whether the first level whose value is off by more than ``tol`` is one the solver did
    better on than the reference: every level above it within ``tol``, so the solver gave up a
    little priority above (as the reference is optimal there) to gain below. On an ill-conditioned
    stack a change within the tier above moves the values below by orders more."""
    values = level_values(problem.levels, row["x"])
    for v, ref in zip(values, problem.values):
        if abs(v - ref) > tol * max(1.0, abs(ref)):
            return bool(v < ref)
    return False


def shifted_geometric_mean(values, shift: float) -> float:
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return math.nan
    mean = float(np.exp(np.mean(np.log(values + shift))) - shift)
    return 0.0 if abs(mean) < 1e-9 * shift else mean  # all zeros: round-off of exp(log(shift)), not a value


def performance_profile(times: dict[str, list[float]], taus) -> dict[str, list[float]]:
    """``times``: per solver, one time per problem (math.inf for a failure), the same problems
    in the same order. Returns, per solver, the share of problems with t / min_s t <= tau."""
    matrix = np.array(list(times.values()), dtype=float)
    best = np.min(matrix, axis=0)
    keep = np.isfinite(best)
    ratios = matrix[:, keep] / best[keep]
    count = max(1, matrix.shape[1])
    return {name: [float(np.sum(r <= tau)) / count for tau in taus] for name, r in zip(times, ratios)}


def summarize(rows: list[dict], problems: dict, tier: str, time_limit: float) -> list[dict]:
    """One line per (set, solver, mode): counts of each verdict, success rates at every tier,
    shifted geometric means (runtime, value error, hard residual), normalised by the best."""
    groups: dict[tuple, list] = {}
    for row in rows:
        groups.setdefault((row["set"], row["mode"], row["solver"]), []).append(row)
    out = []
    for (set_name, mode, solver), group in sorted(groups.items()):
        line = {"set": set_name, "mode": mode, "solver": solver, "problems": len(group)}
        scored = [(r, problems[(set_name, r["problem"])]) for r in group]
        for name, tol in TIERS.items():
            verdicts = [verdict(r, p, tol) for r, p in scored]
            # an uncertified problem cannot be judged, whatever the solver answered
            counted = [v for v, (_, p) in zip(verdicts, scored) if p.certified and v != "different problem"]
            line[f"success_{name}"] = (sum(v == "success" for v in counted) / len(counted)) if counted else None
            if name == tier:
                for v in set(verdicts):
                    line[f"n_{v.replace(' ', '_')}"] = verdicts.count(v)
                line["scored"] = len(counted)
                tol_tier = tol
        times = [r["seconds"] if verdict(r, p, tol_tier) in ("success", "uncertified", "different problem")
                 and r["seconds"] is not None else time_limit for r, p in scored]
        errs = [e for r, p in scored for e in [errors(r, p)] if e[0] is not None
                and not different_problem(r.get("solves", "hqp"), p)]
        line["sgm_time"] = shifted_geometric_mean(times, TIME_SHIFT)
        line["sgm_error"] = shifted_geometric_mean([e for e, _ in errs], ERROR_SHIFT) if errs else None
        line["sgm_hard"] = shifted_geometric_mean([h for _, h in errs], ERROR_SHIFT) if errs else None
        line["median_ms"] = float(np.median([r["seconds"] for r in group if r["seconds"] is not None]) * 1e3) \
            if any(r["seconds"] is not None for r in group) else None
        out.append(line)
    for key in ("sgm_time", "sgm_error", "sgm_hard"):  # relative to the best solver of the set and mode
        for set_name, mode in {(line["set"], line["mode"]) for line in out}:
            same = [line for line in out if (line["set"], line["mode"]) == (set_name, mode)
                    and line[key] is not None and not math.isnan(line[key])]
            best = min((line[key] for line in same), default=None)
            for line in same:
                line[f"{key}_rel"] = line[key] / best if best else (1.0 if line[key] == best else math.inf)
    return out
