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


def one_line_refusal(out: subprocess.CompletedProcess, *parts: str, code: int = 2) -> str:
    """The single stderr line of a refused command, checked to name every one of ``parts``."""
    lines = out.stderr.strip().splitlines()
    assert out.returncode == code and len(lines) == 1, out.stderr
    assert all(part in lines[0] for part in parts), lines[0]
    return lines[0]


def stop_processes(procs) -> None:
    """Terminate ``procs`` (last started first) and wait; kill what does not end in 20 s."""
    for p in procs[::-1]:
        p.terminate()
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
