"""Registry of cascade backends, imported lazily so that cvxpy loads only when used; plugins
add theirs through the entry-point group ``hqpbench.backends`` (see ``plugins``)."""

from __future__ import annotations

import importlib

from ...exceptions import SolverNotAvailableError
from .plugins import PROTOCOLS, plugin_backends
from .plugins import problems as _plugin_problems

#: backend name -> "module:Class", relative to this package
_BACKENDS = {
    "compiled": "compiled_backend:CompiledBackend",
    "cvxpy": "cvxpy_backend:CvxpyBackend",
    "daqp-h": "daqp_h_backend:DaqpHierarchicalBackend",
    "direct": "direct_backend:DirectBackend",
}

#: hqpbench's own backend names (the command line's --backend choices)
BUILTIN_BACKENDS = tuple(sorted(_BACKENDS))

__all__ = ["BUILTIN_BACKENDS", "PROTOCOLS", "available_backends", "backend_problems", "backend_source",
           "get_backend_class"]


def available_backends() -> list[str]:
    """hqpbench's own backends, then the plugins'."""
    return sorted(_BACKENDS) + sorted(plugin_backends(_BACKENDS))


def backend_problems() -> list[str]:
    """One line per backend plugin left out."""
    return _plugin_problems(_BACKENDS)


def backend_source(name: str) -> tuple[str, str | None]:
    """(distribution, version) of a backend: ("hqpbench", None) for hqpbench's own."""
    found = plugin_backends(_BACKENDS).get(name)
    return ("hqpbench", None) if found is None else (found[1], found[2])


def get_backend_class(name: str):
    """Return the backend class registered under name."""
    plugin = plugin_backends(_BACKENDS).get(name)
    if plugin is not None:
        return plugin[0]
    try:
        target = _BACKENDS[name]
    except KeyError:
        left_out = backend_problems()
        raise SolverNotAvailableError(
            f"unknown backend {name!r}; valid backends: {', '.join(available_backends())}"
            + (f" ({len(left_out)} backend plugin(s) left out: {left_out[0]})" if left_out else "")
        ) from None
    module_name, class_name = target.split(":")
    try:
        module = importlib.import_module(f"{__name__}.{module_name}")
    except ImportError as exc:
        raise SolverNotAvailableError(
            f"backend {name!r} needs a package that is not installed ({exc}); "
            "install hqpbench with its default dependencies"
        ) from None
    return getattr(module, class_name)
