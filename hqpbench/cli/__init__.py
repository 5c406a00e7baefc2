"""The ``hqpbench`` command line: parses, calls one library function, prints.

One module per subject registers its commands on the group (``app.cli``): solving, runs,
hil, studies, bench. Nothing here opens a bus, loads PyBullet or polls (docs/architecture.md).
"""

from . import bench, benchmark, hil, runs, solving, studies  # noqa: F401 - each registers its commands
from .app import EXIT_BAD_INPUT, EXIT_CAN, EXIT_SOLVE_FAILED, EXIT_UNAVAILABLE, cli, exit_codes, main

__all__ = ["EXIT_BAD_INPUT", "EXIT_CAN", "EXIT_SOLVE_FAILED", "EXIT_UNAVAILABLE", "cli", "exit_codes", "main"]
