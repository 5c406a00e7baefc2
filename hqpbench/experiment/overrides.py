"""``--set key.path=value`` overrides, applied to the parsed YAML before validation."""

from __future__ import annotations

import copy
import re

import yaml

from ..exceptions import InputFileError
from ..yamlio import load_yaml_text, show

MAX_OVERRIDE_CHARS = 10_000

_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def parse_override(text: str) -> tuple[str, object]:
    """``levels[1].tasks[0].gain=0.3`` -> (path, 0.3); the value is read as YAML (safely)."""
    if "=" not in text:
        raise InputFileError("--set", text, "expected KEY.PATH=VALUE, e.g. levels[1].tasks[0].gain=0.3")
    if len(text) > MAX_OVERRIDE_CHARS:
        raise InputFileError("--set", show(text), f"longer than {MAX_OVERRIDE_CHARS} characters")
    path, raw = text.split("=", 1)
    path = path.strip()
    try:
        value = load_yaml_text(raw) if raw.strip() else ""
    except (yaml.YAMLError, ValueError, RecursionError) as exc:
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise InputFileError("--set", path, f"cannot read the value {show(raw)}: {problem}") from None
    return path, value


def key_tokens(path: str) -> list[str | int]:
    tokens, pos = [], 0
    for match in _TOKEN.finditer(path):
        if match.start() != pos and path[pos:match.start()] != ".":
            break
        tokens.append(match.group(1) if match.group(1) is not None else int(match.group(2)))
        pos = match.end()
    if pos != len(path) or not tokens or not isinstance(tokens[0], str):
        raise InputFileError("--set", path, "not a key path; write e.g. dt or levels[1].tasks[0].gain")
    return tokens


#: top-level sections that are mappings of optional keys: ``--set solver.backend=direct``
#: creates ``solver:`` when the file omits it (the validator then checks the key itself)
SECTIONS = ("solver", "output", "can")
#: and mappings inside a section: ``--set can.drive_model.time_constant=0.05``
SUBSECTIONS = {("can", "drive_model")}


def apply_overrides(data: dict, overrides: list[tuple[str, object]], file: str, label: str = "--set") -> dict:
    """A copy of ``data`` with each (path, value) set; intermediate keys must exist, except a
    section of SECTIONS the file omits. ``label`` names the overrides in messages."""
    data = copy.deepcopy(data)
    for path, value in overrides:
        tokens = key_tokens(path)
        node = data
        for depth, token in enumerate(tokens[:-1]):
            where = _join(tokens[: depth + 1])
            if depth == 0 and token in SECTIONS and isinstance(node, dict) and node.get(token) is None:
                node[token] = {}
            if depth == 1 and (tokens[0], token) in SUBSECTIONS and isinstance(node, dict) and node.get(token) is None:
                node[token] = {}
            try:
                node = node[token]
            except (KeyError, IndexError, TypeError):
                valid = f"; keys there: {', '.join(map(str, node))}" if isinstance(node, dict) and node else ""
                raise InputFileError(file, where, f"{label} {path}: no such key in the experiment{valid}") from None
        last = tokens[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                raise InputFileError(file, _join(tokens), f"{label} {path}: index out of range")
        elif not isinstance(node, dict):
            raise InputFileError(file, _join(tokens[:-1]), f"{label} {path}: not a mapping")
        node[last] = value
    return data


def _join(tokens) -> str:
    out = ""
    for t in tokens:
        out += f"[{t}]" if isinstance(t, int) else (f".{t}" if out else t)
    return out
