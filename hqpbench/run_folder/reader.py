"""Reading a run folder: the one reader every part of hqpbench (and a user's script) goes through.

``RunFolder.open(path)`` checks the manifest, the configuration and, for an ended run, the size
and SHA-256 of every data file the manifest lists; every problem is a ``RunFolderError`` naming
the file and what is wrong. A folder whose writer died is read up to its last complete step.
"""

from __future__ import annotations

import json
import os
import socket
import time
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import yaml

from ..exceptions import RunFolderError
from ..numtext import step_times
from .checksum import sha256_file
from .format import ENDED, MAX_MANIFEST_BYTES, READABLE_VERSIONS, STALE_SECONDS, STATUSES, StreamSpec
from .records import Manifest, Scene

VERIFY_LIMIT_BYTES = 256 * 2**20  # above this total the checksums are skipped (sizes still checked)
MAKE_ONE = "`hqpbench run EXPERIMENT.yaml` makes one"
# NaN is a documented value in these columns only (a margin that does not apply)
# nan where a value does not exist: a margin where a task does not apply, a level's worst margin
# without inequality rows, the measured q of the cycle at which a closed loop stopped
NAN_ALLOWED = {"margins": lambda column: True, "levels": lambda column: column.startswith("worst_margin:"),
               "measured": lambda column: True}
V1_FILES = {"q": "q.csv", "qdot": "qdot.csv", "tasks": "tasks.csv", "levels": "levels.csv", "timing": "timing.csv"}
V1_ROWS = {"q": "state", "tasks": "state", "qdot": "step", "levels": "step", "timing": "step"}


@dataclass(frozen=True)
class Series:
    """Named columns of one series: ``t`` [s] (``step`` for timing) first, then the stream's columns."""

    header: list[str]
    data: np.ndarray  # (rows, len(header))

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.header.index(name)]
        except ValueError:
            raise RunFolderError(f"no column {name!r}; columns: {', '.join(self.header)}") from None

    def __len__(self) -> int:
        return len(self.data)


# libyaml's safe loader when PyYAML has it: the same documents, 10x faster than pure Python
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _Unparsable(Exception):
    """The reason a document's text is not valid JSON or YAML."""


def _json(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise _Unparsable(f"not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    except RecursionError:
        raise _Unparsable("nested too deeply") from None


def _yaml(text: str):
    try:
        return yaml.load(text, Loader=_SAFE_LOADER)  # noqa: S506 - a safe loader: no object is built
    except (yaml.YAMLError, RecursionError) as exc:
        mark = getattr(exc, "problem_mark", None)
        raise _Unparsable(f"not valid YAML{f' (line {mark.line + 1})' if mark is not None else ''}") from None


def _read_mapping(path: Path, what: str, parse, kind: str) -> dict:
    """A small document of the folder (manifest, summary, scene, configuration) as a dict;
    every problem is one RunFolderError naming the file."""
    try:
        if path.stat().st_size > MAX_MANIFEST_BYTES:
            raise RunFolderError(f"{path}: {path.stat().st_size} bytes; a {what} is a few kB, this is not one")
        data = parse(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise RunFolderError(f"{path.parent}: missing {path.name}; the folder is incomplete. {MAKE_ONE}") from None
    except UnicodeDecodeError as exc:
        raise RunFolderError(f"{path}: not UTF-8 text (byte {exc.start}); the {what} is damaged") from None
    except _Unparsable as exc:
        raise RunFolderError(f"{path}: {exc}; the {what} is damaged") from None
    except OSError as exc:
        raise RunFolderError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if not isinstance(data, dict):
        raise RunFolderError(f"{path}: expected {kind}, got {type(data).__name__}; the {what} is damaged")
    return data


def _load_json_object(path: Path, what: str) -> dict:
    return _read_mapping(path, what, _json, "a JSON object")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True
    return True


def read_csv(path: Path, max_bytes: int = 2**31) -> tuple[list[str], np.ndarray]:
    """(header, (rows, columns) float array) of a series CSV; every defect names the file and line."""
    try:
        raw = path.read_bytes() if path.stat().st_size <= max_bytes else None
    except FileNotFoundError:
        raise RunFolderError(f"{path.parent}: missing {path.name}; the folder is incomplete. {MAKE_ONE}") from None
    except OSError as exc:
        raise RunFolderError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if raw is None:
        raise RunFolderError(f"{path}: larger than {max_bytes} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RunFolderError(f"{path}: not UTF-8 text (byte {exc.start}); the file is damaged") from None
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    if not lines or not lines[0].strip():
        raise RunFolderError(f"{path}: empty; expected a header line of column names")
    header = lines[0].split(",")
    rows = np.empty((len(lines) - 1, len(header)))
    for i, line in enumerate(lines[1:]):
        cells = line.split(",")
        if len(cells) != len(header):
            raise RunFolderError(f"{path}: line {i + 2} has {len(cells)} values, the header names "
                                 f"{len(header)} columns; the file is damaged (cut short?)")
        try:
            rows[i] = [float(c) for c in cells]
        except ValueError:
            bad = next(c for c in cells if not _is_float(c))
            raise RunFolderError(f"{path}: line {i + 2}: {bad[:40]!r} is not a number; the file is damaged") from None
    return header, rows


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


class RunFolder:
    """A run folder, opened for reading.

    Attributes:
        path: The folder.
        manifest: manifest.json as a dict.
        status: completed, failed, interrupted, running, or crashed (running, writer gone).
        status_note: Why a folder is called crashed or still running, for the screen; else None.
        steps: Solved steps that can be read (complete rows in every step stream).
        states: Configurations that can be read (steps or steps + 1).
    """

    def __init__(self, path: Path, manifest: dict, config: dict, verify: bool):
        self.path = path
        self.manifest = manifest
        self.config = config
        self.version = manifest["format_version"]
        self.status, self.status_note = self._effective_status()
        if self.version >= 2:
            self.streams = self._stream_index()
        else:
            self.streams = {name: StreamSpec(name, "<f8", (), rows) for name, rows in V1_ROWS.items()}
        if verify:
            self.verify(checksums=True)
        self.steps, self.states = self._row_counts()

    @classmethod
    def open(cls, path: str | Path, verify: bool = True) -> RunFolder:
        """Open and check a run folder; ``verify`` also checks the sizes and checksums of an ended run."""
        path = Path(path)
        if not path.is_dir():
            raise RunFolderError(f"{path}: no such run folder; {MAKE_ONE}")
        manifest = _load_json_object(path / "manifest.json", "manifest")
        version = manifest.get("format_version")
        if type(version) is not int or version not in READABLE_VERSIONS:
            raise RunFolderError(f"{path / 'manifest.json'}: run folder format {version!r}; this hqpbench reads "
                                 f"formats {', '.join(map(str, READABLE_VERSIONS))}")
        if manifest.get("store") == "metrics":
            raise RunFolderError(f"{path}: kept with store: metrics (its manifest, summary and configuration only; "
                                 "its study's results row has the metrics): nothing to read the steps from; rerun "
                                 "the study with store: series to keep them")
        if manifest.get("status") not in STATUSES:
            raise RunFolderError(f"{path / 'manifest.json'}: status {manifest.get('status')!r}; valid: "
                                 f"{', '.join(STATUSES)}")
        dt = manifest.get("dt")
        if type(dt) not in (int, float) or not np.isfinite(dt) or dt <= 0:
            raise RunFolderError(f"{path / 'manifest.json'}: dt {dt!r}; expected a number > 0 [s]")
        if version == 1:
            for name in ("config.yaml", *V1_FILES.values()):
                if not (path / name).is_file():
                    raise RunFolderError(f"{path}: missing {name}; the folder is incomplete. Rerun the experiment "
                                         f"with `hqpbench run EXPERIMENT.yaml` to make a complete run folder")
        return cls(path, manifest, _read_config(path / "config.yaml"), verify)

    # -- identity and status -------------------------------------------------------------------
    @property
    def name(self) -> str:
        name = self.manifest.get("name")
        return name if isinstance(name, str) and name else self.path.name

    @property
    def dt(self) -> float:
        return float(self.manifest["dt"])

    @property
    def ended(self) -> bool:
        return self.status in ENDED

    def _effective_status(self) -> tuple[str, str | None]:
        status = self.manifest["status"]
        if status != "running":
            return status, None
        if self.version == 1:
            raise RunFolderError(f"{self.path}: the run is still running or was killed before it wrote its series "
                                 "(format 1, manifest status 'running'); nothing can be read from it")
        pid, host = self.manifest.get("pid"), self.manifest.get("host")
        if host == socket.gethostname() and type(pid) is int and not _pid_alive(pid):
            return "crashed", f"its writer (pid {pid}) is gone"
        try:
            age = time.time() - (self.path / "heartbeat").stat().st_mtime
        except OSError:
            return "crashed", "it has no heartbeat file"
        if age > STALE_SECONDS:
            return "crashed", f"its heartbeat is {age:.0f} s old"
        return "running", "its writer is still running"

    def describe(self) -> str | None:
        """One line for the screen when the folder is not an ended run, else None."""
        if self.status_note is None:
            return None
        return (f"{self.path}: status {self.status} ({self.status_note}); reading its {self.steps} complete "
                f"steps")

    # -- the index and the row counts ----------------------------------------------------------
    def _stream_index(self) -> dict[str, StreamSpec]:
        where = self.path / "manifest.json"
        index = self.manifest.get("series")
        if not isinstance(index, dict):
            raise RunFolderError(f"{where}: no series index (format 2 needs one); the manifest is damaged")
        streams = {}
        for name, entry in index.items():
            ok = (isinstance(entry, dict) and entry.get("dtype") in ("<f8", "<f4") and entry.get("rows") in
                  ("state", "step") and isinstance(entry.get("columns"), list)
                  and all(isinstance(c, str) for c in entry["columns"]) and entry.get("file") == f"series/{name}.bin")
            layout = entry.get("layout") if isinstance(entry, dict) else None
            if layout is not None and not (isinstance(layout, dict) and type(layout.get("width")) is int
                                           and layout["width"] > 0):
                ok = False
            if not ok:
                raise RunFolderError(f"{where}: series.{name}: expected file series/{name}.bin, dtype <f8 or <f4, "
                                     "rows state or step and a list of column names; the manifest is damaged")
            streams[name] = StreamSpec(name, entry["dtype"], tuple(entry["columns"]), entry["rows"], layout)
        for required in ("q", "qdot", "tasks", "levels", "timing"):
            if required not in streams:
                raise RunFolderError(f"{where}: the series index has no {required}; the manifest is damaged")
        return streams

    def _stream_rows(self, spec: StreamSpec) -> tuple[int, int]:
        """(whole rows, leftover bytes) of a stream file."""
        path = self.path / spec.file
        try:
            size = path.stat().st_size
        except FileNotFoundError:
            raise RunFolderError(f"{self.path}: missing {spec.file}; the folder is incomplete") from None
        width = max(1, spec.width) * np.dtype(spec.dtype).itemsize
        return (size // width if spec.width else -1), size % width

    def _row_counts(self) -> tuple[int, int]:
        if self.version == 1:
            return self._v1_counts()
        counts = {name: self._stream_rows(spec) for name, spec in self.streams.items()}
        whole = {name: rows for name, (rows, _) in counts.items() if rows >= 0}  # -1: no columns
        steps = min(whole[n] for n, s in self.streams.items() if s.rows == "step" and n in whole)
        states = min((whole[n] for n, s in self.streams.items() if s.rows == "state" and n in whole),
                     default=steps + 1)
        states = min(states, steps + 1)
        steps = min(steps, states)
        if self.ended:
            expected = self.manifest.get("steps_completed")
            if type(expected) is not int or expected < 0:
                raise RunFolderError(f"{self.path / 'manifest.json'}: steps_completed {expected!r}; expected a "
                                     "count >= 0; the manifest is damaged")
            for name, (rows, leftover) in counts.items():
                spec = self.streams[name]
                allowed = (expected,) if spec.rows == "step" else (expected, expected + 1)
                if leftover or (rows >= 0 and rows not in allowed):
                    raise RunFolderError(f"{self.path / spec.file}: {rows} rows and {leftover} bytes over, the "
                                         f"manifest says {expected} steps completed; the file is damaged")
        return steps, states

    def _v1_counts(self) -> tuple[int, int]:
        steps = len(self._v1("qdot")[1])
        states = len(self._v1("q")[1])
        return steps, states

    def _v1(self, name: str):
        cache = self.__dict__.setdefault("_v1_cache", {})
        if name not in cache:
            cache[name] = read_csv(self.path / V1_FILES[name])
        return cache[name]

    # -- checks --------------------------------------------------------------------------------
    def verify(self, checksums: bool = True) -> None:
        """For an ended run: every file the manifest lists is there with its size and SHA-256."""
        table = self.manifest.get("files")
        if not self.ended or not isinstance(table, dict):
            return
        total = 0
        for name, entry in table.items():
            path = self.path / name
            if not path.is_file():
                raise RunFolderError(f"{self.path}: missing {name}, listed in the manifest; the folder is incomplete")
            size = path.stat().st_size
            if not isinstance(entry, dict) or size != entry.get("bytes"):
                raise RunFolderError(f"{path}: {size} bytes, the manifest says {entry.get('bytes')!r}; the file was "
                                     "changed or cut after the run ended")
            total += size
        if checksums and total <= VERIFY_LIMIT_BYTES:
            for name, entry in table.items():
                if sha256_file(self.path / name) != entry.get("sha256"):
                    raise RunFolderError(f"{self.path / name}: its SHA-256 differs from the manifest's; the file "
                                         "was changed after the run ended")

    # -- series --------------------------------------------------------------------------------
    def _raw(self, name: str) -> np.ndarray:
        spec = self.streams[name]
        rows = self.states if spec.rows == "state" else self.steps
        width = spec.width
        if width == 0:
            return np.zeros((rows, 0))
        path = self.path / spec.file
        try:
            data = np.fromfile(path, dtype=spec.dtype, count=rows * width)
        except OSError as exc:
            raise RunFolderError(f"{path}: cannot read: {exc.strerror or exc}") from None
        if data.size != rows * width:
            raise RunFolderError(f"{path}: shorter than its {rows} rows; the file is damaged")
        return data.reshape(rows, width)

    def _check_values(self, name: str, header: list[str], data: np.ndarray, where: str) -> None:
        bad = ~np.isfinite(data)
        if not bad.any():
            return
        allowed = NAN_ALLOWED.get(name)
        if allowed is not None:
            nan_ok = np.array([allowed(c) for c in header])
            bad &= ~(np.isnan(data) & nan_ok[None, :])
        if bad.any():
            row, col = (int(v) for v in np.argwhere(bad)[0])
            raise RunFolderError(f"{where}: row {row}, column {header[col]!r} is {float(data[row, col])}, not a finite "
                                 "number; the file is damaged")

    def series(self, name: str) -> Series:
        """One series with its time column first: q, qdot, tasks, margins, levels, timing."""
        if name not in self.streams:
            if name == "margins":  # format 1 has no margins
                return Series(["t"], step_times(self.states, self.dt)[:, None])
            raise RunFolderError(f"{self.path}: no series {name!r}; series: {', '.join(self.streams)}")
        cache = self.__dict__.setdefault("_series_cache", {})
        if name in cache:
            return cache[name]
        if self.version == 1:
            header, data = self._v1(name)
            data = data[: self.states if V1_ROWS[name] == "state" else self.steps]
            self._check_values(name, header, data, str(self.path / V1_FILES[name]))
            series = Series(header, data)
        else:
            spec = self.streams[name]
            raw = self._raw(name).astype(float)
            self._check_values(name, list(spec.columns), raw, str(self.path / spec.file))
            first = ("step", np.arange(len(raw))) if name == "timing" else ("t", step_times(len(raw), self.dt))
            series = Series([first[0], *spec.columns], np.c_[first[1].astype(float), raw])
        cache[name] = series
        return series

    q = property(lambda self: self.series("q"))
    qdot = property(lambda self: self.series("qdot"))
    tasks = property(lambda self: self.series("tasks"))
    margins = property(lambda self: self.series("margins"))
    levels = property(lambda self: self.series("levels"))
    timing = property(lambda self: self.series("timing"))

    # -- what readers draw ---------------------------------------------------------------------
    @cached_property
    def scene(self) -> Scene | None:
        """scene.json (shapes, obstacles, targets, frames, pairs...), or None for a format-1 folder."""
        if self.version == 1:
            return None
        path = self.path / "scene.json"
        return Scene.from_dict(_load_json_object(path, "scene"), path)

    @cached_property
    def record(self) -> Manifest:
        """The manifest's fields readers use, typed (``manifest`` is the whole document)."""
        return Manifest.from_dict(self.manifest, self.path / "manifest.json")

    def poses(self, name: str) -> tuple[list[str], np.ndarray]:
        """Names and (states, count, 7) world poses (x, y, z, qx, qy, qz, qw) of ``shapes`` or ``frames``."""
        if self.version == 1 or name not in self.streams:
            raise RunFolderError(f"{self.path}: format {self.version} has no recorded {name} poses; rerun the "
                                 "experiment with this hqpbench to record them")
        spec = self.streams[name]
        raw = self._raw(name)
        self._check_values(name, list(spec.columns), raw, str(self.path / spec.file))
        names = [c.rsplit(":", 1)[0] for c in spec.columns[::7]]
        return names, raw.reshape(len(raw), len(names), 7).astype(float)

    def pairs(self) -> tuple[list[str], np.ndarray]:
        """Names (``task:A|B``) and (states, pairs, 7) distance and closest points (d, a xyz, b xyz)
        of every collision pair; no names and an empty array for a run without them (older runs,
        runs without a collision task)."""
        spec = self.streams.get("pairs") if self.version != 1 else None
        if spec is None:
            return [], np.zeros((len(self.q.data), 0, 7))
        raw = self._raw("pairs")
        self._check_values("pairs", list(spec.columns), raw, str(self.path / spec.file))
        names = [c.rsplit(":", 1)[0] for c in spec.columns[::7]]
        return names, raw.reshape(len(raw), len(names), 7).astype(float)

    def stacks(self) -> tuple[int, list[list[dict]]]:
        """(n, per step the levels {name, rho, A, b, C, d}) of a run made with --record-stacks."""
        spec = self.streams.get("stacks")
        if spec is None or spec.layout is None:
            raise RunFolderError(f"{self.path}: no recorded stacks; run the experiment with --record-stacks")
        raw = self._raw("stacks")
        self._check_values("stacks", ["stacks"] * raw.shape[1], raw, str(self.path / spec.file))
        n = int(spec.layout["n"])
        steps = []
        for row in raw:
            levels, at = [], 0
            for entry in spec.layout["levels"]:
                m_eq, m_in = entry["m_eq"], entry["m_in"]
                parts = []
                for size in (m_eq * n, m_eq, m_in * n, m_in):
                    parts.append(row[at:at + size])
                    at += size
                levels.append({"name": entry["name"], "rho": entry["rho"], "A": parts[0].reshape(m_eq, n),
                               "b": parts[1], "C": parts[2].reshape(m_in, n), "d": parts[3]})
            steps.append(levels)
        return n, steps

    @cached_property
    def summary(self) -> dict | None:
        path = self.path / "summary.json"
        return _load_json_object(path, "summary") if path.is_file() else None


def _read_config(path: Path) -> dict:
    return _read_mapping(path, "resolved experiment", _yaml, "a mapping (the resolved experiment)")
