"""Figures of a sweep's metrics against its parameters, drawn from its results table alone.

One parameter: a line per metric against it. Two parameters on a grid: a heatmap per metric.
Otherwise (more parameters, or random / Latin hypercube samples): a scatter matrix, one row
per metric and one column per parameter. Failed variants are drawn as crosses at their
parameters where they have a metric value, and left out otherwise.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from ..plots.style import pyplot

log = logging.getLogger(__name__)
MAX_POINTS = 20_000  # a scatter of more is unreadable and slow: the first ones are drawn


def _numeric(values) -> np.ndarray | None:
    try:
        out = np.array([float(v) for v in values])
    except (TypeError, ValueError):
        return None
    return out


def _table(folder, spec):
    rows = sorted(folder.rows.values(), key=lambda r: r.get("variant", 0))[:MAX_POINTS]
    params = {p.key: [r["params"].get(p.key) for r in rows] for p in spec.parameters}
    metrics = {m.name: np.array([_float(r.get("metrics", {}).get(m.name)) for r in rows]) for m in spec.metrics}
    ok = np.array([r["status"] == "completed" for r in rows], dtype=bool)
    return rows, params, metrics, ok


def _float(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def sweep_figures(folder, spec) -> list[Path]:
    """figures/metrics.png (and .pdf) of a sweep folder; [] when there is nothing to draw."""
    rows, params, metrics, ok = _table(folder, spec)
    if not rows:
        return []
    plt = pyplot()
    out = folder.path / "figures"
    out.mkdir(exist_ok=True)
    keys = list(params)
    log_scale = {p.key: p.log for p in spec.parameters}
    grid = getattr(spec, "sample", None) == "grid"
    if len(keys) == 2 and grid and all(_numeric(params[k]) is not None for k in keys):
        fig = _heatmaps(plt, params, metrics, keys)
    else:
        fig = _scatter(plt, params, metrics, ok, keys, log_scale, lines=len(keys) == 1)
    fig.suptitle(f"{spec.name}: {len(rows)} variants, {int(ok.sum())} completed", fontsize=8, y=1.04)
    paths = [out / "metrics.png", out / "metrics.pdf"]
    for path in paths:
        fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return paths


def _scatter(plt, params, metrics, ok, keys, log_scale, lines: bool):
    names = list(metrics)
    fig, axes = plt.subplots(len(names), len(keys), figsize=(2.4 * len(keys) + 0.6, 1.8 * len(names) + 0.4),
                             squeeze=False, sharex="col")
    for j, key in enumerate(keys):
        x = _numeric(params[key])
        labels = None
        if x is None:  # categorical values: their positions, labelled
            labels = sorted({repr(v) for v in params[key]})
            x = np.array([labels.index(repr(v)) for v in params[key]], dtype=float)
        order = np.argsort(x, kind="stable")
        for i, name in enumerate(names):
            ax, y = axes[i, j], metrics[name]
            good = ok[order] & np.isfinite(y[order])
            if lines:
                ax.plot(x[order][good], y[order][good], "o-", ms=3)
            else:
                ax.plot(x[order][good], y[order][good], "o", ms=2.5, alpha=0.7)
            bad = ~ok & np.isfinite(y)
            if bad.any():
                ax.plot(x[bad], y[bad], "x", color="C3", ms=4, label="failed")
            if log_scale.get(key) and np.all(x > 0):
                ax.set_xscale("log")
            if labels is not None:
                ax.set_xticks(range(len(labels)), labels, rotation=30)
            if j == 0:
                ax.set_ylabel(name)
            if i == len(names) - 1:
                ax.set_xlabel(key)
    fig.tight_layout()
    return fig


def _heatmaps(plt, params, metrics, keys):
    xs, ys = (sorted(set(float(v) for v in params[k])) for k in keys)
    names = list(metrics)
    fig, axes = plt.subplots(1, len(names), figsize=(2.8 * len(names) + 0.4, 2.6), squeeze=False)
    px, py = (np.array([float(v) for v in params[k]]) for k in keys)
    for ax, name in zip(axes[0], names):
        grid = np.full((len(ys), len(xs)), np.nan)
        for a, b, v in zip(px, py, metrics[name]):
            grid[ys.index(b), xs.index(a)] = v
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        if grid.size <= 64:  # small grids: the numbers themselves
            finite = grid[np.isfinite(grid)]
            lo, hi = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
            for (r, c), v in np.ndenumerate(grid):
                if np.isfinite(v):
                    dark = hi > lo and (v - lo) / (hi - lo) > 0.6
                    ax.text(c, r, f"{v:.4g}", ha="center", va="center", fontsize=5.5, color="k" if dark else "w")
        ax.set_xticks(range(len(xs)), [f"{v:.3g}" for v in xs], rotation=45)
        ax.set_yticks(range(len(ys)), [f"{v:.3g}" for v in ys])
        ax.set_xlabel(keys[0])
        ax.set_ylabel(keys[1])
        ax.set_title(name)
        ax.grid(False)
        fig.colorbar(image, ax=ax, shrink=0.85)
    fig.tight_layout()
    return fig


def series_against(folder, spec, runs: dict[str, str], path: Path) -> Path | None:
    """The series behind every series metric of ``spec`` for a few runs (label -> run folder
    relative to the study folder), one panel per metric, the thresholds dashed."""
    from ..exceptions import RunFolderError
    from ..run_folder import RunFolder

    panels = [m for m in spec.metrics if m.series is not None and m.column != "all"]
    if not panels or not runs:
        return None
    plt = pyplot()
    fig, axes = plt.subplots(len(panels), 1, figsize=(5.0, 1.5 * len(panels) + 0.5), squeeze=False, sharex=True)
    for label, rel in runs.items():
        try:
            run = RunFolder.open(folder.path / rel)
        except RunFolderError as exc:
            log.info("%s not drawn: %s", rel, exc)
            continue
        for ax, m in zip(axes[:, 0], panels):
            series = run.series(m.series)
            ax.plot(series.data[:, 0], series[m.column], label=label)
    for ax, m in zip(axes[:, 0], panels):
        threshold = m.below if m.below is not None else m.above
        if threshold is not None:
            ax.axhline(threshold, color="0.4", ls="--", lw=0.7)
        ax.set_ylabel(f"{m.name}\n{m.series}[{m.column}]")
    axes[0, 0].legend(loc="best")
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path
