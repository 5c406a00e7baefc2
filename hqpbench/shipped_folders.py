"""Where the shipped ``robots/`` and ``experiments/`` folders are: a source checkout's own, or
the copies an installed wheel carries (``hqpbench/_robots``, ``hqpbench/_experiments``)."""

from __future__ import annotations

from pathlib import Path


def shipped_dir(name: str) -> Path:
    """The ``robots/`` or ``experiments/`` folder: the source checkout's, or the copy an installed
    wheel carries as ``hqpbench/_robots`` and ``hqpbench/_experiments``."""
    package = Path(__file__).resolve().parent
    checkout = package.parent / name
    if (package.parent / "pyproject.toml").is_file() and checkout.is_dir():
        return checkout
    return package / f"_{name}"
