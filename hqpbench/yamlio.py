"""Safe YAML reading with key-path errors, shared by robot descriptions and experiment files.

A :class:`Node` wraps one mapping or list of the document and knows its key path, so every
check can say ``file: levels[1].tasks[0].gain: expected a number > 0, got 'fast'``.
Only ``yaml.safe_load`` is used: nothing read from a file is ever executed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

from .exceptions import InputFileError


def read_text(path: str | Path) -> str:
    """A user's file as text; an unreadable one is an InputFileError naming it."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise InputFileError(str(path), None, f"cannot read file ({exc.strerror})") from None


def read_yaml(path: str | Path) -> Any:
    return parse_yaml(path, read_text(path))


def parse_yaml(path: str | Path, text: str) -> Any:
    """``yaml.safe_load`` with the line of a syntax error in the message."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise InputFileError(str(path), None, f"invalid YAML{where}: {getattr(exc, 'problem', exc)}") from None


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class Node:
    """One value of a parsed document with its file and key path."""

    def __init__(self, value: Any, file: str, key: str = ""):
        self.value, self.file, self.key = value, str(file), key

    # -- navigation -------------------------------------------------------------------------
    def child_key(self, name: str | int) -> str:
        if isinstance(name, int):
            return f"{self.key}[{name}]"
        return f"{self.key}.{name}" if self.key else name

    def error(self, message: str, key: str | None = None) -> InputFileError:
        return InputFileError(self.file, key if key is not None else (self.key or None), message)

    def mapping(self, valid: Iterable[str], required: Iterable[str] = ()) -> Node:
        """Check that this is a mapping with only ``valid`` keys and every ``required`` one."""
        valid = sorted(valid)
        if not isinstance(self.value, dict):
            raise self.error(f"expected a mapping with keys {', '.join(valid)}; got {_kind(self.value)}")
        for k in self.value:
            if k not in valid:
                raise self.error(f"unknown key; valid keys: {', '.join(valid)}", self.child_key(str(k)))
        for k in required:
            if k not in self.value:
                raise self.error("missing required key", self.child_key(k))
        return self

    def has(self, name: str) -> bool:
        return isinstance(self.value, dict) and name in self.value

    def __getitem__(self, name: str | int) -> Node:
        return Node(self.value[name], self.file, self.child_key(name))

    def get(self, name: str, default: Any = None) -> Node:
        value = self.value.get(name, default) if isinstance(self.value, dict) else default
        return Node(value, self.file, self.child_key(name))

    def items(self) -> list[Node]:
        if not isinstance(self.value, list):
            raise self.error(f"expected a list; got {_kind(self.value)}")
        return [self[i] for i in range(len(self.value))]

    def entries(self) -> list[tuple[str, Node]]:
        if not isinstance(self.value, dict):
            raise self.error(f"expected a mapping; got {_kind(self.value)}")
        return [(str(k), self[k]) for k in self.value]

    # -- typed values ----------------------------------------------------------------------
    def number(self, lo: float = -math.inf, hi: float = math.inf, lo_open=False, integer=False) -> float:
        v = self.value
        want = "an integer" if integer else "a number"
        if not _is_number(v) or (integer and not float(v).is_integer()) or not math.isfinite(v):
            raise self.error(f"expected {want}{_range(lo, hi, lo_open)}, got {v!r}")
        if v < lo or v > hi or (lo_open and v <= lo):
            raise self.error(f"expected {want}{_range(lo, hi, lo_open)}, got {v!r}")
        return int(v) if integer else float(v)

    def string(self, choices: Iterable[str] | None = None) -> str:
        v = self.value
        choices = list(choices) if choices is not None else None
        if not isinstance(v, str) or (choices is not None and v not in choices):
            valid = f"one of {', '.join(choices)}" if choices is not None else "a string"
            raise self.error(f"expected {valid}, got {v!r}")
        return v

    def boolean(self) -> bool:
        if not isinstance(self.value, bool):
            raise self.error(f"expected true or false, got {self.value!r}")
        return self.value

    def vector(self, size: int | None = None) -> list[float]:
        v = self.value
        want = f"a list of {size} numbers" if size is not None else "a list of numbers"
        if not isinstance(v, list) or (size is not None and len(v) != size):
            raise self.error(f"expected {want}, got {v!r}")
        for x in v:
            if not _is_number(x) or not math.isfinite(x):
                raise self.error(f"expected {want} (finite), found {x!r}")
        return [float(x) for x in v]


def _kind(value) -> str:
    return "nothing" if value is None else type(value).__name__


def _range(lo, hi, lo_open) -> str:
    if lo == -math.inf and hi == math.inf:
        return ""
    if hi == math.inf:
        return f" {'>' if lo_open else '>='} {lo:g}"
    if lo == -math.inf:
        return f" <= {hi:g}"
    return f" in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
