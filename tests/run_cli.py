"""The one way the tests run the command line: ``python -m hqpbench.cli ARGS`` in a new
process (the exit code, stdout and stderr are what a user sees)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def hqpbench(*args, cwd=None, timeout: float = 600, python=None, **kw) -> subprocess.CompletedProcess:
    """Run hqpbench with ``args`` (paths become text) and return the finished process."""
    return subprocess.run([str(python or sys.executable), "-m", "hqpbench.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout, **kw)
