"""Errors raised while simulating; each names the time, the block and what to do."""

from __future__ import annotations

from backsim.errors import BacksimError

__all__ = [
    "ResultError",
    "SimulationError",
    "ParameterDomainError",
    "InitializationError",
    "InverseUnstableError",
    "NotInvertibleError",
    "UnknownOptionError",
    "LinearizationError",
]


class SimulationError(BacksimError, RuntimeError):
    """The simulation failed.

    Attributes
    ----------
    time:
        The simulation time [s] of the failure, where known (else None).
    partial:
        The :class:`~backsim.simulate.result.Result` up to the failure, or None.
    variant:
        The name of the case variant whose run failed, where a study ran it (else None).
    finished:
        What the study had finished before this run failed (its per-variant runs, in
        order), for the caller to keep; empty outside a study.
    """

    def __init__(
        self,
        message: str,
        *,
        time: float | None = None,
        partial: object = None,
        variant: str | None = None,
        finished: tuple[object, ...] = (),
    ) -> None:
        super().__init__(message)
        self.time = time
        self.partial = partial
        self.variant = variant
        self.finished = finished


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


class ResultError(BacksimError, ValueError):
    """A question the result of a run cannot answer (no values of a variable to take
    the extremes of)."""


class UnknownOptionError(BacksimError, TypeError):
    """A keyword that is not an option of the function it was given to (``rtoll=``);
    the message names the closest options."""


class LinearizationError(BacksimError, ValueError):
    """A linearization that cannot be made as asked (:mod:`backsim.simulate.linearize`):
    an input that no known signal drives, a response that is not proper, no steady state
    or one that is not unique, a time that is not one of the result. The message names
    the variable, equation or time and says what to do."""
