"""The robustness study: the same controller on a plant that is not the one it was
designed for.

Each change of the case's ``[control.robustness]`` table (``m = "+20 %"``) is one run of
the closed loop, built once (:class:`~.runs.LoopSimulator`): the plant's parameter at
its design value times ``1 + change``, everything else as designed. The controller does
not know: its gains, its feedforward and its references are those of the nominal
backward run, and the plant starts where the nominal backward run starts. Each row
gives the tracking error (max and RMS over the run), the energy drawn against the
nominal closed loop, the saturation time, the violations and the loop's poles; a run
that fails (the loop diverges, a limit the model cannot leave) is a row that says why.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from backsim.simulate import SimulationError
from backsim.studies.case import ParameterChange, Variant
from backsim.studies.track.metrics import TOTAL
from backsim.studies.track.runs import LoopRun, LoopSimulator

__all__ = ["RobustnessRow", "robustness"]


@dataclass(frozen=True, eq=False)
class RobustnessRow:
    """One change: the parameter's ``value`` [its unit] in the run, the closed-loop
    ``run`` (None if it failed, ``failure`` then says why) and, beside the nominal
    closed loop ``nominal``, the change of the energy drawn."""

    change: ParameterChange
    value: float
    unit: str
    run: LoopRun | None
    nominal: LoopRun
    failure: str = ""

    @property
    def energy_change_pct(self) -> float:
        """The energy drawn against the nominal closed loop's [%] (NaN: failed)."""
        if self.run is None:
            return math.nan
        base = self.nominal.run.total.energy_in
        return 100.0 * (self.run.run.total.energy_in - base) / base if base else math.nan

    def to_dict(self) -> dict[str, object]:
        """Plain data for ``summary.json`` and a row of ``robustness.csv``."""
        whole = self.run.tracking[TOTAL] if self.run is not None else None
        return {
            "change": self.change.label,
            "parameter": self.change.parameter,
            "relative_change": self.change.change,
            "value": self.value,
            "unit": self.unit,
            "max_error": whole.max_error if whole else None,
            "rms_error": whole.rms_error if whole else None,
            "saturated_s": whole.saturated_s if whole else None,
            "energy_in_J": self.run.run.total.energy_in if self.run else None,
            "energy_change_pct": self.energy_change_pct,
            "violations": len(self.run.run.violations) if self.run else None,
            "stability": self.run.stability.verdict if self.run else None,
            "largest_pole_real_part_per_s": self.run.stability.worst if self.run else None,
            "failure": self.failure,
        }


def robustness(
    simulator: LoopSimulator,
    variant: Variant,
    nominal: LoopRun,
    changes: tuple[ParameterChange, ...],
    units: dict[str, str],
    progress: Callable[[str], None] | None = None,
) -> tuple[RobustnessRow, ...]:
    """One run of ``simulator`` per change of ``variant``'s parameters (``units``: the
    parameters' units), each beside the ``nominal`` run; ``progress`` is told the
    label of each change before it runs."""
    rows = []
    for k, change in enumerate(changes):
        if progress is not None:
            progress(change.label)
        values = dict(variant.parameters)
        values[change.parameter] *= 1.0 + change.change
        label = f"{variant.label}, {change.label}"
        try:
            run: LoopRun | None = simulator.run(f"robustness{k + 1}", label, values)
            failure = ""
        except SimulationError as err:
            run, failure = None, " ".join(str(err).split())
        unit = units[change.parameter]
        rows.append(RobustnessRow(change, values[change.parameter], unit, run, nominal, failure))
    return tuple(rows)
