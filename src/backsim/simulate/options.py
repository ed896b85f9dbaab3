"""Settings of a simulation run: interval, output grid, tolerances and work limits."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from backsim.compiler.errors import BuildError

__all__ = ["SimulationOptions", "Limit", "MIN_STEPS"]

#: With ``max_step=None`` the integrator takes at least this many steps over a run.
MIN_STEPS = 500

#: A limit of a variable: a number in SI units, the name of the parameter that gives it
#: (resolved with the run's parameter values), or None for no limit on that side.
Limit = float | str | None


@dataclass(frozen=True)
class SimulationOptions:
    """Integration settings.

    Parameters
    ----------
    t_end, t_start:
        The simulated interval [s].
    output_step, n_points:
        The output grid: a step [s], or a number of equally spaced points. The grid only
        says where results are *recorded*: the integration, the events, the limit checks
        and the extremes do not depend on it.
    output_times:
        Times [s] that are output points too, whatever the grid: phase bounds, so that
        the cumulated energies there are read exactly (:meth:`Result.summary`).
    rtol, atol:
        Relative and absolute tolerance of the integrator (``atol`` applies to the
        variables scaled by their nominal values); each between 0 and 1.
    max_step:
        Largest integrator step [s]. None: 1/:data:`MIN_STEPS` of the interval. Root
        finding sees a switch, a limit crossing or an extreme only if it does not begin
        and end inside one step; this bound makes anything lasting longer than a few
        hundredths of a percent of the run visible, whatever the output grid.
    max_num_steps:
        Integrator steps per call of IDA, a chunk: after that many steps without
        reaching the next output point, the run checks its work limit (``max_work``),
        the wall-clock guard and Ctrl-C, and goes on in the same integrator session, so
        a coarse output grid needs no more of them. Only a chunk whose steps together
        got less far than a small fraction of the largest step (``max_step``; the
        fraction is ``backsim.simulate.run.CRAWL``) is a crawl, as where an
        inverse ceases to exist and the integrator grinds with tiny steps: the run
        restarts there, then crosses loosely, then stops; the same on every machine.
    max_work:
        Most evaluations of the model's residual in one run: the deterministic limit of
        a run's work, whatever its output grid. A run stopped by it says so; raise it
        for a long run at a tight tolerance.
    max_events:
        Most mode switches in one run (a chattering switch ends the run).
    check_stability:
        Refuse an inverse whose internal (zero) dynamics are unstable at the start, and
        warn where they become unstable along the run.
    max_wall_s:
        Last-resort guard on wall-clock time [s] (None: none). A run stopped by it says
        so; its result depends on the machine's load, so studies do not use it.
    jit:
        Compile the model's functions to machine code with the C compiler (``gcc`` or
        ``$CC``), cached on disk by the model's structure. None: when a compiler is found
        (``BACKSIM_JIT=0`` in the environment turns it off).
    watch:
        Extra variables whose extremes are located between output points (by default:
        the states, the freed inputs and every variable with a limit).
    limits:
        Extra limits ``{variable: (lower, upper)}`` watched during the run, beside the
        ``min``/``max`` the model declares; their crossings are located exactly.
    """

    t_end: float
    t_start: float = 0.0
    output_step: float | None = None
    n_points: int = 501
    output_times: tuple[float, ...] = ()
    rtol: float = 1e-8
    atol: float = 1e-10
    max_step: float | None = None
    max_num_steps: int = 5_000
    max_work: int = 2_000_000
    max_events: int = 10_000
    check_stability: bool = True
    max_wall_s: float | None = None
    jit: bool | None = None
    watch: tuple[str, ...] = ()
    limits: tuple[tuple[str, Limit, Limit], ...] = ()

    def __post_init__(self) -> None:
        """Raises :class:`BuildError` for a tolerance that is not a number between 0 and
        1, a count that is not a positive whole number, or an output time outside the
        interval."""
        for name, value in (("rtol", self.rtol), ("atol", self.atol)):
            if not (_is_real(value) and math.isfinite(value) and 0 < value < 1):
                raise BuildError(f"{name} must be a number between 0 and 1, got {value!r}")
        counts = (
            ("n_points", self.n_points),
            ("max_num_steps", self.max_num_steps),
            ("max_work", self.max_work),
            ("max_events", self.max_events),
        )
        for name, count in counts:
            if not (isinstance(count, numbers.Integral) and not isinstance(count, bool)):
                raise BuildError(f"{name} must be a whole number, got {count!r}")
            if count < 1:
                raise BuildError(f"{name} must be at least 1, got {count}")
        eps = 1e-12 * max(1.0, abs(self.t_end))
        for t in self.output_times:
            if not self.t_start - eps <= t <= self.t_end + eps:
                raise BuildError(
                    f"output_times: {t:g} s is outside the simulated interval "
                    f"[{self.t_start:g}, {self.t_end:g}] s"
                )


def _is_real(value: object) -> bool:
    """A real number (not a bool, not a string that looks like one)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)
