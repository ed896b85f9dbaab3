"""The errors of an architecture comparison: each names the case file at fault."""

from __future__ import annotations

from pathlib import Path

from backsim.errors import BacksimError

__all__ = ["ArchitectureError", "DutyCycleMismatch"]


class ArchitectureError(BacksimError, ValueError):
    """A case of an architecture comparison cannot be compared: it fails to load, to
    build or to simulate. ``path`` is its case file; the message starts with it."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = str(path)
        # A case's own errors (CaseError) name the file already: say it once.
        text = problem if problem.startswith(self.path) else f"{self.path}: {problem}"
        super().__init__(text)


class DutyCycleMismatch(ArchitectureError):
    """Two cases that do not share a duty cycle: another interval, other phases or a
    reference signal of one that the other does not have. ``other`` is the case file
    it was compared with."""

    def __init__(self, path: str | Path, other: str | Path, difference: str) -> None:
        self.other = str(other)
        super().__init__(
            path,
            f"its duty cycle is not the one of {other}: {difference}. The cases of an "
            "architecture comparison share one duty cycle: the same references (points "
            "or steps, units, filters; the prescribed variables may have other names), "
            "the same phases and the same interval.",
        )
