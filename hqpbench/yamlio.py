"""Safe YAML reading with key-path errors, shared by robot descriptions and experiment files.

A :class:`Node` wraps one mapping or list of the document and knows its key path, so every
check can say ``file: levels[1].tasks[0].gain: expected a number > 0, got 'fast'``.
Only ``yaml.safe_load`` is used: nothing read from a file is ever executed.
"""

from __future__ import annotations

import copy
import functools
import math
import os
import re
import reprlib
import stat
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

from .exceptions import InputFileError

MAX_FILE_BYTES = 8 * 2**20  # an experiment, stack or description file of more is not one
MAX_DEPTH = 64  # nesting levels of a document
MAX_VALUES = 1_000_000  # values of a document once its aliases are expanded (a 34 x 1000 stack fits)
MAX_MAGNITUDE = 1e9  # |number| above this is refused wherever no tighter bound applies
_SHOW = reprlib.Repr()
_SHOW.maxstring, _SHOW.maxother, _SHOW.maxlist, _SHOW.maxdict, _SHOW.maxlevel = 60, 60, 6, 4, 3


def show(value: Any) -> str:
    """A value for an error message: at most about 80 characters, however large the value."""
    return _SHOW.repr(value)


def read_text(path: str | Path) -> str:
    """A user's file as UTF-8 text; an unreadable, special, huge or non-UTF-8 one is an
    InputFileError naming it (read with a bound, so /dev/zero cannot fill the memory)."""
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode):
            raise InputFileError(str(path), None, "not a regular file; give an experiment or stack file")
        if info.st_size > MAX_FILE_BYTES:
            raise InputFileError(str(path), None, f"{info.st_size} bytes; files of more than "
                                                  f"{MAX_FILE_BYTES // 2**20} MiB are refused")
        with open(path, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise InputFileError(str(path), None, f"cannot read file ({exc.strerror})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise InputFileError(str(path), None, f"more than {MAX_FILE_BYTES // 2**20} MiB; refused")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise InputFileError(str(path), None, f"not UTF-8 text (byte {exc.start}, line {line}); save the file "
                                              "as UTF-8") from None


def read_yaml(path: str | Path) -> Any:
    return parse_yaml(path, read_text(path))


# YAML 1.2 floats: PyYAML follows YAML 1.1, where 4e-4 and 1e3 (no dot, or no exponent sign)
# are strings. Users of this field write exponents everywhere.
_FLOAT_12 = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)?
                          |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                          |[-+]?\.(?:inf|Inf|INF)
                          |\.(?:nan|NaN|NAN))$""", re.X)


class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` (nothing is executed) with YAML 1.2 floats, no duplicate keys, and a
    bounded depth."""

    yaml_implicit_resolvers = {
        first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:float"]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise yaml.composer.ComposerError(None, None, f"nested deeper than {MAX_DEPTH} levels",
                                                  self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:
                raise yaml.constructor.ConstructorError(None, None, "a key must be a plain value",
                                                        key_node.start_mark) from None
            if duplicate:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {show(key)} (the last would "
                                                        "silently win)", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))
_Loader.add_constructor("tag:yaml.org,2002:map", _Loader.construct_yaml_map)


def _expanded_size(value, budget: int) -> int:
    """Values in ``value`` with every alias expanded, counted up to ``budget`` (an alias bomb
    is small in memory but astronomically large once walked)."""
    count, stack = 0, [value]
    while stack and count <= budget:
        item = stack.pop()
        count += 1
        if isinstance(item, dict):
            stack.extend(item.keys())
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)
    return count


def load_yaml_text(text: str) -> Any:
    """The document of ``text`` (YAML 1.2 floats, no duplicate keys, bounded depth and size);
    raises ``yaml.YAMLError`` or ``ValueError`` with the reason."""
    loader = _Loader(text)
    try:
        data = loader.get_single_data()
    finally:
        loader.dispose()
    if _expanded_size(data, MAX_VALUES) > MAX_VALUES:
        raise ValueError(f"the document holds more than {MAX_VALUES} values once its aliases are expanded")
    return data


CACHED_TEXT_CHARS = 256 * 1024  # documents parsed once per process (a sweep worker reads one file 1000 times)


@functools.lru_cache(maxsize=32)
def _parsed(text: str) -> Any:
    return load_yaml_text(text)


def parse_yaml(path: str | Path, text: str) -> Any:
    """The safe YAML document of a file, with the line of a syntax error in the message."""
    try:
        if len(text) <= CACHED_TEXT_CHARS:
            return copy.deepcopy(_parsed(text))  # a copy: callers may change what they get
        return load_yaml_text(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise InputFileError(str(path), None, f"invalid YAML{where}: {getattr(exc, 'problem', None) or exc}") \
            from None
    except ValueError as exc:
        raise InputFileError(str(path), None, str(exc)) from None
    except RecursionError:
        raise InputFileError(str(path), None, "nested too deeply to read") from None


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def did_you_mean(name: str, valid) -> str:
    """'did you mean X? ' for the closest valid name (difflib), or ''."""
    from difflib import get_close_matches

    close = get_close_matches(name, [str(v) for v in valid], n=1, cutoff=0.6)
    return f"did you mean {close[0]!r}? " if close else ""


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
                raise self.error(f"unknown key; {did_you_mean(str(k), valid)}valid keys: {', '.join(valid)}",
                                 self.child_key(str(k)))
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
        """A number in [lo, hi] (or (lo, hi]); never beyond +-MAX_MAGNITUDE."""
        v = self.value
        want = f"{'an integer' if integer else 'a number'}{_range(lo, hi, lo_open)}"
        if not _is_number(v) or (integer and isinstance(v, float) and not v.is_integer()):
            raise self.error(f"expected {want}, got {show(v)}")
        if abs(v) > MAX_MAGNITUDE or not math.isfinite(v):
            raise self.error(f"expected {want}, got {show(v)}, beyond +-{MAX_MAGNITUDE:g}")
        if v < lo or v > hi or (lo_open and v <= lo):
            raise self.error(f"expected {want}, got {show(v)}")
        return int(v) if integer else float(v)

    def string(self, choices: Iterable[str] | None = None, max_length: int = 10_000) -> str:
        v = self.value
        choices = list(choices) if choices is not None else None
        if not isinstance(v, str) or (choices is not None and v not in choices):
            valid = f"one of {', '.join(choices)}" if choices is not None else "a string"
            hint = did_you_mean(v, choices) if isinstance(v, str) and choices else ""
            raise self.error(f"{hint}expected {valid}, got {show(v)}")
        if len(v) > max_length:
            raise self.error(f"expected a string of at most {max_length} characters, got {len(v)}")
        return v

    def boolean(self) -> bool:
        if not isinstance(self.value, bool):
            raise self.error(f"expected true or false, got {show(self.value)}")
        return self.value

    def vector(self, size: int | None = None, bound: float = MAX_MAGNITUDE) -> list[float]:
        """A list of numbers, each finite and within +-bound (positions: the workspace)."""
        v = self.value
        want = f"a list of {size} numbers" if size is not None else "a list of numbers"
        if not isinstance(v, list) or (size is not None and len(v) != size):
            raise self.error(f"expected {want}, got {show(v)}")
        for x in v:
            if not _is_number(x) or abs(x) > bound or not math.isfinite(x):
                raise self.error(f"expected {want}, each finite and within +-{bound:g}, found {show(x)}")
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
