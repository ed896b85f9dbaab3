"""The architecture table: one row per architecture (a variant of a case) with what
its drive takes from the supply on the shared duty cycle.

Columns, SI units in their names:

- ``case`` (the subfolder of the case's files), ``case_file``, ``variant``;
- ``energy_in_J``, the energy drawn over the whole cycle, and ``energy_in_PHASE_J`` per
  phase (the difference of the case's ``[report] energy_in`` at the phase bounds);
- ``energy_mech_J``, the work delivered to the load;
- ``loss_KIND_J`` for every kind of loss any case books (NaN where this case books none
  of that kind) and ``losses_total_J``, the sum of the case's own kinds;
- ``regenerated_J``, the energy sent back to the supply (``[report] regenerated``; NaN
  where the case names none: a drive that cannot send energy back, such as a valve fed
  by a pump);
- ``peak_power_in_W`` and ``t_peak_power_in_s``: the largest power drawn
  (``[report] power_in``, else the derivative of ``energy_in`` where it is a state of
  the model) and when, located between output points by the integrator (the
  simulator watches it, :func:`backsim.studies.evaluate.watched`); NaN where the case
  has neither;
- ``limits_broken``, the number of limits (a variable's lower or upper bound) broken
  at least once, and ``limits_broken_names``, their variables, comma-separated.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from backsim.studies.case import Case, Phase, convert
from backsim.studies.evaluate import VariantRun

__all__ = ["Architecture", "architecture_rows", "loss_column", "loss_kinds", "phase_column"]

NAN = math.nan


@dataclass(frozen=True, eq=False)
class Architecture:
    """One architecture: variant ``run`` of ``case``, whose files lie in the
    subfolder ``folder``; ``label`` names it in tables and figures (the case's title
    and the variant's label)."""

    label: str
    folder: str
    case: Case
    run: VariantRun

    @property
    def short_label(self) -> str:
        """``FOLDER: variant label``, for legends (the printed table lists the case file
        behind each folder name)."""
        return f"{self.folder}: {self.run.variant.label}"

    @property
    def power(self) -> str | None:
        """The variable of the power drawn [W] (``report.power_in``), or None."""
        return self.case.report.power_in


def phase_column(phase: Phase) -> str:
    """The column of the energy drawn in ``phase`` [J]."""
    return f"energy_in_{phase.name}_J"


def loss_column(kind: str) -> str:
    """The column of the loss of ``kind`` [J]."""
    return f"loss_{kind}_J"


def loss_kinds(architectures: Sequence[Architecture]) -> tuple[str, ...]:
    """The kinds of loss that any of the architectures books, in order of appearance."""
    return tuple(dict.fromkeys(k for a in architectures for k in a.case.report.losses))


def architecture_rows(
    architectures: Sequence[Architecture], phases: Sequence[Phase]
) -> list[dict[str, Any]]:
    """One row (column -> value, see the module) per architecture, the energies in J
    and the power in W; ``phases`` are the shared phases of the duty cycle."""
    kinds = loss_kinds(architectures)
    return [_row(a, phases, kinds) for a in architectures]


def _row(a: Architecture, phases: Sequence[Phase], kinds: Sequence[str]) -> dict[str, Any]:
    case, run = a.case, a.run
    report = case.report

    def joules(value: float | None, variable: str | None) -> float:
        if value is None or variable is None:
            return NAN
        return convert(value, case.unit(variable), "J")

    total = run.total
    row: dict[str, Any] = {
        "architecture": a.label,
        "case": a.folder,
        "case_file": str(case.path),
        "variant": run.name,
        "energy_in_J": joules(total.energy_in, report.energy_in),
    }
    for p in phases:
        row[phase_column(p)] = joules(run.phases[p.name].energy_in, report.energy_in)
    row["energy_mech_J"] = joules(total.energy_out, report.energy_mech)
    for kind in kinds:
        row[loss_column(kind)] = joules(total.losses.get(kind), report.losses.get(kind))
    row["losses_total_J"] = sum(
        joules(total.losses[kind], var) for kind, var in report.losses.items()
    )
    row["regenerated_J"] = joules(total.regenerated, report.regenerated)
    # Net: what the supply gave less what came back (the energy drawn where none can).
    row["net_energy_in_J"] = row["energy_in_J"] - (
        0.0 if report.regenerated is None else row["regenerated_J"]
    )
    peak, when = _peak_power(a)
    row["peak_power_in_W"] = peak
    row["t_peak_power_in_s"] = when
    broken: dict[str, set[str]] = {}
    for v in run.violations:
        broken.setdefault(v.bound.variable, set()).add(v.bound.side)
    row["limits_broken"] = sum(len(sides) for sides in broken.values())
    row["limits_broken_names"] = ", ".join(
        f"{name} ({', '.join(sorted(sides))})" for name, sides in sorted(broken.items())
    )
    return row


def _peak_power(a: Architecture) -> tuple[float, float]:
    """The largest power drawn [W] and its time [s]; NaN where the case names none."""
    result = a.run.result
    if a.power is None or a.power not in result.series:
        return NAN, NAN
    e = result.extreme(a.power)  # watched: located between output points
    return convert(e.max, result.unit(a.power) or "W", "W"), e.t_max
