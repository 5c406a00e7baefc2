"""Turning variants into tasks, and outcomes into rows: what sweeps and tunings share."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

from ..exceptions import RunFolderError
from ..run_folder import RunFolder
from .metrics import evaluate
from .worker import VariantTask, unpack

log = logging.getLogger(__name__)


def task_for(spec, index: int, values: dict, digest: str, folder, pack: bool, label: str = "v") -> VariantTask:
    vid = f"{label}{index:04d}-{digest[:8]}"
    return VariantTask(index, vid, spec.experiment, (*spec.fixed, *values.items()), str(folder.path / "runs"), pack,
                       ("hqpbench", spec.kind, str(spec.path), vid))


def row_for(spec, outcome: dict, values: dict, digest: str, folder) -> dict:
    """The results row of a finished variant; its metrics are read from its run folder."""
    run_rel, metrics_found, steps, error = None, {}, None, outcome.get("error")
    if outcome.get("run"):
        parent = folder.path / "runs" / outcome["vid"]
        try:
            if outcome.get("archive") is not None:
                target = parent / outcome["run"]
                if target.exists():  # a rerun of the same variant on a worker: keep the newest
                    shutil.rmtree(target)
                path = unpack(outcome["archive"], parent)
            else:
                path = parent / outcome["run"]
            run_rel = str(Path(path).relative_to(folder.path))
            run = RunFolder.open(path)
            steps = run.steps
            metrics_found = evaluate(run, spec.metrics)
        except (RunFolderError, OSError, ValueError) as exc:
            error = f"{error}; " if error else ""
            error += f"cannot read its run folder: {exc}"
    return {"variant": outcome["index"], "id": outcome["vid"], "digest": digest, "status": outcome["status"],
            "error": error, "params": dict(values), "metrics": metrics_found, "steps": steps,
            "seconds": outcome.get("seconds"), "run": run_rel, "host": outcome.get("host")}
