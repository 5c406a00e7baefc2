"""Where variants run: in this process, a local process pool, or a Dask distributed cluster.

All three take a ``VariantJob`` and give its outcome dict; ``run_tasks`` feeds them with a
bounded number of tasks in flight (so 10,000 variants cost no more memory than a few) and
yields outcomes as they complete.

- ``InlineEngine``: one after the other in this process (``workers: 1``, the sequential
  baseline of ``hqpbench bench sweep``).
- ``LocalEngine``: a ``ProcessPoolExecutor`` of spawned processes (PyBullet and forked
  processes do not mix); each keeps its robot and solver (``worker_cache``). A worker killed
  under the pool breaks it: the pool is rebuilt and the variants it held are run again (at
  most ``MAX_ATTEMPTS`` times each).
- ``DaskEngine``: ``distributed.Client(address)``; the scheduler re-runs the tasks of a worker
  that dies elsewhere. Run folders travel back to the client packed (no shared file system
  is needed), and only the client writes the sweep folder.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import multiprocessing
import os
import signal
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from .._blas import THREAD_VARIABLES
from ..exceptions import (
    MissingDependencyError,
    StudyEngineError,  # noqa: F401 - raised here, defined with the others
)
from .worker import VariantJob, run_variant

log = logging.getLogger(__name__)
MAX_ATTEMPTS = 3
DRAIN_SECONDS = 0.5


def _quiet_worker() -> None:
    # Idle workers ignore Ctrl-C and SIGTERM; during a run, the runner's own handler ends the
    # run as "interrupted" with its folder whole (hqpbench.experiment.interrupts).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    logging.getLogger("hqpbench").setLevel(logging.WARNING)


# forkserver: workers fork from a server that imported nothing but PRELOAD (no PyBullet client
# is ever forked, unlike "fork"), which starts a pool faster than "spawn".
START_METHOD = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
# Only what every variant needs: the fork server imports serially, so more (scipy.optimize,
# measured) makes the pool start slower than the first variants gain.
PRELOAD = ["hqpbench.study.worker", "hqpbench.experiment.runner", "hqpbench.hqp.backends.direct_backend"]


@contextlib.contextmanager
def _single_threaded_blas():
    """Workers are the parallelism: their BLAS uses one thread each (a level QP is a few dozen
    rows; two processes each spinning two BLAS threads on two cores only contend)."""
    saved = {k: os.environ.get(k) for k in THREAD_VARIABLES}
    os.environ.update({k: "1" for k in THREAD_VARIABLES})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _warm() -> int:
    return os.getpid()


class _Done(cf.Future):
    def __init__(self, value):
        super().__init__()
        self.set_result(value)


class InlineEngine:
    kind, pack = "inline", False

    def __init__(self) -> None:
        self.slots = 1
        self.in_flight = 1  # one at a time, in order

    def describe(self) -> dict:
        return {"kind": self.kind, "workers": 1}

    def submit(self, task: VariantJob):
        return _Done(run_variant(task))

    def wait(self, pending, timeout: float | None = None):
        return set(pending), set()

    def interrupt(self, futures) -> None:
        pass

    def close(self) -> None:
        pass


class LocalEngine:
    kind, pack = "local", False

    def __init__(self, workers: int | None = None) -> None:
        self.slots = workers or os.cpu_count() or 1
        self.generation = 0
        self._pool = self._new_pool()

    def _new_pool(self):
        context = multiprocessing.get_context(START_METHOD)
        if START_METHOD == "forkserver":
            # the fork server imports the solver and robot stack once; workers fork from it ready
            context.set_forkserver_preload(PRELOAD)
        with _single_threaded_blas():
            pool = cf.ProcessPoolExecutor(self.slots, mp_context=context, initializer=_quiet_worker)
            for future in [pool.submit(_warm) for _ in range(self.slots)]:  # start the processes now
                future.result()
        return pool

    def describe(self) -> dict:
        return {"kind": self.kind, "workers": self.slots}

    def submit(self, task: VariantJob):
        try:
            return self._pool.submit(run_variant, task)
        except cf.BrokenExecutor:  # broken before any of its futures said so
            self.restart()
            return self._pool.submit(run_variant, task)

    def wait(self, pending, timeout: float | None = None):
        return cf.wait(pending, timeout=timeout, return_when=cf.FIRST_COMPLETED)

    def restart(self) -> None:
        log.warning("a worker process died; restarting the pool")
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._new_pool()
        self.generation += 1

    def interrupt(self, futures) -> None:
        """Drop the variants not started; stop the running ones at their next step (their
        folders end whole, marked interrupted)."""
        for future in futures:
            future.cancel()
        for process in list(getattr(self._pool, "_processes", {}).values()):
            try:
                os.kill(process.pid, signal.SIGINT)
            except (ProcessLookupError, PermissionError):
                pass

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


@dataclass(frozen=True)
class TLSFiles:
    """The client's certificates for a tls:// scheduler: the cluster's CA, and this client's
    certificate and key (PEM files). Dask checks both ways: the scheduler only lets in clients
    whose certificate the CA signed."""

    ca: str
    cert: str
    key: str

    def security(self):
        from distributed.security import Security

        return Security(tls_ca_file=self.ca, tls_client_cert=self.cert, tls_client_key=self.key,
                        require_encryption=True)


def _security(address: str, tls: TLSFiles | None):
    """Dask's Security for ``address``: from ``tls``, else Dask's own configuration
    (distributed.comm.tls.*); a tls:// address with neither is refused here, in one line."""
    from distributed.security import Security

    if tls is not None:
        if not address.startswith("tls://"):
            raise StudyEngineError(f"TLS certificates are given but the scheduler address {address} is not tls://")
        return tls.security()
    security = Security()
    if address.startswith("tls://") and not (security.tls_ca_file and security.tls_client_cert):
        raise StudyEngineError(f"{address} needs TLS certificates: give --tls-ca, --tls-cert and --tls-key (or "
                               "engine: {tls: {ca, cert, key}} in the file, or Dask's distributed.comm.tls "
                               "configuration)")
    return security


class DaskEngine:
    kind, pack = "dask", True

    def __init__(self, address: str, timeout: float = 20.0, tls: TLSFiles | None = None) -> None:
        try:
            from distributed import Client
        except ImportError as exc:
            raise MissingDependencyError(f"--scheduler needs Dask distributed: pip install 'hqpbench[cluster]' "
                                         f"({exc})") from None
        security = _security(address, tls)
        try:
            self.client = Client(address, timeout=timeout, security=security)
        except (OSError, TimeoutError) as exc:
            refused = " (TLS: a certificate the scheduler's CA did not sign is refused)" if tls is not None else ""
            raise StudyEngineError(f"no Dask scheduler answers at {address}{refused}: "
                                   f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
        self.address = address
        self.slots = max(1, sum(self.client.nthreads().values()))
        self._shared: dict = {}  # bundle digest -> the scattered pack's future

    def describe(self) -> dict:
        workers = self.client.scheduler_info().get("workers", {})
        return {"kind": self.kind, "scheduler": self.address, "workers": len(workers), "threads": self.slots}

    def share(self, bundle) -> tuple:
        """Send a study's files to the cluster once (study.bundle); tasks name it by digest."""
        if bundle.digest not in self._shared:
            # broadcast: every worker holds a copy, none fetches it per variant
            self._shared[bundle.digest] = self.client.scatter(bundle.data, broadcast=True, hash=False)
        return (bundle.digest, bundle.root, bundle.rewrites)

    def submit(self, task: VariantJob):
        # pure=False: a rerun of a variant (resume) is a new computation, not a cached result
        data = self._shared.get(task.bundle[0]) if task.bundle is not None else None
        return self.client.submit(run_variant, task, data, key=f"hqpbench-{task.vid}-{os.urandom(4).hex()}",
                                  pure=False)

    def wait(self, pending, timeout: float | None = None):
        from distributed import wait

        try:
            done, not_done = wait(list(pending), timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            return set(), set(pending)
        except cf.CancelledError:  # the scheduler forgot some (their worker was killed): those are done
            done = {f for f in pending if f.cancelled()}
            return done, set(pending) - done
        return set(done), set(not_done)

    def interrupt(self, futures) -> None:
        # a variant already running on a worker cannot be stopped from here: it is dropped too
        self.client.cancel(list(futures))

    def close(self) -> None:
        self.client.close()


def scheduler_file_address(file, timeout: float = 60.0, poll: float = 0.1) -> str:
    """The address in a Dask scheduler file (``dask scheduler --scheduler-file``) once the file
    is whole: the scheduler writes it in place, so the file can exist and still be empty or cut."""
    import json
    import time
    from pathlib import Path

    file, deadline = Path(file), time.monotonic() + timeout
    while True:
        try:
            return str(json.loads(file.read_text())["address"])
        except (OSError, ValueError, KeyError):
            if time.monotonic() >= deadline:
                raise StudyEngineError(f"the Dask scheduler wrote no address to {file} within {timeout:g} s") from None
            time.sleep(poll)


def make_engine(workers: int | None = None, scheduler: str | None = None, tls: TLSFiles | None = None):
    if scheduler is not None:
        return DaskEngine(scheduler, tls=tls)
    if tls is not None:
        raise StudyEngineError("TLS certificates are for a Dask scheduler: give --scheduler tls://HOST:PORT too")
    if workers == 1:
        return InlineEngine()
    return LocalEngine(workers)


class Dispatcher:
    """Feeds an engine with ``tasks``, at most 2 x slots in flight (so 10,000 variants cost no
    more memory than a few), and yields outcomes as they complete.

    A task whose worker died is submitted again (at most MAX_ATTEMPTS times); after that, or on
    any other error of the engine itself, its outcome is "failed" with the reason. After a
    signal, ``drain`` stops the running variants and collects what they leave.
    """

    def __init__(self, engine, tasks: Iterable[VariantJob]):
        self.engine, self._queue = engine, iter(tasks)
        self.pending: dict = {}  # future -> (task, attempt, pool generation)
        self.stopped = False
        self.peak = 0  # the most tasks in flight at once (the scale benchmark reports it)

    def _submit(self, task: VariantJob, attempt: int) -> None:
        self.pending[self.engine.submit(task)] = (task, attempt, getattr(self.engine, "generation", 0))
        self.peak = max(self.peak, len(self.pending))

    def _fill(self) -> None:
        while len(self.pending) < getattr(self.engine, "in_flight", 2 * self.engine.slots) and not self.stopped:
            task = next(self._queue, None)
            if task is None:
                return
            self._submit(task, 1)

    def _outcome(self, future) -> dict | None:
        task, attempt, generation = self.pending.pop(future)
        try:
            return future.result()
        except cf.BrokenExecutor as exc:
            if self.stopped:
                return _failed(task, "interrupted", "interrupted")
            if generation == getattr(self.engine, "generation", 0):
                self.engine.restart()  # once per broken pool, not once per future it held
            if attempt < MAX_ATTEMPTS:
                self._submit(task, attempt + 1)
                return None
            return _failed(task, f"its worker died {attempt} times ({exc})")
        except cf.CancelledError:
            if self.stopped:  # never started (the sweep was interrupted): nothing to record
                return None
            # cancelled by the engine itself (a Dask scheduler forgets a killed worker's tasks):
            # the variant has not run to its end anywhere, so it runs again, as a dead worker's does
            if attempt < MAX_ATTEMPTS:
                self._submit(task, attempt + 1)
                return None
            return _failed(task, f"the engine cancelled it {attempt} times")
        except Exception as exc:  # noqa: BLE001 - KilledWorker and other engine errors
            return _failed(task, f"{type(exc).__name__}: {exc}")

    def __iter__(self) -> Iterator[dict]:
        self._fill()
        while self.pending:
            done, _ = self.engine.wait(set(self.pending))
            for future in done:
                outcome = self._outcome(future)
                if outcome is not None:
                    yield outcome
            self._fill()

    def drain(self) -> list[dict]:
        """Stop: submit nothing more, stop what runs, and return the outcomes left."""
        self.stopped = True
        out = []
        while self.pending:
            # again and again: a variant that started after the last signal must stop too
            self.engine.interrupt(list(self.pending))
            done, _ = self.engine.wait(set(self.pending), timeout=DRAIN_SECONDS)
            out += [o for o in map(self._outcome, done) if o is not None]
        return out


def _failed(task: VariantJob, error: str, status: str = "failed") -> dict:
    return {"index": task.index, "vid": task.vid, "status": status, "error": error, "run": None, "archive": None}
