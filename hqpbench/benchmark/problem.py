"""One benchmark problem and the files of a set.

A set is a folder: ``index.json`` and one ``.npz`` per problem. The ``.npz`` holds ``n``,
``levels`` (their count), for each level k ``A{k}``, ``b{k}``, ``C{k}``, ``d{k}``, ``rho{k}``,
and the certified reference: ``x`` (the final point), ``values`` (each level's cost
``||A x - b||^2 + ||max(0, C x - d)||^2`` at its optimum) and ``optima`` (each level's own
optimum, one row per level). The index lists, per problem, its file, the SHA-256 of its
problem arrays (``digest``: A, b, C, d, rho and n, not the reference), its sizes, source, tags,
certificate and, for a control sequence, the sequence's name and the step. Files are written
with fixed zip dates, so the same arrays give the same bytes.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..exceptions import InputFileError

FORMAT = 1
CERTIFICATES = ("closed form", "kkt", "two formulations", "none")
SETS_DIR = Path(__file__).resolve().parents[1] / "data" / "hqp_sets"


@dataclass(frozen=True)
class Problem:
    """A hierarchy of levels (``hqpbench.hqp.Level``) and its certified reference."""

    name: str
    levels: tuple
    x: np.ndarray | None = None  # reference final point
    values: np.ndarray | None = None  # reference level values
    optima: np.ndarray | None = None  # reference level optima, (levels, n)
    certificate: str = "none"
    source: str = ""
    tags: tuple[str, ...] = ()
    sequence: str | None = None
    step: int | None = None
    facts: dict = field(default_factory=dict)  # why uncertified, the certificate's gaps

    @property
    def n(self) -> int:
        return int(self.levels[0].A.shape[1])

    @property
    def rows(self) -> int:
        return int(sum(lv.A.shape[0] + lv.C.shape[0] for lv in self.levels))

    @property
    def certified(self) -> bool:
        return self.certificate != "none" and self.values is not None


def problem_digest(levels) -> str:
    """SHA-256 over n and every level's A, b, C, d, rho as little-endian float64 bytes, with
    their shapes: the same problem gives the same digest on any machine."""
    h = hashlib.sha256(f"hqp-problem/{FORMAT}/n={levels[0].A.shape[1]}".encode())
    for k, lv in enumerate(levels):
        for key in ("A", "b", "C", "d"):
            arr = np.ascontiguousarray(getattr(lv, key), dtype="<f8")
            h.update(f"/{k}{key}{arr.shape}".encode())
            h.update(arr.tobytes())
        h.update(f"/{k}rho".encode() + np.float64(lv.rho).astype("<f8").tobytes())
    return h.hexdigest()


def _write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key, value in arrays.items():
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.asarray(value), allow_pickle=False)
            info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, buffer.getvalue())


def save_set(folder: str | Path, name: str, problems: list[Problem], version: str, command: str) -> Path:
    """Write ``problems`` as the set ``name`` into ``folder`` (index.json and the .npz files)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    entries = []
    for p in problems:
        arrays: dict[str, np.ndarray] = {"n": np.int64(p.n), "levels": np.int64(len(p.levels))}
        for k, lv in enumerate(p.levels):
            arrays.update({f"A{k}": lv.A, f"b{k}": lv.b, f"C{k}": lv.C, f"d{k}": lv.d, f"rho{k}": np.float64(lv.rho)})
        for key in ("x", "values", "optima"):
            if getattr(p, key) is not None:
                arrays[key] = np.asarray(getattr(p, key), dtype=float)
        _write_npz(folder / f"{p.name}.npz", arrays)
        entries.append({"name": p.name, "file": f"{p.name}.npz", "digest": problem_digest(p.levels), "n": p.n,
                        "levels": len(p.levels), "rows": p.rows, "rho": sorted({float(lv.rho) for lv in p.levels}),
                        "level_names": [lv.name for lv in p.levels], "source": p.source, "tags": list(p.tags),
                        "certificate": p.certificate, "sequence": p.sequence, "step": p.step, "facts": p.facts})
    index = {"format": FORMAT, "set": name, "version": version, "command": command, "problems": entries}
    (folder / "index.json").write_text(json.dumps(index, indent=1) + "\n")
    return folder


def _folder(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    if (path / "index.json").is_file():
        return path
    if (SETS_DIR / str(name_or_path) / "index.json").is_file():
        return SETS_DIR / str(name_or_path)
    raise InputFileError(str(name_or_path), None, "no such benchmark set; the shipped sets are "
                         f"{', '.join(set_names())} (or give a folder with an index.json)")


def set_names() -> list[str]:
    return sorted(p.parent.name for p in SETS_DIR.glob("*/index.json"))


MAX_INDEX_BYTES = 64 * 2**20
MAX_MEMBER_BYTES = 256 * 2**20  # one array, uncompressed: 1000 rows x 30000 variables
MAX_PROBLEM_BYTES = 1024 * 2**20
MAX_LEVELS = 1000
_MEMBER = re.compile(r"^(n|levels|x|values|optima|[AbCd]\d{1,4}|rho\d{1,4})\.npy$")
_FILE = re.compile(r"^[A-Za-z0-9_.+=-]{1,200}\.npz$")
_ENTRY_KEYS = {"name": str, "file": str, "digest": str, "certificate": str}


def read_index(name_or_path: str | Path) -> dict:
    folder = _folder(name_or_path)
    where = str(folder / "index.json")
    try:
        if (folder / "index.json").stat().st_size > MAX_INDEX_BYTES:
            raise InputFileError(where, None, f"larger than {MAX_INDEX_BYTES >> 20} MB; not a benchmark index")
        index = json.loads((folder / "index.json").read_text())
    except (OSError, ValueError) as exc:
        raise InputFileError(where, None, f"not a benchmark index: {exc}") from None
    if not isinstance(index, dict) or index.get("format") != FORMAT:
        found = index.get("format") if isinstance(index, dict) else type(index).__name__
        raise InputFileError(where, "format", f"format {found!r}; this hqpbench reads format {FORMAT}")
    problems = index.get("problems")
    if not isinstance(problems, list):
        raise InputFileError(where, "problems", "must be a list of problem entries")
    for i, entry in enumerate(problems):
        for key, kind in _ENTRY_KEYS.items():
            if not isinstance(entry, dict) or not isinstance(entry.get(key), kind):
                raise InputFileError(where, f"problems[{i}].{key}", f"missing or not a {kind.__name__}")
        if not _FILE.match(entry["file"]):
            raise InputFileError(where, f"problems[{i}].file", f"{entry['file']!r}: a file name in the set's folder "
                                 "(letters, digits, _.+=-, ending .npz), no path")
        if entry["certificate"] not in CERTIFICATES:
            raise InputFileError(where, f"problems[{i}].certificate", f"{entry['certificate']!r}; valid: "
                                 f"{', '.join(CERTIFICATES)}")
    index["set"] = str(index.get("set", folder.name))
    index["folder"] = str(folder)
    return index


def _read_arrays(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a problem file, after checking its members' names and sizes (no pickle is
    loaded, no member larger than the limits is inflated)."""
    with zipfile.ZipFile(path) as zf:
        members = zf.infolist()
        for info in members:
            if not _MEMBER.match(info.filename):
                raise InputFileError(str(path), info.filename, "not an array of a problem (n, levels, A{k}, b{k}, "
                                     "C{k}, d{k}, rho{k}, x, values, optima)")
            if info.file_size > MAX_MEMBER_BYTES:
                raise InputFileError(str(path), info.filename, f"{info.file_size} bytes inflated, above the "
                                     f"{MAX_MEMBER_BYTES >> 20} MB an array may take")
        if sum(info.file_size for info in members) > MAX_PROBLEM_BYTES:
            raise InputFileError(str(path), None, f"above the {MAX_PROBLEM_BYTES >> 20} MB a problem may take")
    with np.load(path, allow_pickle=False) as z:  # a pickled object array is refused, never run
        return {k: z[k] for k in z.files}


def load_problem(folder: str | Path, entry: dict) -> Problem:
    from ..exceptions import InvalidStackError
    from ..hqp import Level

    path = Path(folder) / entry["file"]
    try:
        data = _read_arrays(path)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        if isinstance(exc, InputFileError):
            raise
        raise InputFileError(str(path), None, f"not a benchmark problem: {exc}") from None
    count = data.get("levels")
    if count is None or count.shape != () or not 1 <= int(count) <= MAX_LEVELS:
        raise InputFileError(str(path), "levels", f"{None if count is None else count.tolist()!r}; a count of "
                             f"levels in [1, {MAX_LEVELS}]")
    count = int(count)
    missing = [f"{key}{k}" for k in range(count) for key in ("A", "b", "C", "d", "rho") if f"{key}{k}" not in data]
    if missing:
        raise InputFileError(str(path), missing[0], f"missing: the file says {count} levels")
    names = entry.get("level_names")
    names = names if isinstance(names, list) and len(names) == count else [f"L{k}" for k in range(count)]
    try:
        levels = tuple(Level(A=data[f"A{k}"], b=data[f"b{k}"], C=data[f"C{k}"], d=data[f"d{k}"],
                             rho=float(np.asarray(data[f"rho{k}"]).reshape(-1)[0]), name=str(names[k]))
                       for k in range(count))
        if len({lv.A.shape[1] for lv in levels}) != 1:
            raise InvalidStackError("the levels have different numbers of variables")
    except (InvalidStackError, IndexError, TypeError, ValueError) as exc:
        raise InputFileError(str(path), None, f"not a valid stack: {exc}") from None
    if problem_digest(levels) != entry["digest"]:
        raise InputFileError(str(path), "digest", "its arrays are not those the index names (edited or damaged)")
    return Problem(entry["name"], levels, data.get("x"), data.get("values"), data.get("optima"), entry["certificate"],
                   entry.get("source", ""), tuple(entry.get("tags", ())), entry.get("sequence"), entry.get("step"),
                   entry.get("facts") or {})


def load_set(name_or_path: str | Path, names: list[str] | None = None) -> list[Problem]:
    """Every problem of a shipped set (by name) or of a set folder, in the index's order."""
    index = read_index(name_or_path)
    wanted = None if names is None else set(names)
    return [load_problem(index["folder"], e) for e in index["problems"] if wanted is None or e["name"] in wanted]
