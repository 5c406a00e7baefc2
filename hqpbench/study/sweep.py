"""``hqpbench sweep``: every variant of an experiment, run, measured and tabulated."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..experiment.interrupts import interrupt_signals
from .engine import Dispatcher
from .folder import Digests
from .runs import row_for, share_files, task_for
from .session import run_batch, study_session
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
    digests = Digests(spec)
    variants = [(i, values, digests(values)) for i, values in enumerate(spec.variants)]
    session = study_session(spec, len(variants), parent, resume, workers, scheduler, tls, command, engine)
    with session as (engine, folder):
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
                run_batch(dispatcher, signals, take)
            except KeyboardInterrupt as exc:
                status, interrupt = "interrupted", exc
            except BaseException as exc:  # the engine itself broke: the folder says so, then it is raised
                folder.write_table(params, names, force=True)
                folder.finish("failed", {"error": f"{type(exc).__name__}: {exc}"})
                raise
            signals.hold()
            folder.write_table(params, names, force=True)
            made = []
            if figures:
                from .results_figures import sweep_figures

                made = sweep_figures(folder, spec)
            folder.finish(status, {"skipped": skipped, "in_flight_peak": dispatcher.peak})
        if interrupt is not None:
            interrupt.folder = folder.path  # the CLI names it, for --resume
            raise interrupt
        return SweepResult(folder.path, status, folder.counts(), skipped, made, dispatcher.peak)
