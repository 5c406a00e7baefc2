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


HEATMAP_COLUMNS = 3  # panels a row: a figure stays within two columns' width
NUMBERS_UP_TO = 36  # cells: a grid this small shows its numbers


def _short(v: float) -> str:
    """A cell's number in few characters: whole numbers as such, else two significant digits."""
    return str(int(v)) if float(v).is_integer() and abs(v) < 1e5 else f"{v:.2g}"


def _color_scale(finite: np.ndarray):
    """(norm, what to say): a log scale when positive values span two decades or more; a
    constant metric gets one colour and says so, not a range of round-off."""
    from matplotlib.colors import LogNorm, Normalize

    if not finite.size:
        return Normalize(0.0, 1.0), "no value"
    lo, hi = float(finite.min()), float(finite.max())
    if hi - lo <= 1e-12 * max(abs(hi), abs(lo), 1.0):
        return Normalize(lo - 1.0, hi + 1.0), f"constant: {lo:.4g}"
    if lo > 0 and hi / lo >= 100:
        return LogNorm(lo, hi), "log scale"
    return Normalize(lo, hi), None


def _heatmaps(plt, params, metrics, keys):
    xs, ys = (sorted(set(float(v) for v in params[k])) for k in keys)
    names = list(metrics)
    cols = min(HEATMAP_COLUMNS, len(names))
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.35 * cols, 2.2 * rows), squeeze=False)
    px, py = (np.array([float(v) for v in params[k]]) for k in keys)
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    for ax, name in zip(axes.flat, names):
        grid = np.full((len(ys), len(xs)), np.nan)
        for a, b, v in zip(px, py, metrics[name]):
            grid[ys.index(b), xs.index(a)] = v
        norm, note = _color_scale(grid[np.isfinite(grid)])
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", norm=norm)
        constant = note is not None and note.startswith("constant")
        if grid.size <= NUMBERS_UP_TO and not constant:  # small grids: the numbers, sized to fit the cells
            texts = {(r, c): _short(v) if np.isfinite(v) else "no value" for (r, c), v in np.ndenumerate(grid)}
            cell_pt = 72 * 0.62 * 2.35 / len(xs)  # a panel's plot area is about 62 % of its width
            size = min(6.0, cell_pt / (0.62 * max(len(t) for t in texts.values() if t != "no value") + 1e-9)) \
                if any(t != "no value" for t in texts.values()) else 5.0
            if size >= 3.5:
                for (r, c), text in texts.items():
                    v = grid[r, c]
                    if not np.isfinite(v):
                        ax.text(c, r, "nan", ha="center", va="center", fontsize=min(size, 5.0), color="0.5")
                        continue
                    shade = image.cmap(norm(v))
                    light = 0.299 * shade[0] + 0.587 * shade[1] + 0.114 * shade[2] > 0.5
                    ax.text(c, r, text, ha="center", va="center", fontsize=size, color="k" if light else "w")
        ax.set_xticks(range(len(xs)), [f"{v:.3g}" for v in xs], rotation=45, fontsize=5.5)
        ax.set_yticks(range(len(ys)), [f"{v:.3g}" for v in ys], fontsize=5.5)
        ax.set_xlabel(keys[0], fontsize=6.5)
        ax.set_ylabel(keys[1], fontsize=6.5)
        ax.set_title(name if note is None else f"{name} ({note})", fontsize=7)
        ax.grid(False)
        if note is None or note == "log scale":
            bar = fig.colorbar(image, ax=ax, shrink=0.85)
            bar.ax.tick_params(labelsize=5.5)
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
    limits = {c.metric: [v for v in (c.max, c.min) if v is not None] for c in getattr(spec, "constraints", ())}
    for ax, m in zip(axes[:, 0], panels):
        lines = [v for v in (m.below, m.above) if v is not None] + limits.get(m.name, [])
        for value in lines:  # thresholds and constraint limits, dashed
            ax.axhline(value, color="0.4", ls="--", lw=0.7)
        values = np.concatenate([line.get_ydata() for line in ax.get_lines()[: len(runs)]] + [lines])
        values = values[np.isfinite(values)]
        if values.size and values.min() > 0 and values.max() / values.min() >= 100:  # decades, e.g. P_a to 1e-8
            ax.set_yscale("log")
        ax.set_ylabel(f"{m.name}\n{m.series}[{m.column}]")
    axes[0, 0].legend(loc="best")
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path
