"""A DAQP workspace kept across control steps, as both backends use it.

``daqp.Model`` sets up a QP once and then only updates its numbers, starting each solve from
the last working set. Its settings can only be written after ``setup``, which has already
factorised H without them (with ``eps_prox`` > 0, the cvxpy backend's, the answer then
differed from ``daqp.solve``'s by 3.6e-11 on a test stack), so the model is set up a second
time, which keeps the settings. Its first solve then agrees with ``daqp.solve`` to DAQP's
convergence (5.6e-12 relative at worst over the cvxpy backend's test stacks: the two iterate
the proximal point of a singular Hessian slightly differently).
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

log = logging.getLogger(__name__)


def new_model(daqp, H, f, A, upper, lower, sense: np.ndarray, settings: dict):
    """(model, setup exit flag): a ``daqp.Model`` of this QP with ``settings`` applied.

    The model keeps references to the arrays (DAQP reads them at every update): give it
    arrays nobody writes to afterwards. ``sense`` is written (DAQP's working set lives there).
    """
    model = daqp.Model()
    start = sense.copy()
    flag, _ = model.setup(H, f, A, upper, lower, sense)
    if flag < 0:
        return None, flag
    model.settings = dict(settings)
    flag, _ = model.setup(H, f, A, upper, lower, start)  # again, with the settings in force
    return (model, flag) if flag >= 0 else (None, flag)


def update(model, H, f, A, upper, lower) -> int:
    """New numbers into a model of the same shape, keeping its working set (an empty part is
    left out: the Model's update indexes its first entry)."""
    return model.update(H=H, f=f, A=A if A.size else None, bupper=upper if upper.size else None,
                        blower=lower if lower.size else None)


NON_FINITE = -100  # not a DAQP exit flag: "optimal" with a non-finite x


def solve(model) -> tuple[np.ndarray | None, int]:
    """(x, exit flag); an x with a non-finite entry is a failure (``NON_FINITE``), whatever the
    flag says: measured on a Panda run, a warm-started model of a singular-Hessian QP (the cvxpy
    backend's canonical form) returned exit flag 1 with a NaN in x, where a fresh one solved."""
    x, _, flag, _ = model.solve()
    if flag > 0 and not np.isfinite(x).all():
        return None, NON_FINITE
    return x, flag


def warm_or_fresh(model, H, f, A, upper, lower, fresh: Callable, solved: Callable[[int], bool]):
    """(model to keep or None, x, exit flag): the kept ``model`` updated with this QP and solved
    from its last working set, and if that fails, ``fresh()`` (a new model, or (None, flag))
    solved cold. Warm starts may make a solve faster, never fail it."""
    if model is not None:
        update(model, H, f, A, upper, lower)
        x, flag = solve(model)
        if solved(flag):
            return model, x, flag
        log.debug("warm-started DAQP exit flag %s; solving from a fresh model", flag)
    model, flag = fresh()
    if model is None:
        return None, None, flag
    x, flag = solve(model)
    return (model if solved(flag) else None), x, flag
