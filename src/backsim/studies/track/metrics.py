"""How well a closed loop tracks, and what it costs beside perfect control.

For a closed-loop run, per phase and over the whole run (:func:`tracking`):

- the tracking error ``e = y - r`` [output unit], the tracked output minus its
  reference (the duty cycle's filtered signal): its largest magnitude (with the time)
  and its RMS value ``sqrt(integral(e^2 dt) / T)`` over the phase's duration ``T``
  (trapezoidal rule on the output points; the events are output points too);
- the saturation time [s]: how long the demanded command lies beyond the actuator's
  range, so that the actuator gives less than the controller asks. The limits are
  events of the run, so each saturated window starts and ends at output points.

Against the backward run of the same variant (perfect control, :func:`against`): the
energy drawn in total and per phase, what the controller adds (J and %), and the
limits it breaks that perfect control keeps.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from backsim.simulate.limits import Violation
from backsim.simulate.result import Result
from backsim.studies.case import Case
from backsim.studies.evaluate import VariantRun
from backsim.studies.track.loop import LoopSignals

__all__ = ["Against", "Tracking", "against", "tracking", "saturated_time"]

#: The name of the whole run among the phases of a tracking table.
TOTAL = "total"


@dataclass(frozen=True)
class Tracking:
    """The tracking of one window ``[start, end]`` [s]: ``max_error`` [output unit]
    (the largest ``|y - r|``, reached at ``t_max`` [s]), ``rms_error`` [output unit],
    ``saturated_s`` [s]."""

    start: float
    end: float
    max_error: float
    t_max: float
    rms_error: float
    saturated_s: float

    def to_dict(self) -> dict[str, float]:
        return {
            "start_s": self.start,
            "end_s": self.end,
            "max_error": self.max_error,
            "t_max_s": self.t_max,
            "rms_error": self.rms_error,
            "saturated_s": self.saturated_s,
        }


def saturated_time(
    t: np.ndarray, demand: np.ndarray, lower: float | None, upper: float | None
) -> float:
    """The time [s] the ``demand`` (over ``t``) spends at or beyond ``lower`` or
    ``upper``: the intervals between output points whose both ends are there (within
    1e-9 of the range, the solver's tolerance on a located limit). 0 without limits."""
    if lower is None or upper is None or len(t) < 2:
        return 0.0
    tol = 1e-9 * max(1.0, upper - lower)
    high, low = demand >= upper - tol, demand <= lower + tol
    both = (high[:-1] & high[1:]) | (low[:-1] & low[1:])
    return float(np.sum(np.diff(t)[both]))


def _window(
    result: Result, signals: LoopSignals, start: float, end: float, limits: tuple[float | None, ...]
) -> Tracking:
    t = result.time
    inside = (t >= start) & (t <= end)
    tw = t[inside]
    e = result[signals.output][inside] - result[signals.setpoint][inside]
    k = int(np.argmax(np.abs(e)))
    rms = math.sqrt(float(np.trapezoid(e * e, tw)) / (end - start)) if end > start else 0.0
    lower, upper = limits
    saturated = saturated_time(tw, result[signals.demand][inside], lower, upper)
    return Tracking(start, end, float(abs(e[k])), float(tw[k]), rms, saturated)


def tracking(
    result: Result,
    signals: LoopSignals,
    case: Case,
    lower: float | None,
    upper: float | None,
) -> dict[str, Tracking]:
    """The tracking of ``result`` in each of the case's phases and over the whole run
    (:data:`TOTAL`), the actuator's range ``[lower, upper]`` (None: unlimited)."""
    windows = {p.name: (p.start, p.end) for p in case.phases}
    windows[TOTAL] = (float(result.time[0]), float(result.time[-1]))
    return {
        name: _window(result, signals, a, b, (lower, upper)) for name, (a, b) in windows.items()
    }


@dataclass(frozen=True)
class Against:
    """A closed-loop run beside perfect control: the energy drawn [J] by the backward
    run (``energy_backward``) and by the closed loop (``energy``), in total and per
    phase (``phases``: name -> (backward, closed loop)), and the violations of limits
    that the backward run keeps (``added``)."""

    energy_backward: float
    energy: float
    phases: Mapping[str, tuple[float, float]]
    added: tuple[Violation, ...]

    @property
    def added_energy(self) -> float:
        """What the controller adds to the energy drawn [J] (negative: it draws less)."""
        return self.energy - self.energy_backward

    @property
    def added_pct(self) -> float:
        """:attr:`added_energy` in % of the backward run's."""
        return 100.0 * self.added_energy / self.energy_backward if self.energy_backward else 0.0

    def to_dict(self) -> dict[str, object]:
        return {
            "energy_in_backward_J": self.energy_backward,
            "energy_in_J": self.energy,
            "added_energy_J": self.added_energy,
            "added_energy_pct": self.added_pct,
            "phases": {
                name: {"energy_in_backward_J": a, "energy_in_J": b, "added_energy_J": b - a}
                for name, (a, b) in self.phases.items()
            },
            "added_violations": [v.to_dict() for v in self.added],
        }


def against(closed: VariantRun, backward: VariantRun) -> Against:
    """``closed`` beside ``backward``: energies, and the violations of ``closed`` on a
    bound (variable and side) that ``backward`` does not violate."""
    kept = {(v.bound.variable, v.bound.side) for v in backward.violations}
    added = tuple(v for v in closed.violations if (v.bound.variable, v.bound.side) not in kept)
    phases = {
        name: (b.energy_in, closed.phases[name].energy_in) for name, b in backward.phases.items()
    }
    return Against(backward.total.energy_in, closed.total.energy_in, phases, added)
