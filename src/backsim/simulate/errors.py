"""Errors raised while simulating; each names the time, the block and what to do."""

from __future__ import annotations

from backsim.errors import BacksimError

__all__ = [
    "SimulationError",
    "ParameterDomainError",
    "InitializationError",
    "InverseUnstableError",
    "NotInvertibleError",
]


class SimulationError(BacksimError, RuntimeError):
    """The simulation failed; ``partial`` holds the result up to the failure (or None)."""

    def __init__(self, message: str, *, time: float | None = None, partial: object = None):
        super().__init__(message)
        self.time = time
        self.partial = partial


class ParameterDomainError(SimulationError):
    """A run's parameter value lies outside the parameter's declared domain (a mass that
    is not > 0, a ratio outside (0, 1]): the run is refused before it starts.

    ``problems`` holds one ``(parameter name, value [SI], sentence)`` per value outside.
    """

    def __init__(
        self, message: str, problems: tuple[tuple[str, float, str], ...], *, time: float
    ) -> None:
        super().__init__(message, time=time)
        self.problems = problems


class InitializationError(SimulationError):
    """No consistent initial point: names the block of equations that failed."""


class InverseUnstableError(SimulationError):
    """The inverse model's internal (zero) dynamics are unstable: non-minimum phase."""


class NotInvertibleError(SimulationError):
    """A freed input has no effect on a prescribed output at a point of the run: the
    system for the highest derivatives is singular there, and no inverse exists."""
