"""Which cascade core is in use: the compiled one (``_core``, built at install when a C
compiler is there) or the pure-Python reference (``solver.py`` with the direct backend).

Said once, in the log, when the compiled backend is asked for and the extension is missing.
"""

from __future__ import annotations

import functools
import logging
from types import ModuleType

log = logging.getLogger(__name__)


@functools.cache
def compiled_module() -> ModuleType | None:
    """The compiled core, or None when the install could not build it."""
    try:
        from . import _core  # type: ignore[attr-defined]
    except ImportError as exc:
        log.warning("hqpbench's compiled core is not built (%s): the pure-Python cascade is in use "
                    "(reinstall with a C compiler: pip install -e .)", exc)
        return None
    return _core


def describe() -> str:
    """One line: the core in use, for ``hqpbench solvers`` and ``--version``."""
    core = compiled_module()
    if core is None:
        return "pure Python (the compiled core is not built)"
    return f"compiled (Cython, DAQP {core.DAQP_VERSION} C sources)"
