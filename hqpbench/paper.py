"""``hqpbench paper``: run (or reuse) every experiment the figures need, then make every figure.

Lives outside ``plots`` on purpose: plots read run folders only and never import the control
loop (ARCHITECTURE.md); this module is the one place that does both.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path

from . import illustration_sets
from .exceptions import (
    PaperRunError,  # noqa: F401 - raised here, defined with the others
    RunFolderError,
)
from .experiment import ExperimentConfig, load_experiment, run_experiment
from .experiment.manifest import package_versions, source_digest
from .plots.figures import FOIL_EXPERIMENT, PAPER_EXPERIMENTS, plot_illustrations, plot_runs
from .plots.outcomes import write_outcomes
from .run_folder import RunFolder
from .view import write_view
from .view.video import write_video

log = logging.getLogger(__name__)
VARIANT_FOLDERS = ("variants", "paper_values")  # beside the paper's experiments, run by hqpbench paper too


def reusable_run(runs_dir: Path, config: ExperimentConfig) -> Path | None:
    """The newest completed run of the same configuration made by the same software, if any.

    Same software: the same source digest (hqpbench's code and the robot files) and the same
    package versions; a version number alone missed a changed solver default.
    """
    if not runs_dir.is_dir():
        return None
    digest, packages = source_digest(), package_versions()
    for path in sorted(runs_dir.glob(f"{config.name}-*"), reverse=True):
        try:
            run = RunFolder.open(path)
        except RunFolderError:
            continue
        if (run.status == "completed" and run.config == config.data
                and run.record.source_digest == digest and run.record.packages == packages):
            return path
    return None


def make_paper(experiments_dir: str | Path = "experiments", runs_dir: str | Path = "runs",
               out_dir: str | Path = "plots", formats=("pdf", "png"), rerun: bool = False,
               report: Callable[[str], None] | None = None, videos: bool = True) -> list[Path]:
    """Every figure; the outcomes of the paper's experiments, of the variants (ablations, the
    potential-field foil, the CoM relaxation) and of the paper's own values where hqpbench
    differs (``outcomes.md``); with ``videos`` also the viewer pages and videos of both
    scenarios (Scenario 1 prioritized beside single level) and the README's GIF."""
    started = time.monotonic()
    runs_dir, report = Path(runs_dir), report or log.info
    experiments_dir = Path(experiments_dir)
    runs = [_run_or_reuse(experiments_dir / f"{name}.yaml", runs_dir, rerun, report)[1] for name in PAPER_EXPERIMENTS]
    named = [_run_or_reuse(path, runs_dir, rerun, report)
             for folder in VARIANT_FOLDERS for path in sorted((experiments_dir / folder).glob("*.yaml"))]
    others = [path for _, path in named]
    foil = [path for name, path in named if name == FOIL_EXPERIMENT]
    written = plot_runs(runs + foil, out_dir, formats, report, overviews=runs)
    written += plot_illustrations(illustration_sets.compute(), out_dir, formats)
    written += write_outcomes(runs + others, Path(out_dir))
    if videos:
        written += _motion(dict(zip(PAPER_EXPERIMENTS, runs)), Path(out_dir), report)
    report(f"hqpbench paper: {len(runs) + len(others)} experiments, {len(written)} files in "
           f"{time.monotonic() - started:.0f} s")
    return written


def _run_or_reuse(path: Path, runs_dir: Path, rerun: bool, report: Callable[[str], None]) -> tuple[str, Path]:
    """(experiment name, completed run folder) of the experiment file at ``path``."""
    config = load_experiment(path)
    found = None if rerun else reusable_run(runs_dir, config)
    if found is not None:
        report(f"reused {config.name}: {found}")
        return config.name, found
    result = run_experiment(config, out_dir=runs_dir)
    if result.status != "completed":
        first = (result.error or "").splitlines()[0] if result.error else result.status
        raise PaperRunError(f"{config.name}: the run {result.status} ({first}); its folder is {result.path}")
    report(f"ran {config.name}: {result.path}")
    return config.name, result.path


def _motion(runs: dict[str, Path], out_dir: Path, report: Callable[[str], None]) -> list[Path]:
    scenario1 = [runs["scenario1_prioritized"], runs["scenario1_single_level"]]
    scenario2 = [runs["scenario2"]]
    written = [write_view(scenario1, out_dir / "scenario1_view.html"),
               write_view(scenario2, out_dir / "scenario2_view.html")]
    for paths, name in ((scenario1, "scenario1"), (scenario2, "scenario2")):
        report(f"rendering {name}.mp4")
        written.append(write_video(paths, out_dir / f"{name}.mp4"))
    written.append(write_video(scenario1, out_dir / "scenario1.gif", gif=True))
    return written
