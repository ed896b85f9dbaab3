"""Where a sweep stands: what it hands its ``progress`` callable (the command line
draws it, :mod:`backsim.cli.progress`)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Progress"]


@dataclass(frozen=True)
class Progress:
    """Where a sweep stands: ``total`` variants in the design, ``done`` (``failed`` of
    them), ``resumed``: done before this run; ``elapsed_s`` [s] of this run;
    ``final``: the last report of a sweep that ran variants (its wall time)."""

    total: int
    done: int
    failed: int
    resumed: int
    elapsed_s: float
    final: bool = False

    @property
    def evaluated(self) -> int:
        """Variants evaluated in this run."""
        return self.done - self.resumed

    @property
    def rate(self) -> float:
        """Variants per second in this run."""
        return self.evaluated / self.elapsed_s if self.elapsed_s > 0 else 0.0

    @property
    def eta_s(self) -> float | None:
        """Seconds left at the present rate (None before the first chunk)."""
        return (self.total - self.done) / self.rate if self.rate > 0 else None
