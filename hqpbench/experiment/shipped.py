"""The experiments that ship with hqpbench, known by name (``hqpbench run scenario1_prioritized``)."""

from __future__ import annotations

from pathlib import Path

from ..exceptions import InputFileError
from ..shipped_folders import shipped_dir
from ..yamlio import parse_yaml, read_text


def experiments_dir() -> Path:
    return shipped_dir("experiments")


STUDY_PREFIXES = ("sweep_", "tune_")  # shipped sweep and tuning files, not experiments


def shipped_experiments() -> dict[str, Path]:
    """Name (the file's stem) -> path of every shipped experiment file (stack, sweep, tune files excluded)."""
    folder = experiments_dir()
    return {p.stem: p for p in sorted(folder.glob("*.yaml")) if not p.stem.startswith(("stack_", *STUDY_PREFIXES))}


def shipped_studies() -> dict[str, Path]:
    """Name -> path of every shipped sweep (sweep_*) and tuning (tune_*) file."""
    return {p.stem: p for p in sorted(experiments_dir().glob("*.yaml")) if p.stem.startswith(STUDY_PREFIXES)}


#: subfolders of shipped experiments that run by name too: ablations, the paper's own values, closed loops
EXTRA_FOLDERS = ("variants", "paper_values", "hil")


def shipped_extras() -> dict[str, Path]:
    """Name -> path of the ablations (variants/) and the paper's values (paper_values/)."""
    folder = experiments_dir()
    return {p.stem: p for sub in EXTRA_FOLDERS for p in sorted((folder / sub).glob("*.yaml"))}


def describe(path: Path) -> str:
    """The first line of an experiment's description, or its name."""
    try:
        data = parse_yaml(path, read_text(path))
    except InputFileError as exc:
        return f"(unreadable: {exc})"
    text = data.get("description", "") if isinstance(data, dict) else ""
    text = text.strip().splitlines()[0] if isinstance(text, str) and text.strip() else ""
    return text or (data.get("name", path.stem) if isinstance(data, dict) else path.stem)


def experiment_path(name_or_path: str) -> Path:
    """A path as given when the file exists, else the shipped experiment of that name."""
    path = Path(name_or_path)
    if path.exists() or path.suffix.lower() in (".yaml", ".yml", ".json") or "/" in name_or_path:
        return path
    shipped = {**shipped_extras(), **shipped_experiments(), **shipped_studies()}
    if name_or_path in shipped:
        return shipped[name_or_path]
    from difflib import get_close_matches

    close = get_close_matches(name_or_path, list(shipped), n=1)
    hint = f"did you mean {close[0]!r}? " if close else ""
    raise InputFileError(name_or_path, None, f"no such file, and no shipped experiment or study of that name; "
                                             f"{hint}`hqpbench experiments` lists them all")
