"""The progress line of ``backsim sweep`` on stderr: where the sweep stands, redrawn.

The sweep hands a :class:`~backsim.studies.sweep.Progress` to its ``progress`` callable
(:meth:`backsim.studies.study.StudyType.run`); :meth:`ProgressBar.update` is that
callable here. Studies never write to the terminal themselves.
"""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO

from backsim.studies.sweep import Progress

__all__ = ["ProgressBar", "clock"]


def clock(seconds: float | None) -> str:
    """``seconds`` as ``M:SS`` or ``H:MM:SS``; ``--:--`` when unknown."""
    if seconds is None or not math.isfinite(seconds):
        return "--:--"
    s = round(seconds)
    h, rest = divmod(s, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


class ProgressBar:
    """A one-line progress bar on ``stream`` (default stderr), redrawn in place on a
    terminal (at most every 0.1 s); elsewhere (a log, a pipe) one line every
    ``interval_s`` seconds and at the end. ``width``: characters of the bar."""

    #: The shortest time between two redraws on a terminal [s].
    REDRAW_S = 0.1

    def __init__(
        self, stream: TextIO | None = None, interval_s: float = 10.0, width: int = 24
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval_s = interval_s
        self.width = width
        self._last = -math.inf

    def text(self, p: Progress) -> str:
        """The line for ``p``: the bar, done/total, failed, rate, time left."""
        frac = p.done / p.total if p.total else 1.0
        fill = round(frac * self.width)
        bar = "#" * fill + "." * (self.width - fill)
        return (
            f"sweep [{bar}] {p.done}/{p.total} done, {p.failed} failed, "
            f"{p.rate:.2f}/s, {clock(p.eta_s)} left"
        )

    def update(self, p: Progress) -> None:
        """Show ``p`` if it is time to (always when ``p.final``, which ends the line)."""
        now = time.monotonic()
        if self.tty:
            if p.final or now - self._last >= self.REDRAW_S:
                end = "\n" if p.final else ""
                self.stream.write("\r" + self.text(p) + "\033[K" + end)
                self.stream.flush()
                self._last = now
        elif p.final or now - self._last >= self.interval_s:
            self.stream.write(self.text(p) + "\n")
            self.stream.flush()
            self._last = now
