"""Which figures a set of run folders makes.

Runs are recognised by their experiment name (manifest ``name``):

| experiment name | figures |
|---|---|
| scenario1_prioritized | Fig. 5 (snapshots), Fig. 7 (cost, saturation) |
| scenario1_prioritized + scenario1_single_level | Fig. 6 (single level against prioritized) |
| scenario2 | Fig. 8 (snapshots), Fig. 9 (residuals) |
| hil_scenario1_ideal + hil_scenario1_lag | hil_scenario1 (margin, feet, CoM, reaching; ideal vs lagging) |
| any run | overview_<name> (residuals, level values, timings); a closed-loop run also tracking_<name> |
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

from ..run_folder import RunFolder
from . import illustrations, run_figures
from .snapshots import fig5_frames, fig8_frames, snapshots

PAPER_EXPERIMENTS = ("scenario1_prioritized", "scenario1_single_level", "scenario2")
FOIL_EXPERIMENT = "scenario1_potential_field"  # experiments/variants/: the paper's Sec. I alternative
HIL_EXPERIMENTS = ("hil_scenario1_ideal", "hil_scenario1_lag")  # experiments/hil/: closed loops
log = logging.getLogger(__name__)


def open_runs(run_dirs, report: Callable[[str], None] | None = None) -> list[RunFolder]:
    """Open every folder first, so that a bad one stops the command before anything is drawn;
    a crashed or still running folder is drawn up to its last complete step, and said so."""
    runs = [RunFolder.open(path) for path in run_dirs]
    for run in runs:
        note = run.describe()
        if note is not None:
            (report or log.warning)(note)
    return runs


def plot_runs(run_dirs, out_dir: str | Path, formats=("pdf", "png"),
              report: Callable[[str], None] | None = None, overviews=None) -> list[Path]:
    """Every figure the runs make, from their folders only; an overview of each run (of those
    in ``overviews`` only, when given)."""
    out_dir = Path(out_dir)
    runs = open_runs(run_dirs, report)
    by_name = {run.name: run for run in runs}  # the last folder given wins for a name
    written = []
    wanted = None if overviews is None else {Path(p).resolve() for p in overviews}
    for run in runs:
        if wanted is None or run.path.resolve() in wanted:
            written += run_figures.overview(run, out_dir, formats)
            if "measured" in run.streams:  # a closed-loop run: how its joints tracked their commands
                written += run_figures.tracking(run, out_dir, formats)
    prioritized, single, scenario2 = (by_name.get(n) for n in PAPER_EXPERIMENTS)
    if prioritized is not None:
        written += snapshots(fig5_frames(prioritized, single), out_dir, formats, "fig5_scenario1_snapshots",
                             "Scenario 1: reaching behind bars")
        written += run_figures.fig7(prioritized, out_dir, formats)
        if single is not None:
            written += run_figures.fig6(single, prioritized, out_dir, formats)
    if scenario2 is not None:
        written += snapshots(fig8_frames(scenario2), out_dir, formats, "fig8_scenario2_snapshots",
                             "Scenario 2: reaching while keeping the hand out of the vision field")
        written += run_figures.fig9(scenario2, out_dir, formats)
    if prioritized is not None and by_name.get(FOIL_EXPERIMENT) is not None:
        written += run_figures.foil(prioritized, by_name[FOIL_EXPERIMENT], out_dir, formats)
    ideal, lag = (by_name.get(n) for n in HIL_EXPERIMENTS)
    if ideal is not None and lag is not None:
        written += run_figures.hil_comparison(ideal, lag, out_dir, formats)
    return written


def plot_illustrations(data, out_dir: str | Path, formats=("pdf", "png")) -> list[Path]:
    """Fig. 1, 3 and 4 from computed optimal sets (``hqpbench.illustration_sets.compute``)."""
    out_dir = Path(out_dir)
    return (illustrations.fig1(data, out_dir, formats) + illustrations.fig3(data, out_dir, formats)
            + illustrations.fig4(data, out_dir, formats))
