"""Metrics of a variant, computed from its run folder alone (through ``RunFolder``).

A metric is either a reduction of one series column::

    reach:  {series: tasks, column: attractor, reduce: final}
    held:   {series: margins, column: vision field, reduce: time_to, below: -1.0e-4}
    shaky:  {series: qdot, column: all, reduce: total_variation}

or a fact of the run: ``{run: completed | steps | duration | step_ms | solve_ms | fallbacks |
violations | no_interior}`` (``violations``: how many violations of a hard level the run's
summary lists; ``no_interior``: steps at which some level had a set without interior).

Reducers (t the series' time column, x its values): ``initial``, ``final``, ``min``, ``max``,
``mean``; ``integral`` (trapezoidal, x dt summed); ``total_variation`` (sum over steps of
|x_k+1 - x_k|, the Euclidean norm of the row difference for ``column: all``: how much a
command jumps, the stability measure of a tuning); ``time_to`` (the first t with x below /
above a threshold: how long something held; when it never is, no value, unless ``never: end``
asks for the run's end, which an objective of "how long it held" wants);
``time_below`` / ``time_above`` (the time spent there, steps x dt). For ``column: all`` the
other reducers act on the row's Euclidean norm.

The series are those of the run folder: q, qdot, tasks (residuals), margins (inequality
tasks), levels (value:, saturated:, worst_margin:, fallback: columns per level), timing [s];
of a closed-loop run (``loop: closed``) also commanded and measured (the actuated joints) and
tracking, their difference |measured - commanded| per joint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..yamlio import Node, show

SERIES = ("q", "qdot", "tasks", "margins", "levels", "timing", "commanded", "measured", "tracking")
REDUCERS = ("initial", "final", "min", "max", "mean", "integral", "total_variation", "time_to", "time_below",
            "time_above")
THRESHOLD_REDUCERS = ("time_to", "time_below", "time_above")
RUN_FACTS = ("completed", "steps", "duration", "step_ms", "solve_ms", "fallbacks", "violations", "no_interior")
NAME_CHARS = 60


@dataclass(frozen=True)
class Metric:
    name: str
    series: str | None = None  # None: a run fact
    column: str | None = None  # a column name, or "all"
    reduce: str | None = None
    below: float | None = None
    above: float | None = None
    run: str | None = None  # the run fact
    never: str = "empty"  # time_to never crossed: "empty" (no value) or "end" (the run's end)

    def describe(self) -> str:
        if self.run is not None:
            return f"run {self.run}"
        where = "" if self.reduce not in THRESHOLD_REDUCERS else \
            (f" < {self.below:g}" if self.below is not None else f" > {self.above:g}")
        return f"{self.reduce} of {self.series}[{self.column}]{where}"


def metric(name: str, node: Node) -> Metric:
    if not name or len(name) > NAME_CHARS or not all(c.isalnum() or c in "_-." for c in name):
        raise node.error(f"a metric name is 1 to {NAME_CHARS} letters, digits, _ - or .; got {show(name)}")
    if isinstance(node.value, dict) and "run" in node.value:
        node.mapping(("run",))
        return Metric(name, run=node["run"].string(RUN_FACTS))
    node.mapping(("series", "column", "reduce", "below", "above", "never"), required=("series", "column", "reduce"))
    series = node["series"].string(SERIES)
    column = node["column"].string(max_length=200)
    reduce = node["reduce"].string(REDUCERS)
    below = node["below"].number() if node.has("below") else None
    above = node["above"].number() if node.has("above") else None
    if reduce in THRESHOLD_REDUCERS:
        if (below is None) == (above is None):
            raise node.error(f"{reduce} needs exactly one of below or above (a threshold)")
    elif below is not None or above is not None:
        raise node.error(f"below/above apply to {', '.join(THRESHOLD_REDUCERS)} only, not {reduce}")
    never = node["never"].string(("empty", "end")) if node.has("never") else "empty"
    if node.has("never") and reduce != "time_to":
        raise node.error(f"never applies to time_to only, not {reduce}", node.child_key("never"))
    return Metric(name, series, column, reduce, below, above, never=never)


def metrics(node: Node) -> tuple[Metric, ...]:
    entries = node.entries()
    if not entries:
        raise node.error("expected at least one metric, e.g. reach: {series: tasks, column: NAME, reduce: final}")
    return tuple(metric(name, sub) for name, sub in entries)


def check_columns(items: tuple[Metric, ...], columns: dict[str, list[str]], where: Node) -> None:
    """Every metric's column exists in the experiment's series (known before anything runs)."""
    for m in items:
        if m.series is None or m.column == "all":
            continue
        valid = columns.get(m.series, [])
        if m.column not in valid:
            shown = ", ".join(valid[:40]) + (" ..." if len(valid) > 40 else "")
            raise where.error(f"series {m.series} has no column {m.column!r}; valid: {shown or 'none'} (or all)",
                              where.child_key(m.name))


def evaluate(run, items: tuple[Metric, ...]) -> dict[str, float]:
    """The value of every metric on an opened RunFolder (NaN where there is nothing to reduce)."""
    return {m.name: _value(run, m) for m in items}


def _value(run, m: Metric) -> float:
    if m.run is not None:
        return _fact(run, m.run)
    if m.series == "tracking":
        from ..run_folder.derived import tracking

        found = tracking(run)
        if found is None:  # an open-loop run has no tracking error
            return math.nan
        t = found.t
        x = found.error if m.column == "all" else found.error[:, [found.names.index(m.column)]]
    else:
        series = run.series(m.series)
        t = series.data[:, 0] * (1.0 if m.series != "timing" else run.dt)
        x = series.data[:, 1:] if m.column == "all" else series[m.column][:, None]
    end = float(t[-1]) if len(t) else math.nan
    v_all = x[:, 0] if x.shape[1] == 1 else np.linalg.norm(x, axis=1)
    if m.reduce in THRESHOLD_REDUCERS:  # a NaN row (e.g. no margin defined there) is not a hit
        with np.errstate(invalid="ignore"):
            hit = v_all < m.below if m.below is not None else v_all > m.above
        if m.reduce == "time_to":
            first = np.flatnonzero(hit)
            if first.size:
                return float(t[first[0]])
            return end if m.never == "end" else math.nan  # never crossed: not the same as crossing at the end
        return float(np.count_nonzero(hit) * run.dt)
    ok = ~np.isnan(x).any(axis=1)
    t, x, v = t[ok], x[ok], v_all[ok]
    if not len(t):
        return math.nan
    if m.reduce == "total_variation":
        return float(np.linalg.norm(np.diff(x, axis=0), axis=1).sum())
    if m.reduce == "integral":
        return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t))) if len(v) > 1 else 0.0
    return float({"initial": v[0], "final": v[-1], "min": v.min(), "max": v.max(), "mean": v.mean()}[m.reduce])


def _fact(run, name: str) -> float:
    if name == "completed":
        return float(run.status == "completed")
    if name == "steps":
        return float(run.steps)
    if name == "duration":
        return float(run.steps * run.dt)
    if name == "fallbacks":
        levels = run.levels
        return float(sum(np.sum(levels[h]) for h in levels.header if h.startswith("fallback:")))
    if name == "violations":  # recomputed from the folder, as summary.json is (not read from it)
        from ..run_folder.summary import hard_levels

        return float(len(hard_levels(run)["violations"]))
    if name == "no_interior":
        levels = run.levels
        flags = [levels[h] for h in levels.header if h.startswith("no_interior:")]
        return float(np.count_nonzero(np.any(flags, axis=0))) if flags and len(levels) else 0.0
    timing = run.timing
    if not len(timing):
        return math.nan
    return float(np.median(timing["total" if name == "step_ms" else "solve"]) * 1e3)
