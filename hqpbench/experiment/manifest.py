"""What a run folder's manifest records about the software and the machine."""

from __future__ import annotations

import functools
import hashlib
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

from .. import __version__
from ..robot.known_robots import robots_dir

KEY_PACKAGES = ("numpy", "scipy", "cvxpy", "clarabel", "osqp", "daqp", "pybullet", "python-can", "cantools",
                "pyyaml", "matplotlib", "click")


# The three facts below describe the code this process loaded, which cannot change while it
# runs: computed once per process (a sweep worker makes hundreds of runs; 25 ms each otherwise).
@functools.cache
def _versions(names: tuple[str, ...]) -> tuple:
    out = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return tuple(out.items())


def package_versions(names: tuple[str, ...] = KEY_PACKAGES) -> dict[str, str | None]:
    """Installed version of each package (None: not installed)."""
    return dict(_versions(tuple(names)))


def git_state() -> dict | None:
    state = _git_state()
    return dict(state) if state is not None else None


@functools.cache
def _git_state() -> tuple | None:
    """Commit and dirty flag of the hqpbench source checkout, when it is one."""
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return None
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True, timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return (("commit", commit), ("dirty", bool(status.strip())))


@functools.cache
def source_digest() -> str:
    """SHA-256 over the hqpbench package's code and data and the shipped robot files.

    Two runs with the same digest, configuration and package versions were made by the same
    software, whether or not it is a git checkout and whatever its uncommitted changes.
    """
    package = Path(__file__).resolve().parents[1]
    files = [(package, p) for p in package.rglob("*") if p.suffix in (".py", ".dbc")]
    robots = robots_dir()
    if robots.is_dir():
        files += [(robots, p) for p in robots.rglob("*") if p.suffix in (".urdf", ".yaml", ".py")]
    digest = hashlib.sha256()
    for root, path in sorted(files, key=lambda item: (str(item[0]), str(item[1]))):
        digest.update(f"{root.name}/{path.relative_to(root).as_posix()}\0".encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def software(command: list[str] | None) -> dict:
    """The software and machine a run or a study was made with, and its command (the run
    folder's writer adds the format version, the status and the times)."""
    return {
        "hqpbench_version": __version__,
        "packages": package_versions(),
        "git": git_state(),
        "source_digest": source_digest(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "machine": platform.machine(),
        "command": command if command is not None else sys.argv,
    }
