"""``hqpbench runs``: the run folders under a directory, one line each; a sweep or tuning
folder as such (kind, variants, status), and its variants' run folders on request.

A study folder (``hqpbench sweep`` / ``tune``) has a manifest.json with ``kind`` sweep or tune
and its variants' run folders one level deeper than a run's: ``STUDY/runs/<variant>/<run>``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from ..exceptions import RunFolderError
from .reader import RunFolder


@dataclass(frozen=True)
class RunEntry:
    path: str
    name: str
    status: str  # completed, failed, interrupted, running, crashed, or unreadable
    steps: int | None
    duration: float | None  # [s] simulated
    started: str | None
    hqpbench_version: str | None
    format_version: int | None
    problem: str | None = None
    kind: str = "run"  # run, sweep or tune
    variants: int | None = None  # a study's variant run folders
    violations: int | None = None  # of a hard level, as its summary.json lists them (None: no summary)
    backend: str | None = None  # the solver backend that ran it

    def as_dict(self) -> dict:
        return asdict(self)


STUDY_KINDS = ("sweep", "tune")


def study_kind(path: Path) -> str | None:
    """'sweep' or 'tune' for a study folder, else None (a run folder, or no folder)."""
    try:
        manifest = json.loads((Path(path) / "manifest.json").read_text())
    except (OSError, ValueError):
        return None
    kind = manifest.get("kind") if isinstance(manifest, dict) else None
    return kind if kind in STUDY_KINDS else None


def variant_runs(study: Path) -> list[Path]:
    """The run folders of a study's variants, in variant order."""
    return sorted(p.parent for p in (Path(study) / "runs").glob("*/*/manifest.json"))


def _study_entry(path: Path, kind: str) -> RunEntry:
    manifest = json.loads((path / "manifest.json").read_text())
    return RunEntry(str(path), str(manifest.get("name", path.name)), str(manifest.get("status", "unknown")), None,
                    None, manifest.get("started"), manifest.get("hqpbench_version"), manifest.get("study_format"),
                    kind=kind, variants=len(variant_runs(path)))


def expand_studies(paths) -> list[Path]:
    """Run folders for commands that read runs: a study folder stands for its completed
    variants' run folders (in order), any other path for itself."""
    out = []
    for path in map(Path, paths):
        if study_kind(path) is None:
            out.append(path)
            continue
        completed = [p for p in variant_runs(path) if _status(p) == "completed"]
        runs = [p for p in completed if _manifest(p).get("store") != "metrics"]
        if not runs:
            why = "whose variants were kept with store: metrics (no steps to read)" if completed else \
                "with no completed variant"
            raise RunFolderError(f"{path}: a {study_kind(path)} folder {why}; `hqpbench runs {path}` lists its "
                                 "variants")
        out += runs
    return out


def _manifest(path: Path) -> dict:
    try:
        manifest = json.loads((path / "manifest.json").read_text())
    except (OSError, ValueError):
        return {}
    return manifest if isinstance(manifest, dict) else {}


def _status(path: Path) -> str | None:
    return _manifest(path).get("status")


def _violations(path: Path) -> int | None:
    try:
        listed = json.loads((path / "summary.json").read_text()).get("violations")
    except (OSError, ValueError, AttributeError):
        return None
    return len(listed) if isinstance(listed, list) else None


def list_runs(directory: str | Path, variants: bool = False) -> list[RunEntry]:
    """Every folder directly under ``directory`` (or ``directory`` itself) holding a manifest.json,
    oldest first; an unreadable one is listed with its problem instead of stopping the listing.
    A study folder is listed as such, followed by its variants' run folders when ``variants``
    (or when ``directory`` is the study itself); a study's ``runs/`` folder lists its variants."""
    directory = Path(directory)
    if not directory.is_dir():
        raise RunFolderError(f"{directory}: no such directory")
    if (directory / "manifest.json").is_file():
        candidates = [directory]
        variants = variants or study_kind(directory) is not None
    elif study_kind(directory.parent) is not None and directory.name == "runs":
        candidates = variant_runs(directory.parent)
    else:
        candidates = sorted(p for p in directory.iterdir() if p.is_dir() and (p / "manifest.json").is_file())
    entries = []
    for path in candidates:
        kind = study_kind(path)
        if kind is not None:
            entries.append(_study_entry(path, kind))
            if variants:
                entries += list_runs(path / "runs") if (path / "runs").is_dir() else []
            continue
        manifest = _manifest(path)
        if manifest.get("store") == "metrics":  # a study's variant reduced to its summary: listed from its manifest
            steps, dt = manifest.get("steps_completed"), manifest.get("dt")
            entries.append(RunEntry(str(path), str(manifest.get("name", path.name)), str(manifest.get("status")),
                                    steps, steps * dt if isinstance(steps, int) and isinstance(dt, (int, float))
                                    else None, manifest.get("started"), manifest.get("hqpbench_version"),
                                    manifest.get("format_version"), "kept with store: metrics",
                                    violations=_violations(path),
                                    backend=(manifest.get("solver") or {}).get("backend")))
            continue
        try:
            run = RunFolder.open(path, verify=False)
        except RunFolderError as exc:
            entries.append(RunEntry(str(path), path.name, "unreadable", None, None, None, None, None, str(exc)))
            continue
        m = run.manifest
        entries.append(RunEntry(str(path), run.name, run.status, run.steps, run.steps * run.dt, m.get("started"),
                                m.get("hqpbench_version"), run.version, run.status_note,
                                violations=_violations(path), backend=(m.get("solver") or {}).get("backend")))
    return entries
