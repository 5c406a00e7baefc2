"""SIGINT, SIGTERM and SIGHUP during a run: the first stops the loop, later ones wait.

The first signal raises ``RunInterrupted`` (a KeyboardInterrupt) inside the control loop, so
the run ends as "interrupted" with every step kept; any further signal (a second Ctrl-C 0.3 s
later, a SIGTERM from a scheduler) is only noted while the folder's final files are written,
so it cannot leave them half written.
"""

from __future__ import annotations

import contextlib
import signal
import threading

SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by a signal; ``signum`` says which (exit status 128 + signum)."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(self.signal_name)

    @property
    def signal_name(self) -> str:
        return signal_name(self.signum)


def signal_name(signum: int) -> str:
    return signal.Signals(signum).name


class _Handler:
    def __init__(self):
        self.armed = True  # the next signal raises; once it has, signals are only noted
        self.noted: int | None = None
        self.fired: int | None = None  # the signal that stopped the run, if any

    def __call__(self, signum, frame):
        if self.armed:
            self.armed = False
            self.fired = signum
            raise RunInterrupted(signum)
        self.noted = signum

    def check(self) -> None:
        """Raise again at a step boundary if the first RunInterrupted was swallowed by the code
        it landed in (a library that catches BaseException): the run must stop all the same."""
        if self.fired is not None:
            raise RunInterrupted(self.fired)

    def hold(self) -> None:
        """From now on, note signals instead of raising them."""
        self.armed = False


@contextlib.contextmanager
def interrupt_signals(exiting: bool = False):
    """Install the handler for the run (main thread only; elsewhere signals are not ours).

    ``exiting``: the caller exits once the run ends (see :func:`exit_guard`), so after an
    interrupt the signals stay ignored instead of going back to their old handlers.
    """
    handler = _Handler()
    if threading.current_thread() is not threading.main_thread():
        yield handler
        return
    previous = {sig: signal.signal(sig, handler) for sig in SIGNALS}
    try:
        yield handler
    except KeyboardInterrupt:
        handler.hold()
        raise
    finally:
        for sig, old in previous.items():
            # restoring the default handler would let a late signal kill a process on its way out
            signal.signal(sig, signal.SIG_IGN if exiting and not handler.armed else old)


def exit_guard():
    """For a command that exits when its run ends: a second Ctrl-C that lands after the run's
    handler is gone (while the command prints its last lines, or during interpreter shutdown)
    must not turn a clean exit 130 into death by signal. Any other ending restores the handlers."""
    return interrupt_signals(exiting=True)
