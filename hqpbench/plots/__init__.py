"""Figures from run folders only: never re-simulates, never reloads the robot, never solves.

Run folders are read through ``hqpbench.run_folder`` (the documented, versioned format), so
that old runs are drawn by newer versions; the 2-D illustrations draw sets that
``hqpbench.illustration_sets`` computed.
"""

from .figures import PAPER_EXPERIMENTS, open_runs, plot_illustrations, plot_runs

__all__ = ["PAPER_EXPERIMENTS", "open_runs", "plot_illustrations", "plot_runs"]
