"""Sweeps and tuning: variants of an experiment, their metrics, Optuna, and where they run.

A variant is an ordinary run made with ``run_experiment`` (the call of ``hqpbench run``), and
every metric is read back from its run folder through ``RunFolder``. Engines: this process, a
local process pool (default), or a Dask distributed cluster.
"""

from .spec import SweepSpec, TuneSpec, load_sweep, load_tune
from .sweep import SweepResult, run_sweep

__all__ = ["SweepResult", "SweepSpec", "TuneSpec", "load_sweep", "load_tune", "run_sweep"]
