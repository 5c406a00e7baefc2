"""Read a stack of levels from a JSON or YAML file (the ``hqpbench solve`` format).

Format::

    {"n": 3, "min_norm": true,
     "levels": [{"name": "reach", "A": [[1, 0, 0]], "b": [1],
                 "C": [[0, 1, 0]], "d": [-3], "rho": 0.0}, ...]}

Every key but ``levels`` is optional; a level needs A/b, C/d or both.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from .exceptions import InputFileError, InvalidStackError
from .hqp.level import Level
from .hqp.stack import validate_stack
from .yamlio import parse_yaml, read_text

_TOP_KEYS = {"n", "min_norm", "levels", "description"}
_LEVEL_KEYS = {"name", "A", "b", "C", "d", "rho"}


@dataclass(frozen=True)
class StackFile:
    path: str
    levels: list[Level]
    min_norm: bool
    description: str = ""


def _parse_text(path: Path, text: str):
    if path.suffix.lower() == ".json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputFileError(str(path), None, f"invalid JSON at line {exc.lineno}: {exc.msg}") from None
    return parse_yaml(path, text)


def _check_matrix(value, key: str, path: str, vector: bool):
    want = "a list of numbers" if vector else "a list of rows (lists of numbers)"
    if not isinstance(value, list):
        raise InputFileError(path, key, f"expected {want}, got {type(value).__name__}")
    items = value if vector else [v for row in value for v in (row if isinstance(row, list) else [row])]
    if not vector and not all(isinstance(row, list) for row in value):
        raise InputFileError(path, key, f"expected {want}")
    for v in items:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputFileError(path, key, f"expected {want}; found {v!r}")


def load_stack(path: str | Path) -> StackFile:
    """Load and validate a stack file; every problem is an :class:`InputFileError`."""
    path = Path(path)
    data = _parse_text(path, read_text(path))
    p = str(path)
    if not isinstance(data, dict):
        raise InputFileError(p, None, "expected a mapping with a 'levels' list at the top")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise InputFileError(p, unknown[0], f"unknown key; valid keys: {', '.join(sorted(_TOP_KEYS))}")
    if "levels" not in data:
        raise InputFileError(p, "levels", "missing; give a list of levels by decreasing priority")
    raw_levels = data["levels"]
    if not isinstance(raw_levels, list) or not raw_levels:
        raise InputFileError(p, "levels", "expected a non-empty list of levels")
    n = data.get("n")
    if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n <= 0):
        raise InputFileError(p, "n", f"expected a positive integer, got {n!r}")
    min_norm = data.get("min_norm", True)
    if not isinstance(min_norm, bool):
        raise InputFileError(p, "min_norm", f"expected true or false, got {min_norm!r}")
    levels = []
    for i, raw in enumerate(raw_levels):
        key = f"levels[{i}]"
        if not isinstance(raw, dict):
            raise InputFileError(p, key, "expected a mapping with A/b and/or C/d")
        unknown = sorted(set(raw) - _LEVEL_KEYS)
        if unknown:
            raise InputFileError(p, f"{key}.{unknown[0]}",
                                 f"unknown key; valid keys: {', '.join(sorted(_LEVEL_KEYS))}")
        for mat, vec in (("A", "b"), ("C", "d")):
            if (mat in raw) != (vec in raw):
                missing = vec if mat in raw else mat
                raise InputFileError(p, f"{key}.{missing}", f"missing; {mat} and {vec} go together")
            if mat in raw:
                _check_matrix(raw[mat], f"{key}.{mat}", p, vector=False)
                _check_matrix(raw[vec], f"{key}.{vec}", p, vector=True)
        rho = raw.get("rho", 0.0)
        if isinstance(rho, bool) or not isinstance(rho, (int, float)):
            raise InputFileError(p, f"{key}.rho", f"expected a number >= 0, got {rho!r}")
        try:
            levels.append(Level(A=raw.get("A"), b=raw.get("b"), C=raw.get("C"), d=raw.get("d"),
                                name=raw.get("name", f"level {i}"), rho=rho))
        except InvalidStackError as exc:
            raise InputFileError(p, key, str(exc)) from None
    try:
        levels = validate_stack(levels, n)
    except InvalidStackError as exc:
        raise InputFileError(p, "levels", str(exc)) from None
    return StackFile(path=p, levels=levels, min_norm=min_norm, description=str(data.get("description", "")))
