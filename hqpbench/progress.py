"""Progress of long commands, for the CLI: a bar with its ETA on a terminal, and off one (a log
file, CI) a plain line every few seconds, so that a log neither stays silent nor fills with
carriage returns."""

from __future__ import annotations

import sys
import time

import click

LOG_EVERY = 5.0  # [s] between two lines off a terminal


class Progress:
    """``with Progress(total, label) as p: p.update(n, item)``; ``describe(item)`` adds text."""

    def __init__(self, total: int, label: str, describe=None, hidden: bool = False, unit: str = "steps",
                 stream=None):
        self.total, self.label, self.describe, self.hidden, self.unit = total, label, describe, hidden, unit
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.done, self._bar = 0, None
        self._start = self._last = time.monotonic()  # the first line after LOG_EVERY: its ETA means something

    def __enter__(self) -> Progress:
        if self.tty and not self.hidden:
            self._bar = click.progressbar(length=self.total, label=self.label, file=self.stream, show_eta=True,
                                          show_percent=True, item_show_func=self.describe).__enter__()
        return self

    def update(self, n: int, item=None) -> None:
        self.done += n
        if self.hidden:
            return
        if self._bar is not None:
            self._bar.update(n, item)
            return
        now = time.monotonic()
        if now - self._last >= LOG_EVERY or self.done >= self.total:
            self._last = now
            self._line(item, now)

    def _line(self, item, now: float) -> None:
        elapsed = now - self._start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = f", about {(self.total - self.done) / rate:.0f} s left" if rate > 0 and self.done < self.total else ""
        extra = self.describe(item) if self.describe is not None and item is not None else ""
        click.echo(f"{self.label}: {self.done}/{self.total} {self.unit} ({100 * self.done / max(1, self.total):.0f} %"
                   f"{eta}){'  ' + extra if extra else ''}", file=self.stream)

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)
