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


def read_index(name_or_path: str | Path) -> dict:
    folder = _folder(name_or_path)
    try:
        index = json.loads((folder / "index.json").read_text())
    except (OSError, ValueError) as exc:
        raise InputFileError(str(folder / "index.json"), None, f"not a benchmark index: {exc}") from None
    if index.get("format") != FORMAT:
        raise InputFileError(str(folder / "index.json"), "format", f"format {index.get('format')!r}; this hqpbench "
                             f"reads format {FORMAT}")
    index["folder"] = str(folder)
    return index


def load_problem(folder: str | Path, entry: dict) -> Problem:
    from ..hqp import Level

    path = Path(folder) / entry["file"]
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise InputFileError(str(path), None, f"not a benchmark problem: {exc}") from None
    names = entry.get("level_names") or [f"L{k}" for k in range(int(data["levels"]))]
    levels = tuple(Level(A=data[f"A{k}"], b=data[f"b{k}"], C=data[f"C{k}"], d=data[f"d{k}"], rho=float(data[f"rho{k}"]),
                         name=names[k]) for k in range(int(data["levels"])))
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
