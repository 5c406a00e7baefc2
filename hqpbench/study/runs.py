"""Turning variants into tasks, and outcomes into rows: what sweeps and tunings share."""

from __future__ import annotations

import logging
import shutil
import tarfile
from pathlib import Path

from .worker import VariantJob, unpack

log = logging.getLogger(__name__)


def task_for(spec, index: int, values: dict, digest: str, folder, pack: bool, label: str = "v",
             bundle: tuple | None = None) -> VariantJob:
    vid = f"{label}{index:04d}-{digest[:8]}"
    return VariantJob(index, vid, spec.experiment, (*spec.fixed, *values.items()), str(folder.path / "runs"), pack,
                       ("hqpbench", spec.kind, str(spec.path), vid), spec.metrics, spec.store, bundle=bundle,
                       loop=spec.loop)


def share_files(spec, engine) -> tuple | None:
    """On a cluster, the study's files packed and sent once (study.bundle); None elsewhere."""
    share = getattr(engine, "share", None)
    if share is None:
        return None
    from .bundle import PATH_KEYS, make_bundle

    more = [(*spec.fixed, (p.key, v)) for p in spec.parameters if p.key in PATH_KEYS and p.values for v in p.values]
    return share(make_bundle(spec.experiment, spec.fixed, more))


def row_for(spec, outcome: dict, values: dict, digest: str, folder) -> dict:
    """The results row of a finished variant (its metrics were read from its run folder by the
    worker); a packed run folder is unpacked into the sweep folder."""
    run_rel, error = None, outcome.get("error")
    if outcome.get("run"):
        parent = folder.path / "runs" / outcome["vid"]
        try:
            if outcome.get("archive") is not None:
                target = parent / outcome["run"]
                if target.exists():  # the same variant run twice (a worker died after sending): keep one
                    shutil.rmtree(target)
                path = unpack(outcome["archive"], parent)
            else:
                path = parent / outcome["run"]
            run_rel = str(Path(path).relative_to(folder.path))
        except (OSError, ValueError, tarfile.TarError) as exc:
            outcome = dict(outcome, read_error=f"cannot unpack its run folder: {exc}")
    if outcome.get("read_error"):
        error = f"{error}; {outcome['read_error']}" if error else outcome["read_error"]
    return {"variant": outcome["index"], "id": outcome["vid"], "digest": digest, "status": outcome["status"],
            "error": error, "params": dict(values), "metrics": outcome.get("metrics") or {},
            "steps": outcome.get("steps"), "seconds": outcome.get("seconds"), "run": run_rel,
            "host": outcome.get("host"), "pid": outcome.get("pid")}
