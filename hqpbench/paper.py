"""``hqpbench paper``: run (or reuse) every experiment the figures need, then make every figure.

Lives outside ``plots`` on purpose: plots read run folders only and never import the control
loop (ARCHITECTURE.md); this module is the one place that does both.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

from . import illustrations
from .exceptions import HQPBenchError, RunFolderError
from .experiment import ExperimentConfig, load_experiment, run_experiment
from .experiment.manifest import package_versions, source_digest
from .plots.figures import PAPER_EXPERIMENTS, plot_illustrations, plot_runs
from .run_folder import RunFolder
from .view import write_view
from .view.video import write_video

log = logging.getLogger(__name__)


def reusable_run(runs_dir: Path, config: ExperimentConfig) -> Path | None:
    """The newest completed run of the same configuration made by the same software, if any.

    Same software: the same source digest (hqpbench's code and the robot files) and the same
    package versions; a version number alone missed a changed solver default.
    """
    if not runs_dir.is_dir():
        return None
    software = {"source_digest": source_digest(), "packages": package_versions()}
    for path in sorted(runs_dir.glob(f"{config.name}-*"), reverse=True):
        try:
            run = RunFolder.open(path)
        except RunFolderError:
            continue
        if (run.status == "completed" and run.config == config.data
                and all(run.manifest.get(key) == value for key, value in software.items())):
            return path
    return None


def make_paper(experiments_dir: str | Path = "experiments", runs_dir: str | Path = "runs",
               out_dir: str | Path = "plots", formats=("pdf", "png"), rerun: bool = False,
               report: Callable[[str], None] | None = None, videos: bool = True) -> list[Path]:
    """Every figure; with ``videos`` also the viewer pages and videos of both scenarios
    (Scenario 1 prioritized beside single level) and the README's GIF."""
    runs_dir, report = Path(runs_dir), report or log.info
    runs = []
    for name in PAPER_EXPERIMENTS:
        config = load_experiment(Path(experiments_dir) / f"{name}.yaml")
        path = None if rerun else reusable_run(runs_dir, config)
        if path is None:
            result = run_experiment(config, out_dir=runs_dir)
            if result.status != "completed":
                first = (result.error or "").splitlines()[0] if result.error else result.status
                raise PaperRunError(f"{name}: the run {result.status} ({first}); its folder is {result.path}")
            path = result.path
            report(f"ran {name}: {path}")
        else:
            report(f"reused {name}: {path}")
        runs.append(path)
    written = plot_runs(runs, out_dir, formats, report) + plot_illustrations(illustrations.compute(), out_dir, formats)
    if videos:
        written += _motion(dict(zip(PAPER_EXPERIMENTS, runs)), Path(out_dir), report)
    return written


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


class PaperRunError(HQPBenchError, RuntimeError):
    """An experiment that the figures need did not complete."""
