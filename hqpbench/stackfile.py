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
from .yamlio import parse_yaml, read_text, show

_TOP_KEYS = {"n", "min_norm", "levels", "description"}
_LEVEL_KEYS = {"name", "A", "b", "C", "d", "rho"}
MAX_VARIABLES = 2000  # a dense QP of n = 2000 already takes 32 MB per level and seconds to solve
MAX_LEVELS = 1000
MAX_ROWS = 20_000  # over all levels


@dataclass(frozen=True)
class StackFile:
    path: str
    levels: list[Level]
    min_norm: bool
    description: str = ""
    n: int | None = None  # the file's "n", needed when no level has a row


def _parse_text(path: Path, text: str):
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputFileError(str(path), None, f"invalid JSON at line {exc.lineno}: {exc.msg}") from None
        except RecursionError:
            raise InputFileError(str(path), None, "nested too deeply to be a stack") from None
        except ValueError as exc:  # e.g. an integer of more than 4300 digits
            raise InputFileError(str(path), None, f"invalid JSON: {str(exc)[:100]}") from None
        return data
    return parse_yaml(path, text)


def _check_matrix(value, key: str, path: str, vector: bool) -> int:
    """Check the shape and kinds before any array is made; returns the number of rows."""
    want = "a list of numbers" if vector else "a list of rows (lists of numbers)"
    if not isinstance(value, list):
        raise InputFileError(path, key, f"expected {want}, got {type(value).__name__}")
    if not vector and not all(isinstance(row, list) for row in value):
        raise InputFileError(path, key, f"expected {want}")
    if len(value) > MAX_ROWS:
        raise InputFileError(path, key, f"{len(value)} rows; at most {MAX_ROWS} in a stack")
    if not vector and value and max(len(row) for row in value) > MAX_VARIABLES:
        raise InputFileError(path, key, f"rows of {max(len(row) for row in value)} entries; at most "
                                        f"{MAX_VARIABLES} variables")
    items = value if vector else [v for row in value for v in row]
    for v in items:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputFileError(path, key, f"expected {want}; found {show(v)}")
        if isinstance(v, int) and abs(v) > 10**300:
            raise InputFileError(path, key, f"the integer {str(v)[:12]}... is beyond double precision")
    return len(value)


def stack_document(levels, min_norm: bool = True, description: str = "") -> dict:
    """The stack file of ``levels`` (json.dumps writes each float's shortest repr, so
    :func:`load_stack` reads back the same numbers bit for bit)."""
    return {"n": int(levels[0].n), "min_norm": bool(min_norm), "description": description,
            "levels": [{"name": lv.name, "rho": float(lv.rho), "A": lv.A.tolist(), "b": lv.b.tolist(),
                        "C": lv.C.tolist(), "d": lv.d.tolist()} for lv in levels]}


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
    if len(raw_levels) > MAX_LEVELS:
        raise InputFileError(p, "levels", f"{len(raw_levels)} levels; at most {MAX_LEVELS}")
    n = data.get("n")
    if n is not None and (isinstance(n, bool) or not isinstance(n, int) or not 0 < n <= MAX_VARIABLES):
        raise InputFileError(p, "n", f"expected an integer in [1, {MAX_VARIABLES}], got {show(n)}")
    min_norm = data.get("min_norm", True)
    if not isinstance(min_norm, bool):
        raise InputFileError(p, "min_norm", f"expected true or false, got {show(min_norm)}")
    rows = 0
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
                rows += _check_matrix(raw[mat], f"{key}.{mat}", p, vector=False)
                _check_matrix(raw[vec], f"{key}.{vec}", p, vector=True)
        if rows > MAX_ROWS:
            raise InputFileError(p, key, f"more than {MAX_ROWS} rows in the stack up to here")
        rho = raw.get("rho", 0.0)
        if isinstance(rho, bool) or not isinstance(rho, (int, float)) or (isinstance(rho, int) and rho > 10**300):
            raise InputFileError(p, f"{key}.rho", f"expected a number >= 0, got {show(rho)}")
        try:
            levels.append(Level(A=raw.get("A"), b=raw.get("b"), C=raw.get("C"), d=raw.get("d"),
                                name=str(raw.get("name", f"level {i}"))[:100], rho=rho))
        except InvalidStackError as exc:
            raise InputFileError(p, key, str(exc)) from None
    try:
        levels = validate_stack(levels, n)
    except InvalidStackError as exc:
        raise InputFileError(p, "levels", str(exc)) from None
    return StackFile(path=p, levels=levels, min_norm=min_norm, description=str(data.get("description", "")),
                     n=levels[0].n)
