"""What a sweep and a tuning share: owning the engine and the folder, and running a batch of
variants under the signal handler (a signal stops the batch; what runs is drained, recorded,
and the interruption raised once the folder is whole)."""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Callable, Iterator

from ..experiment.interrupts import RunInterrupted
from .engine import Dispatcher, make_engine
from .folder import StudyFolder


@contextlib.contextmanager
def study_session(spec, total: int, parent=None, resume=None, workers=None, scheduler=None, tls=None,
                  command=None, engine=None) -> Iterator[tuple]:
    """(engine, folder) for a study: the command line's engine options over the file's; a new
    folder, or ``resume`` reopened (its writer lock taken). An engine given by the caller stays
    open (a benchmark reuses its pool); the folder's lock is released whatever happens."""
    workers = workers if workers is not None else spec.engine.workers
    scheduler = scheduler if scheduler is not None else spec.engine.scheduler
    tls = tls if tls is not None else spec.engine.tls
    own_engine = engine is None
    if own_engine:
        engine = make_engine(workers, scheduler, tls)
    folder = None
    try:
        folder = StudyFolder.reopen(resume, spec, engine.describe(), command) if resume is not None else \
            StudyFolder.create(spec, engine.describe(), command, total, parent)
        yield engine, folder
    finally:
        if folder is not None:
            folder.release()
        if own_engine:
            engine.close()


def run_batch(dispatcher: Dispatcher, signals, take: Callable[[dict], object]) -> None:
    """Give every outcome to ``take`` as it comes. A variant that a signal reached first, or a
    signal here, stops the batch: the variants still running are drained into ``take`` and
    the KeyboardInterrupt propagates."""
    try:
        for outcome in dispatcher:
            take(outcome)
            if outcome["status"] == "interrupted":  # the workers got the signal before this process
                raise RunInterrupted(signal.SIGINT)
            signals.check()
    except KeyboardInterrupt:
        signals.hold()
        for outcome in dispatcher.drain():
            take(outcome)
        raise
