"""What a worker does with one variant: run it with the library call of ``hqpbench run``.

The function and its argument are plain (picklable) so that the local process pool and Dask
workers call the same thing. Each worker thread keeps one ``RunCache``, so the robot and the
compiled solver are loaded once per worker, not per variant. Nothing here raises for a bad
variant: every outcome is a status and a message.
"""

from __future__ import annotations

import io
import logging
import os
import shutil
import socket
import tarfile
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class VariantJob:
    index: int  # the variant's (or trial's) number
    vid: str  # v0007-1a2b3c4d: number and digest, the run folder's parent
    experiment: str  # the base experiment file
    overrides: tuple[tuple[str, object], ...]  # fixed ones, then the variant's values
    out_dir: str  # runs/ of the sweep folder (ignored when ``pack``)
    pack: bool = False  # send the run folder back as bytes (Dask: no shared file system needed)
    command: tuple[str, ...] = ()
    metrics: tuple = ()  # study.metrics.Metric: evaluated here, on the run folder just written
    store: str = "series"  # full, series or metrics (the run folder reduced once its metrics are read)
    prune: object = None  # study.pruning.PruneTask: a tuning's trial that may stop early
    bundle: tuple | None = None  # (digest, client root, rewrites): the files travel in a pack (study.bundle)
    loop: str = "open"  # closed: through the experiment's can: profile, its joints emulated here


_local = threading.local()


def worker_cache():
    """This thread's RunCache (a Dask worker with several threads runs variants side by side,
    and a robot model holds one configuration at a time)."""
    cache = getattr(_local, "cache", None)
    if cache is None:
        from ..experiment.cache import RunCache

        cache = _local.cache = RunCache()
    return cache


def run_variant(task: VariantJob, bundle_data: bytes | None = None) -> dict:
    """Run one variant; returns its status, error, run folder (path, or packed bytes) and timing.
    ``bundle_data``: the pack of the files ``task.bundle`` names (a Dask worker's copy)."""
    from ..exceptions import HQPBenchError
    from ..experiment import load_experiment, run_experiment

    t0 = time.perf_counter()
    if task.bundle is not None and bundle_data is not None:
        from .bundle import localize, materialize

        digest, root, rewrites = task.bundle
        task = localize(task, root, rewrites, materialize(digest, bundle_data))
    scratch = Path(tempfile.mkdtemp(prefix="hqpbench-variant-")) if task.pack else None
    parent = (scratch if scratch is not None else Path(task.out_dir)) / task.vid
    out = {"index": task.index, "vid": task.vid, "status": "failed", "error": None, "run": None, "archive": None,
           "host": socket.gethostname(), "pid": os.getpid()}
    try:
        try:
            config = load_experiment(task.experiment, task.overrides)
            pruning = None
            if task.prune is not None:
                from .pruning import Pruning

                pruning = Pruning(task.prune, config.dt)
            run = run_experiment
            if task.loop == "closed":
                from ..experiment.emulated import run_closed as run
            try:
                result = run(config, parent, command=list(task.command), cache=worker_cache(),
                             store="full" if task.store == "full" else "series", on_step=pruning)
            finally:
                if pruning is not None:  # also for a failed or interrupted run: what it reported stands
                    out.update(intermediate=pruning.reported, pruner_attrs=pruning.attrs())
            out.update(status=result.status, error=result.error)
        except KeyboardInterrupt as exc:  # the run folder is whole and says interrupted
            out.update(status="interrupted", error=f"{getattr(exc, 'signal_name', 'SIGINT')}")
        except HQPBenchError as exc:
            out["error"] = str(exc)
        except Exception as exc:  # noqa: BLE001 - a variant's failure is data, the sweep goes on
            log.exception("variant %s", task.vid)
            out["error"] = f"{type(exc).__name__}: {exc}"
        folders = sorted(parent.iterdir(), key=lambda p: p.stat().st_mtime) if parent.is_dir() else []
        if folders:
            run = folders[-1]
            out["run"] = run.name
            out.update(measure(run, task.metrics))
            if task.store == "metrics" and out.get("read_error") is None:
                from ..run_folder import keep_metrics_only

                keep_metrics_only(run)
            if task.pack:
                out["archive"] = pack(run)
        out["seconds"] = time.perf_counter() - t0
        return out
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)


def measure(folder: Path, metrics) -> dict:
    """Steps and metric values of a run folder, read through RunFolder (in the worker, so that
    the client only records them)."""
    from ..exceptions import RunFolderError
    from ..run_folder import RunFolder
    from .metrics import evaluate

    try:
        run = RunFolder.open(folder)
        return {"steps": run.steps, "metrics": evaluate(run, metrics), "read_error": None}
    except (RunFolderError, OSError, ValueError) as exc:
        return {"steps": None, "metrics": {}, "read_error": f"cannot read its run folder: {exc}"}


def pack(folder: Path) -> bytes:
    """A run folder as an uncompressed tar (its streams are binary and barely compress)."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        tar.add(folder, arcname=folder.name)
    return buf.getvalue()


def unpack(archive: bytes, parent: Path) -> Path:
    """Extract a packed run folder under ``parent`` (tarfile's data filter: no links out, no
    absolute paths) and return it."""
    parent.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(archive), mode="r") as tar:
        names = {m.name.split("/", 1)[0] for m in tar.getmembers()}
        if len(names) != 1:
            raise ValueError(f"a packed run folder holds one folder, not {sorted(names)}")
        tar.extractall(parent, filter="data")
    return parent / names.pop()
