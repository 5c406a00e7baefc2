"""Figures from run folders only: never re-simulates, never imports the control loop.

The run folder's documented format (``hqpbench/run_folder.py``) is the only input,
so that old runs can be plotted by newer versions.
"""

from .figures import PAPER_EXPERIMENTS, plot_illustrations, plot_runs
from .run_data import RunData

__all__ = ["PAPER_EXPERIMENTS", "RunData", "plot_illustrations", "plot_runs"]
