"""Where and when a benchmark ran: what a number quoted in the docs carries with it."""

from __future__ import annotations

import datetime
import os
import platform
from importlib import metadata
from pathlib import Path

PACKAGES = ("numpy", "scipy", "cvxpy", "daqp", "clarabel", "osqp", "pybullet")


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict:
    """Date (UTC), CPU, cores, OS, Python and the versions of the numerical packages."""
    from .. import __version__

    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "cpu": _cpu(), "cores": os.cpu_count(), "os": platform.platform(), "python": platform.python_version(),
            "hqpbench": __version__, "packages": versions}


def describe(info: dict) -> str:
    """One line: date, CPU, cores."""
    return f"{info['date'][:10]}, {info['cpu']}, {info['cores']} cores, Python {info['python']}"


def benchmark_file(name: str, command: list[str], result: dict) -> dict:
    """What ``-o FILE`` writes: the benchmark's name, the machine and date, the command that
    reproduces it, and its result (the ``--json`` output)."""
    return {"benchmark": name, "machine": machine(), "command": " ".join(["hqpbench", *command]), "result": result}
