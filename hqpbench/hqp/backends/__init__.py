"""Registry of cascade backends, imported lazily so that cvxpy loads only when used."""

from __future__ import annotations

import importlib

from ...exceptions import SolverNotAvailableError

#: backend name -> "module:Class", relative to this package
_BACKENDS = {
    "cvxpy": "cvxpy_backend:CvxpyBackend",
    "direct": "direct_backend:DirectBackend",
}


def available_backends() -> list[str]:
    return sorted(_BACKENDS)


def get_backend_class(name: str):
    """Return the backend class registered under name."""
    try:
        target = _BACKENDS[name]
    except KeyError:
        raise SolverNotAvailableError(
            f"unknown backend {name!r}; valid backends: {', '.join(available_backends())}"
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
