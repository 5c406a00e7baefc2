"""``hqpbench paper``: run (or reuse) every experiment the figures need, then make every figure.

Lives outside ``plots`` on purpose: plots read run folders only and never import the control
loop (ARCHITECTURE.md); this module is the one place that does both.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from pathlib import Path

import yaml

from .experiment import ExperimentConfig, load_experiment, run_experiment
from .experiment.manifest import package_versions, source_digest
from .plots.figures import PAPER_EXPERIMENTS, plot_illustrations, plot_runs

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
            manifest = json.loads((path / "manifest.json").read_text())
            stored = yaml.safe_load((path / "config.yaml").read_text())
        except (OSError, ValueError, yaml.YAMLError):
            continue
        if (manifest.get("status") == "completed" and stored == config.data
                and all(manifest.get(key) == value for key, value in software.items())):
            return path
    return None


def make_paper(experiments_dir: str | Path = "experiments", runs_dir: str | Path = "runs",
               out_dir: str | Path = "plots", formats=("pdf", "png"), rerun: bool = False,
               report: Callable[[str], None] | None = None) -> list[Path]:
    runs_dir, report = Path(runs_dir), report or log.info
    runs = []
    for name in PAPER_EXPERIMENTS:
        config = load_experiment(Path(experiments_dir) / f"{name}.yaml")
        path = None if rerun else reusable_run(runs_dir, config)
        if path is None:
            result = run_experiment(config, out_dir=runs_dir)
            if result.status != "completed":
                raise RuntimeError(f"{name}: run {result.status}: {result.error}")
            path = result.path
            report(f"ran {name}: {path}")
        else:
            report(f"reused {name}: {path}")
        runs.append(path)
    return plot_runs(runs, out_dir, formats) + plot_illustrations(out_dir, formats)
