"""Time spent inside some functions of a module while a block runs, for the benchmarks that
split a step or a solve into the part a library takes and the part that is hqpbench's own."""

from __future__ import annotations

import contextlib
import time


@contextlib.contextmanager
def calls_timed(module, names):
    """Replace ``module``'s functions ``names`` by timed wrappers while the block runs; yields
    a one-element list of the seconds spent inside them, added to as the calls return (the
    caller may reset it, e.g. once a step)."""
    spent = [0.0]
    originals = {name: getattr(module, name) for name in names}

    def timed(fn):
        def call(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[0] += time.perf_counter() - t0
        return call

    try:
        for name, fn in originals.items():
            setattr(module, name, timed(fn))
        yield spent
    finally:
        for name, fn in originals.items():
            setattr(module, name, fn)
