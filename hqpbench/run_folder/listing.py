"""``hqpbench runs``: the run folders under a directory, one line each."""

from __future__ import annotations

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

    def as_dict(self) -> dict:
        return asdict(self)


def list_runs(directory: str | Path) -> list[RunEntry]:
    """Every folder directly under ``directory`` (or ``directory`` itself) holding a manifest.json,
    oldest first; an unreadable one is listed with its problem instead of stopping the listing."""
    directory = Path(directory)
    if not directory.is_dir():
        raise RunFolderError(f"{directory}: no such directory")
    candidates = [directory] if (directory / "manifest.json").is_file() else sorted(
        p for p in directory.iterdir() if p.is_dir() and (p / "manifest.json").is_file())
    entries = []
    for path in candidates:
        try:
            run = RunFolder.open(path, verify=False)
        except RunFolderError as exc:
            entries.append(RunEntry(str(path), path.name, "unreadable", None, None, None, None, None, str(exc)))
            continue
        m = run.manifest
        entries.append(RunEntry(str(path), run.name, run.status, run.steps, run.steps * run.dt, m.get("started"),
                                m.get("hqpbench_version"), run.version, run.status_note))
    return entries
