"""Plugins' entry points, read the same way for every registry (task types, backends): a name
already taken, an import that fails or a declaration that ``check`` refuses leaves the plugin
out with one line naming it; every other plugin loads."""

from __future__ import annotations

from collections.abc import Callable
from importlib import metadata


def load_group(group: str, what: str, taken, check: Callable[[object, str], str | None]):
    """({name: (object, distribution, version)}, [one line per plugin left out]) of ``group``."""
    found: dict[str, tuple[object, str, str | None]] = {}
    problems: list[str] = []
    for ep in metadata.entry_points(group=group):
        dist = getattr(ep.dist, "name", None) or "?"
        where = f"{what} plugin {ep.name!r} ({ep.value}, from {dist})"
        if ep.name in taken or ep.name in found:
            problems.append(f"{where}: the name {ep.name!r} is taken already; left out")
            continue
        try:
            obj = ep.load()
        except Exception as exc:  # noqa: BLE001 - any failure of a plugin's import is its own
            problems.append(f"{where} does not load: {type(exc).__name__}: {exc}")
            continue
        problem = check(obj, ep.name)
        if problem is not None:
            problems.append(f"{where} {problem}; left out")
            continue
        found[ep.name] = (obj, dist, getattr(ep.dist, "version", None))
    return found, problems
