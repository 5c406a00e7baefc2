"""One BLAS thread: hqpbench's QPs are small and dense, and BLAS threads cost more than they give
(measured on 2 cores: the 136-variable cascade of ``bench scaling`` took 14.5 ms a solve with
OpenBLAS's threads, 4.2 ms without; no difference at 34 variables)."""

from __future__ import annotations

import os

#: read by the BLAS libraries when they load: setting them affects this process only if numpy
#: is not imported yet, and every process it starts
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def single_threaded_unless_set() -> None:
    """Set every thread count to 1, unless the user set one of them."""
    if not any(name in os.environ for name in THREAD_VARIABLES):
        for name in THREAD_VARIABLES:
            os.environ[name] = "1"
