"""The sweep (or tuning) folder: a manifest, one ordinary run folder per variant, the results.

Layout::

    SWEEP/manifest.json     kind, name, the file as read, base experiment, engine, software
                            versions, status (running, completed, interrupted, failed), counts
    SWEEP/sweep.yaml        the sweep or tuning file as read (tune.yaml for a tuning)
    SWEEP/results.jsonl     one line per finished variant, appended as it finishes: the durable
                            record (a kill loses at most the variants still running)
    SWEEP/results.csv       the table: variant, id, status, parameters, metrics, steps, seconds,
                            run, error; rewritten (atomically) at most every TABLE_SECONDS and at
                            the end, from results.jsonl
    SWEEP/runs/ID/NAME-...  the run folder of variant ID (ID = v0007-<digest>)
    SWEEP/figures/          metrics against parameters

A variant's digest is the SHA-256 of its resolved experiment document and of hqpbench's source
digest: ``--resume`` reruns exactly the variants whose digest has no completed row.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import time
from pathlib import Path

from ..exceptions import RunFolderError
from ..experiment.manifest import package_versions, software, source_digest
from ..experiment.overrides import apply_overrides
from ..numtext import exact
from ..run_folder import new_run_dir, now, replace_file, write_json, write_yaml
from ..yamlio import read_yaml

TABLE_SECONDS = 2.0
STUDY_PACKAGES = ("optuna", "dask", "distributed")


class Digests:
    """Variant digests: resolved document (base + fixed + values) and the source digest."""

    def __init__(self, spec):
        self.spec = spec
        self.raw = read_yaml(spec.experiment)
        self.source = source_digest()

    def __call__(self, values: dict) -> str:
        doc = apply_overrides(self.raw, [*self.spec.fixed, *values.items()], self.spec.experiment)
        text = json.dumps({"experiment": doc, "source": self.source}, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


LOCK_FILE = ".writer.lock"


class WriterLock:
    """One writer per study folder: an OS lock (flock) on ``.writer.lock``, which the kernel
    releases when the process dies (a kill -9 leaves nothing to clean). The file names the
    holder (pid, host, since) for the refusal message; readers never take it."""

    def __init__(self, folder: Path):
        import fcntl
        import os
        import socket

        self.path = Path(folder) / LOCK_FILE
        self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = json.loads(self.path.read_text() or "{}")
            except (OSError, ValueError):
                holder = {}
            os.close(self._fd)
            self._fd = None
            raise RunFolderError(f"{folder}: another process writes this folder (pid {holder.get('pid', '?')} on "
                                 f"{holder.get('host', '?')}, since {holder.get('since', '?')}); wait for it or "
                                 "stop it, then --resume") from None
        info = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "since": now()}).encode()
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, info, 0)

    def release(self) -> None:
        import fcntl
        import os

        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


class StudyFolder:
    def __init__(self, path: Path, manifest: dict):
        self.path, self.manifest = path, manifest
        self.rows: dict[str, dict] = {}  # id -> row (the last one recorded)
        self._last_table = 0.0
        self._log = None
        self._lock: WriterLock | None = None
        self._completed: dict[str, dict] | None = None  # digest -> completed row, built when first asked

    def release(self) -> None:
        """Let another writer in (the end of a run_sweep or run_tune, whatever its outcome)."""
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    # -- creating and reopening ------------------------------------------------------------------
    @classmethod
    def create(cls, spec, engine: dict, command: list[str] | None, total: int, parent=None) -> StudyFolder:
        path = new_run_dir(parent or spec.output_dir, spec.name)
        manifest = software(command)
        manifest.update(started=now(), ended=None, status="running", error=None, kind=spec.kind, study_format=1,
                        name=spec.name, description=spec.description,
                        file=str(Path(spec.path).resolve()), experiment=spec.experiment, engine=engine,
                        study_packages=package_versions(STUDY_PACKAGES), variants=total, counts={}, resumed=[])
        folder = cls(path, manifest)
        folder._lock = WriterLock(path)
        (path / "runs").mkdir()
        write_yaml(path / f"{spec.kind}.yaml", spec.data)
        folder.write_manifest()
        return folder

    @classmethod
    def reopen(cls, path: str | Path, spec, engine: dict, command: list[str] | None) -> StudyFolder:
        path = Path(path)
        try:
            manifest = json.loads((path / "manifest.json").read_text())
        except (OSError, ValueError) as exc:
            raise RunFolderError(f"{path}: not a {spec.kind} folder to resume ({exc})") from None
        if not isinstance(manifest, dict) or manifest.get("kind") != spec.kind:
            raise RunFolderError(f"{path}: not a {spec.kind} folder (its manifest says kind "
                                 f"{manifest.get('kind') if isinstance(manifest, dict) else None!r})")
        folder = cls(path, manifest)
        folder._lock = WriterLock(path)  # before anything is changed: a second writer is refused here
        manifest = folder.manifest = json.loads((path / "manifest.json").read_text())  # as the holder left it
        folder._cut_partial_line()
        folder.rows = folder.read_rows()
        manifest.setdefault("resumed", []).append({"at": now(), "engine": engine, "command": command})
        manifest.update(status="running", ended=None, engine=engine)
        (path / "runs").mkdir(exist_ok=True)
        folder.write_manifest()
        return folder

    def _cut_partial_line(self) -> None:
        """A kill mid-write leaves a last line cut: drop it (that variant reruns)."""
        from ..jsonl import drop_cut_line

        drop_cut_line(self.path / "results.jsonl")

    def read_rows(self) -> dict[str, dict]:
        rows = {}
        try:
            text = (self.path / "results.jsonl").read_text()
        except FileNotFoundError:
            return rows
        for line in text.splitlines():
            try:
                row = json.loads(line)
            except ValueError:
                continue  # the last line of a killed sweep may be cut: that variant reruns
            if isinstance(row, dict) and isinstance(row.get("id"), str):
                rows[row["id"]] = row
        return rows

    def completed(self, digest: str) -> dict | None:
        """The completed row of a variant with this digest, if any (an index: a resume of
        10,000 variants asks 10,000 times)."""
        if self._completed is None:
            self._completed = {row.get("digest"): row for row in self.rows.values() if row.get("status") == "completed"}
        return self._completed.get(digest)

    # -- recording -------------------------------------------------------------------------------
    def record(self, row: dict) -> None:
        row = {k: (_clean(v) if not isinstance(v, dict) else {a: _clean(b) for a, b in v.items()})
               for k, v in row.items()}
        self.rows[row["id"]] = row
        if self._completed is not None and row.get("status") == "completed":
            self._completed[row.get("digest")] = row
        if self._log is None:
            self._log = open(self.path / "results.jsonl", "a", buffering=1)
        self._log.write(json.dumps(row, allow_nan=False) + "\n")
        self._log.flush()

    def write_table(self, params: list[str], metrics: list[str], force: bool = False) -> None:
        if not force and time.monotonic() - self._last_table < TABLE_SECONDS:
            return
        self._last_table = time.monotonic()
        header = ["variant", "id", "status", *params, *metrics, "steps", "seconds", "run", "error"]
        buf = io.StringIO()
        out = csv.writer(buf, lineterminator="\n")
        out.writerow(header)
        for row in sorted(self.rows.values(), key=lambda r: (r.get("variant", 0), r["id"])):
            values = row.get("params", {})
            found = row.get("metrics", {})
            error = (row.get("error") or "").splitlines()
            out.writerow([row.get("variant"), row["id"], row.get("status"),
                          *[_cell(values.get(p)) for p in params], *[_cell(found.get(m)) for m in metrics],
                          row.get("steps"), _cell(row.get("seconds")), row.get("run") or "",
                          error[0] if error else ""])
        replace_file(self.path / "results.csv", buf.getvalue().encode())
        if force:  # at the end (and on an interruption): Parquet too, when pyarrow is installed
            from .tables import write_parquet

            write_parquet(self.path, params, metrics)

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for row in self.rows.values():
            out[row["status"]] = out.get(row["status"], 0) + 1
        return out

    def write_manifest(self) -> None:
        write_json(self.path / "manifest.json", self.manifest)

    def finish(self, status: str, extra: dict | None = None) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None
        self.manifest.update(status=status, ended=now(), counts=self.counts(), **(extra or {}))
        self.write_manifest()


def _cell(value):
    if value is None:
        return "nan"
    if isinstance(value, float):
        return exact(value)
    return value
