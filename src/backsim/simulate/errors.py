"""Errors raised while simulating; each names the time, the block and what to do."""

from __future__ import annotations

__all__ = [
    "SimulationError",
    "InitializationError",
    "InverseUnstableError",
    "NotInvertibleError",
]


class SimulationError(RuntimeError):
    """The simulation failed; ``partial`` holds the result up to the failure (or None)."""

    def __init__(self, message: str, *, time: float | None = None, partial: object = None):
        super().__init__(message)
        self.time = time
        self.partial = partial


class InitializationError(SimulationError):
    """No consistent initial point: names the block of equations that failed."""


class InverseUnstableError(SimulationError):
    """The inverse model's internal (zero) dynamics are unstable: non-minimum phase."""


class NotInvertibleError(SimulationError):
    """A freed input has no effect on a prescribed output at a point of the run: the
    system for the highest derivatives is singular there, and no inverse exists."""
