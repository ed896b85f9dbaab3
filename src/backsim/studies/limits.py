"""The limits of a case: its ``[limits]`` and the min/max its model declares.

What a limit and a violation are, and how violation windows are found, is the
simulator's (:mod:`backsim.simulate.limits`; its names are re-exported here). What is
the case's: the bounds of the case file's ``[limits]`` (numbers in the model's units
or parameter names) together with the ``min``/``max`` its model declares, resolved for
one variant's parameters, on the preferred name of each quantity (``aliases``), the
same bound found in both kept once with both sources (``"case"``, ``"model"``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from backsim.simulate.limits import (
    TOLERANCE,
    Aliases,
    Bound,
    DeclaredLimit,
    Violation,
    find_violations,
    resolve_limits,
)
from backsim.studies.case import Limit, ModelVariable

__all__ = [
    "TOLERANCE",
    "Aliases",
    "Bound",
    "Violation",
    "find_violations",
    "resolve_bounds",
]


def resolve_bounds(
    limits: Iterable[Limit],
    variables: Mapping[str, ModelVariable],
    parameters: Mapping[str, float],
    aliases: Aliases | None = None,
) -> tuple[Bound, ...]:
    """Every bound of the case's ``limits`` and of the model's declared min/max, with
    parameter names replaced by their values in ``parameters``. Bounds on names that
    stand for the same quantity (``aliases``) are expressed on its preferred name, and
    duplicates are merged."""
    declared: list[DeclaredLimit] = []

    def add(variable: str, side: str, raw: float | str | None, source: str, label: str) -> None:
        if raw is not None:
            declared.append(DeclaredLimit(variable, side, raw, source, label))

    for lim in limits:
        add(lim.variable, "lower", lim.lower, "case", lim.label)
        add(lim.variable, "upper", lim.upper, "case", lim.label)
    for var in variables.values():
        add(var.name, "lower", var.min, "model", var.description)
        add(var.name, "upper", var.max, "model", var.description)
    units = {name: var.unit for name, var in variables.items()}
    return resolve_limits(declared, units, parameters, aliases)
