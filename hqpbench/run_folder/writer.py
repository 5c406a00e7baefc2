"""Writing a run folder: streams appended as steps are computed, derived files replaced atomically.

The writer never holds more than the last flush interval in memory, so a SIGKILL loses at most
that; every file that is rewritten (manifest, CSV exports, summary) goes through a temporary
file and ``os.replace``, so a reader, or a second Ctrl-C, never sees half of one.
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import os
import re
import signal
import socket
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import yaml

from ..exceptions import (
    DiskFullError,  # noqa: F401 - raised here, defined with the others
    RunFolderError,
)
from ..numtext import exact
from .checksum import sha256_file
from .format import CSV_EXPORTS, FAILED_STEP, FLUSH_SECONDS, FLUSH_STEPS, FORMAT_VERSION, StreamSpec
from .records import RunFacts, Scene

log = logging.getLogger(__name__)
BALLAST_BYTES = 256 * 1024  # freed when the disk is full, so that the final manifest still fits


def now() -> str:
    """The manifest's clock: UTC, ISO 8601, to the second."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def new_run_dir(parent: str | Path, name: str) -> Path:
    """A fresh folder ``parent/name-YYYYmmdd-HHMMSS[-k]``; existing folders are never reused."""
    parent = Path(parent)
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name)[:80] or "run"
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        for k in range(1000):
            path = parent / (f"{safe}-{stamp}" + (f"-{k}" if k else ""))
            try:
                path.mkdir()
                return path
            except FileExistsError:
                continue
    except OSError as exc:
        raise RunFolderError(f"{parent}: cannot create a run folder there: {exc.strerror or exc}") from None
    raise RunFolderError(f"{parent}: cannot create a new run folder (1000 folders named {safe}-{stamp}-*)")


def replace_file(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (a temporary file, then a rename): readers see the
    old file or the new one, never half of one."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, path)  # atomic: a reader never sees half a file
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_json(path: Path, data: dict) -> None:
    replace_file(path, (json.dumps(data, indent=2, allow_nan=False) + "\n").encode())


_SAFE_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml's when PyYAML has it: 10x faster


def write_yaml(path: Path, data) -> None:
    replace_file(path, yaml.dump(data, Dumper=_SAFE_DUMPER, sort_keys=False, allow_unicode=True).encode())


def csv_bytes(header: list[str], columns: np.ndarray) -> bytes:
    """Columns as the shortest text that reads back to the same double (repr), so that the CSV
    equals the stream bit for bit and reads 0.05, not 0.050000000000000003."""
    lines = [",".join(header)]
    for row in np.atleast_2d(columns).tolist():
        lines.append(",".join(map(exact, row)))
    return ("\n".join(lines) + "\n").encode()


def _disk_error(exc: OSError, path: Path) -> RunFolderError:
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return DiskFullError(f"{path}: the disk is full ({exc.strerror})")
    return RunFolderError(f"{path}: cannot write: {exc.strerror or exc}")


class _DeferredSignals:
    """SIGINT, SIGTERM and SIGHUP held back while the folder's final files are written."""

    SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))

    def __init__(self):
        self.received: int | None = None
        self._previous: dict = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._note)
        return self

    def _note(self, signum, frame):
        self.received = signum

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        return False


class RunWriter:
    """One run folder being written.

    ``create`` writes the manifest (status running), the configuration and the scene; ``state``
    and ``step`` append one row to each of their streams; ``finish`` writes the exports, the
    summary and the final manifest.
    """

    def __init__(self, path: Path, manifest: dict, streams: dict[str, StreamSpec], exports: bool = True):
        self.path = path
        self.exports = exports  # the CSV copies of the streams (store: full); hqpbench export writes them later
        self.manifest = manifest
        self.streams = streams
        self._files = {}
        self._pending: dict[str, list[bytes]] = {name: [] for name in streams}
        self._pending_steps = 0
        self._last_flush = time.monotonic()
        self.summary: dict = {}  # summary.json, once the run has ended
        self.states = 0  # rows appended to the state streams
        self.steps = 0  # rows appended to the step streams
        self._flushed = (0, 0)  # (states, steps) on disk
        self.finished = False

    @classmethod
    def create(cls, parent: str | Path, name: str, software: dict, facts: RunFacts, config, overrides: list[str],
               streams: dict[str, StreamSpec], scene: Scene, store: str = "full") -> RunWriter:
        """``software``: the versions and the command (``experiment.manifest.software``);
        ``facts``: the run's own; the writer adds the format version, the status and the times,
        its pid and host and the stream index. ``store``: ``full`` (the streams and their CSV
        copies) or ``series`` (the streams only)."""
        if store not in ("full", "series"):
            raise ValueError(f"store {store!r}: a run writes full or series")
        path = new_run_dir(parent, name)
        manifest = {"format_version": FORMAT_VERSION, **software, "started": now(), "ended": None,
                    "status": "running", "error": None, **facts.as_dict(), "pid": os.getpid(),
                    "host": socket.gethostname(), "series": {n: s.as_dict() for n, s in streams.items()},
                    "files": None, "store": store}
        writer = cls(path, manifest, streams, exports=store == "full")
        try:
            (path / "series").mkdir()
            write_yaml(path / "config.yaml", config)
            write_yaml(path / "overrides.yaml", overrides)
            write_json(path / "scene.json", scene.as_dict())
            with open(path / ".ballast", "wb") as f:
                f.write(b"\0" * BALLAST_BYTES)
            for stream in streams.values():
                writer._files[stream.name] = open(path / stream.file, "ab", buffering=0)
            (path / "heartbeat").write_bytes(b"")
            write_json(path / "manifest.json", manifest)
        except OSError as exc:
            writer._close_files()
            raise _disk_error(exc, path) from None
        return writer

    # -- appending -----------------------------------------------------------------------------
    def _append(self, kind: str, rows: dict[str, np.ndarray]) -> None:
        for name, values in rows.items():
            if hasattr(values, "as_row"):  # a record of records.py: its fields in the stream's column order
                values = values.as_row()
            spec = self.streams[name]
            if spec.rows != kind:
                raise ValueError(f"stream {name} has {spec.rows} rows, not {kind} rows")
            row = np.ascontiguousarray(values, dtype=spec.dtype).reshape(-1)
            if len(row) != spec.width:
                raise ValueError(f"stream {name}: {len(row)} values for a row of {spec.width}")
            self._pending[name].append(row.tobytes())

    def state(self, **rows: np.ndarray) -> None:
        """One row of every state stream (q_k, residuals, margins, poses)."""
        self._append("state", rows)
        self.states += 1

    def step(self, **rows: np.ndarray) -> None:
        """One row of every step stream (qdot_k, levels, timing); flushes when due."""
        self._append("step", rows)
        self.steps += 1
        self._pending_steps += 1
        if self._pending_steps >= FLUSH_STEPS or time.monotonic() - self._last_flush >= FLUSH_SECONDS:
            # a signal that lands between a stream's write and the next would leave the streams
            # unequal: held back until the flush is done, then delivered to the run's handler
            with _DeferredSignals() as deferred:
                self.flush()
            if deferred.received is not None:
                signal.raise_signal(deferred.received)

    def flush(self) -> None:
        """Hand every pending row to the operating system (it survives the process), touch the heartbeat.

        If the disk refuses a write, every stream is cut back to the last flush, so that the
        folder always holds whole, equally long rows, and ``DiskFullError`` is raised.
        """
        whole = {"state": self.states - self._flushed[0], "step": self.steps - self._flushed[1]}
        try:
            for name, chunks in self._pending.items():
                # a row beyond the count belongs to a record that a signal cut short (some of its
                # streams appended, the count not yet raised): not written, so the rows stay equal
                del chunks[whole[self.streams[name].rows]:]
                if chunks:
                    data = b"".join(chunks)
                    chunks.clear()
                    view = memoryview(data)
                    while view:  # a raw file may take part of a write
                        view = view[self._files[name].write(view):]
            os.utime(self.path / "heartbeat")
        except OSError as exc:
            self._roll_back()
            raise _disk_error(exc, self.path) from None
        self._pending_steps = 0
        self._flushed = (self.states, self.steps)
        self._last_flush = time.monotonic()

    def _roll_back(self) -> None:
        for chunks in self._pending.values():
            chunks.clear()
        self.states, self.steps = self._flushed
        for spec in self.streams.values():
            rows = self.states if spec.rows == "state" else self.steps
            width = spec.width * np.dtype(spec.dtype).itemsize
            with contextlib.suppress(OSError):
                os.truncate(self.path / spec.file, rows * width)

    def _close_files(self) -> None:
        for f in self._files.values():
            with contextlib.suppress(OSError):
                f.close()
        self._files.clear()

    # -- ending --------------------------------------------------------------------------------
    def finish(self, status: str, error: str | None, summary_of) -> int | None:
        """Write the exports, ``summary_of(RunFolder)`` as summary.json and the final manifest.

        SIGINT, SIGTERM and SIGHUP are held back meanwhile; the one received, if any, is
        returned so that the caller can act on it once the folder is whole. A full disk here
        still leaves a readable folder: the ballast is freed for the manifest, and the streams
        are the data.
        """
        from .reader import RunFolder

        with _DeferredSignals() as deferred:
            notes = []
            try:
                self.flush()
            except RunFolderError as exc:
                status, error = "failed", _joined(error, str(exc))
            self._close_files()
            self.manifest["steps_completed"] = self.steps
            try:
                run = RunFolder.open(self.path, verify=False)
                if self.exports:
                    self._write_exports(run)
                self.summary = _finite(summary_of(run, status))
                write_json(self.path / "summary.json", self.summary)
            except OSError as exc:
                status, error = "failed", _joined(error, str(_disk_error(exc, self.path)))
                notes.append("exports not written")
            except RunFolderError as exc:
                status, error = "failed", _joined(error, str(exc))
            with contextlib.suppress(OSError):
                (self.path / ".ballast").unlink()
            self.manifest.update(status=status, error=error, files=self._file_table())
            if notes:
                self.manifest["notes"] = notes
            self.manifest["ended"] = now()
            try:
                write_json(self.path / "manifest.json", self.manifest)
            except OSError as exc:
                log.error("%s: the final manifest could not be written (%s); readers will call the run crashed",
                          self.path, exc)
            else:  # an ended run needs no liveness sign (readers look at it only while "running")
                with contextlib.suppress(OSError):
                    (self.path / "heartbeat").unlink()
            self.finished = True
        return deferred.received

    def _write_exports(self, run) -> None:
        for name in CSV_EXPORTS:
            series = run.series(name)
            replace_file(self.path / f"{name}.csv", csv_bytes(series.header, series.data))

    def _file_table(self) -> dict:
        names = ["config.yaml", "overrides.yaml", "scene.json", "summary.json", FAILED_STEP]
        names += [spec.file for spec in self.streams.values()] + [f"{n}.csv" for n in CSV_EXPORTS]
        table = {}
        for name in names:
            path = self.path / name
            if path.is_file():
                table[name] = {"bytes": path.stat().st_size, "sha256": sha256_file(path)}
        return table

    def failed_step(self, document: dict) -> Path | None:
        """Write the stack of the step that failed (``FAILED_STEP``); None when the disk refused it
        (logged: the run's own record comes first)."""
        path = self.path / FAILED_STEP
        try:
            replace_file(path, json.dumps(document).encode())
        except OSError as exc:
            log.error("%s: the failed step's stack was not written (%s)", path, exc)
            return None
        return path

    def abandon(self) -> None:
        """Close the streams without ending the run (tests simulate a crash with it)."""
        self._close_files()


def _joined(first: str | None, second: str) -> str:
    return second if not first else f"{first}; {second}"


def _finite(value):
    """JSON without NaN or infinity: non-finite floats become null."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def export_csv(path: str | Path) -> list[Path]:
    """Write the CSV copies of an ended run folder's streams (a ``store: series`` folder gets what
    ``store: full`` would have written) and record them in its manifest; returns the files."""
    from .reader import RunFolder

    run = RunFolder.open(path)
    if not run.ended:
        raise RunFolderError(f"{run.path}: the run is {run.status}; export an ended run")
    written = []
    for name in CSV_EXPORTS:
        series = run.series(name)
        target = run.path / f"{name}.csv"
        replace_file(target, csv_bytes(series.header, series.data))
        written.append(target)
    manifest = dict(run.manifest)
    files = dict(manifest.get("files") or {})
    files.update({p.name: {"bytes": p.stat().st_size, "sha256": sha256_file(p)} for p in written})
    manifest.update(files=files, store="full")
    write_json(run.path / "manifest.json", manifest)
    return written


KEEP_FOR_METRICS = ("manifest.json", "summary.json", "config.yaml", "overrides.yaml")


def keep_metrics_only(path: str | Path) -> None:
    """Reduce an ended run folder to what ``store: metrics`` keeps: its manifest, summary and
    configuration (the study's results row holds its metrics); the manifest says so, and
    readers then refuse it in one line instead of failing on missing streams."""
    import shutil

    path = Path(path)
    manifest = json.loads((path / "manifest.json").read_text())
    for entry in path.iterdir():
        if entry.name in KEEP_FOR_METRICS:
            continue
        if entry.is_dir():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
    files = {k: v for k, v in (manifest.get("files") or {}).items() if k in KEEP_FOR_METRICS}
    manifest.update(files=files, store="metrics")
    write_json(path / "manifest.json", manifest)
