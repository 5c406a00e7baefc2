"""Keep C libraries' own prints (OSQP, PyBullet) off the terminal and off machine output."""

from __future__ import annotations

import contextlib
import os
import sys


@contextlib.contextmanager
def c_output_silenced(fds: tuple[int, ...] = (1,)):
    """Point the given file descriptors at /dev/null while the block runs.

    OSQP prints "Polishing not needed" with verbose off and PyBullet prints build banners and
    URDF warnings from C, past Python's ``sys.stdout``; ``hqpbench ... --json`` must stay clean.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(fd) for fd in fds]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(devnull, fd)
        yield
    finally:
        for fd, old in zip(fds, saved):
            os.dup2(old, fd)
            os.close(old)
        os.close(devnull)
