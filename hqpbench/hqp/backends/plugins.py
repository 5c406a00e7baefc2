"""Backends that plugins add: entry points of the group ``hqpbench.backends``.

A plugin names its backend class (``name = "package.module:Class"``, the entry point's name
being the backend's name). The class subclasses ``CascadeBackend`` and implements its
protocol version ``PROTOCOL`` (one of ``PROTOCOLS``). Read once, when first asked; a plugin
that does not import or declares a wrong class is left out with one line (``problems()``).
"""

from __future__ import annotations

import logging
from importlib import metadata

from ...entry_points import load_group

log = logging.getLogger(__name__)
GROUP = "hqpbench.backends"
PROTOCOLS = (1, 2)  # the CascadeBackend protocol versions this hqpbench calls (2: solve_qp takes one fallback by name)

_found: dict[str, tuple[type, str, str | None]] | None = None  # name -> (class, distribution, version)
_problems: list[str] = []


def package_version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def plugin_backends(builtin=()) -> dict[str, tuple[type, str, str | None]]:
    global _found
    if _found is not None:
        return _found
    from .base import CascadeBackend

    def check(cls, name):
        if not (isinstance(cls, type) and issubclass(cls, CascadeBackend)):
            return f"is {cls!r}, not a subclass of hqpbench.hqp.backends.base.CascadeBackend"
        if getattr(cls, "PROTOCOL", None) not in PROTOCOLS:
            return (f"implements protocol {getattr(cls, 'PROTOCOL', None)!r}; this hqpbench calls "
                    f"{', '.join(map(str, PROTOCOLS))}")
        return None

    _found, problems = load_group(GROUP, "backend", builtin, check)
    _problems.extend(problems)
    for problem in _problems:
        log.info("%s", problem)  # shown by hqpbench schema / solvers, and where the type is asked for
    return _found


def problems(builtin=()) -> list[str]:
    plugin_backends(builtin)
    return list(_problems)


def reset() -> None:
    global _found
    _found = None
    _problems.clear()
