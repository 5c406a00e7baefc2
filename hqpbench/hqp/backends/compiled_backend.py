"""The compiled backend: the direct backend's cascade with its usual path in C.

``HierarchicalSolver`` hands it the whole stack (``solve_stack``); the compiled core
(``hqp._core``) runs the cascade's loop and DAQP's C API without a Python call inside a level.
Whenever that path declines (DAQP fails on a level, a decomposition does not converge, an
option it does not read: ``band``, ``soft_rows=False``, another primary solver), the stack is
solved again by the Python cascade with this backend's ``solve_qp``, the direct backend's, so
the fallback policy, the reports and the answers are the direct backend's. Without the
extension it is the direct backend, said once in the log.
"""

from __future__ import annotations

import logging

import numpy as np

from .. import core
from .base import LevelOutcome
from .direct_backend import DirectBackend

log = logging.getLogger(__name__)


class CompiledBackend(DirectBackend):
    """The direct backend with its cascade compiled (same options, same answers).

    Options (beyond the direct backend's):
        reuse_factorisation: Keep DAQP's factorisation of a level's Hessian, and its transformed
            rows, while they are bit for bit those of the last step (default True; the answer is
            the same to round-off, 1e-13 measured: benchmarks turn it off to time steps whose
            rows all move).
    """

    name = "compiled"
    OPTIONS = (*DirectBackend.OPTIONS, "reuse_factorisation")

    def __init__(self, shape, min_norm, solver, options):
        super().__init__(shape, min_norm, solver, options)
        self._core = core.compiled_module()
        self._cascade = None  # the core's scratch and DAQP workspaces, made with the settings
        why = None
        if self._core is None:
            why = "the extension is not built"
        elif self._impl.name != "daqp":
            why = f"solver {self._impl.name!r} (the compiled path is DAQP's)"
        elif not self.soft_rows:
            why = "soft_rows=False"
        elif self.band:
            why = f"band={self.band}"
        if why is not None and self._core is not None:
            log.info("compiled backend: %s; the Python cascade solves every level", why)
        self._usable = why is None
        self._settings_seen: dict | None = None
        #: how many solves fell back to the Python cascade (tests and benchmarks read it)
        self.declined = 0

    def reset(self) -> None:
        super().reset()
        if self._cascade is not None:
            self._cascade.reset()

    def solve_stack(self, levels, min_norm: bool):
        """(x, [(x_k*, LevelOutcome)], min-norm time) by the compiled core, or None."""
        if not self._usable:
            return None
        core = self._core
        assert core is not None  # _usable says so
        settings = self._impl.settings
        if settings != self._settings_seen:  # read again when changed after construction
            self._settings_seen = dict(settings)
            try:
                self._cascade = core.Cascade(core.DaqpSettings(settings))
                self._cascade.reuse = bool(self.options.get("reuse_factorisation", True))
            except (KeyError, TypeError, ValueError, OverflowError) as exc:
                log.info("compiled backend: DAQP setting %s is not one the compiled core reads; the Python "
                         "cascade solves the stack", exc)
                self._cascade = None
        if self._cascade is None:
            return None
        result = self._cascade.solve([(lv.A, lv.b, lv.C, lv.d, float(lv.rho)) for lv in levels], min_norm,
                                     self.warm)
        if result is None:
            self.declined += 1
            log.debug("compiled core declined a stack (%s); the Python cascade solves it", self._cascade.why)
            return None
        x, steps = result
        from ..solver import kept_rows_hold

        if not kept_rows_hold(levels, [s[0] for s in steps[:len(levels)]], x):
            self.declined += 1
            log.debug("compiled core's answer leaves a set handed down; the Python cascade solves the stack")
            return None
        empty = np.zeros(0)
        outcomes = [(x_k, LevelOutcome(z=empty, w=empty, status="optimal", solver=solver, fallback=False,
                                       build_time=build, solve_time=solve))
                    for x_k, solver, build, solve in steps]
        min_norm_time = 0.0
        if min_norm:
            _, last = outcomes.pop()
            min_norm_time = last.build_time + last.solve_time
        return x, outcomes, min_norm_time
