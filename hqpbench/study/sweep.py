"""``hqpbench sweep``: every variant of an experiment, run, measured and tabulated."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..experiment.signals import RunInterrupted, interrupt_signals
from .engine import Dispatcher, make_engine
from .folder import Digests, StudyFolder
from .runs import row_for, share_files, task_for
from .spec import SweepSpec

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SweepResult:
    path: Path
    status: str  # completed (every variant ran, some may have failed), interrupted
    counts: dict[str, int]
    skipped: int  # variants already completed (resume)
    figures: list[Path]
    in_flight: int = 0  # the most variants submitted at once (at most 2 x the engine's slots)


def run_sweep(spec: SweepSpec, parent: str | Path | None = None, resume: str | Path | None = None,
              workers: int | None = None, scheduler: str | None = None, command: list[str] | None = None,
              tls=None,
              on_progress: Callable[[dict], None] | None = None, figures: bool = True, engine=None) -> SweepResult:
    """Run every variant of ``spec`` (skipping completed ones when resuming) and write the folder.

    A failing variant is recorded and the sweep goes on. Ctrl-C, SIGTERM or SIGHUP stop it: the
    running variants end as interrupted, the folder is whole (status interrupted), and
    ``RunInterrupted`` is raised once it is.
    """
    workers = workers if workers is not None else spec.engine.workers
    scheduler = scheduler if scheduler is not None else spec.engine.scheduler
    tls = tls if tls is not None else spec.engine.tls
    digests = Digests(spec)
    variants = [(i, values, digests(values)) for i, values in enumerate(spec.variants)]
    own_engine = engine is None  # an engine given by the caller stays open (a benchmark reuses its pool)
    if own_engine:
        engine = make_engine(workers, scheduler, tls)
    folder = None
    try:
        folder = StudyFolder.reopen(resume, spec, engine.describe(), command) if resume is not None else \
            StudyFolder.create(spec, engine.describe(), command, len(variants), parent)
        todo = [(i, v, d) for i, v, d in variants if folder.completed(d) is None]
        skipped = len(variants) - len(todo)
        by_index = {i: (v, d) for i, v, d in todo}
        params, names = [p.key for p in spec.parameters], [m.name for m in spec.metrics]
        progress = {"total": len(variants), "done": skipped, "failed": 0, "skipped": skipped}
        bundle = share_files(spec, engine) if todo else None
        dispatcher = Dispatcher(engine, (task_for(spec, i, v, d, folder, engine.pack, bundle=bundle)
                                         for i, v, d in todo))
        status, interrupt = "completed", None

        def take(outcome):
            values, digest = by_index[outcome["index"]]
            row = row_for(spec, outcome, values, digest, folder)
            folder.record(row)
            folder.write_table(params, names)
            progress["done"] += 1
            progress["failed"] += row["status"] != "completed"
            if on_progress is not None:
                on_progress(dict(progress, last=row))
            return row

        with interrupt_signals() as signals:
            try:
                for outcome in dispatcher:
                    row = take(outcome)
                    if row["status"] == "interrupted":  # a signal reached the variant first
                        raise RunInterrupted(2)
                    signals.check()
            except KeyboardInterrupt as exc:
                status, interrupt = "interrupted", exc
                signals.hold()
                for outcome in dispatcher.drain():
                    take(outcome)
            except BaseException as exc:  # the engine itself broke: the folder says so, then it is raised
                folder.write_table(params, names, force=True)
                folder.finish("failed", {"error": f"{type(exc).__name__}: {exc}"})
                raise
            signals.hold()
            folder.write_table(params, names, force=True)
            made = []
            if figures:
                from .figures import sweep_figures

                made = sweep_figures(folder, spec)
            folder.finish(status, {"skipped": skipped, "in_flight_peak": dispatcher.peak})
        if interrupt is not None:
            interrupt.folder = folder.path  # the CLI names it, for --resume
            raise interrupt
        return SweepResult(folder.path, status, folder.counts(), skipped, made, dispatcher.peak)
    finally:
        if folder is not None:
            folder.release()
        if own_engine:
            engine.close()
