"""FMI unit definitions: each unit a variable of the FMU declares, with its SI base.

A variable in unit ``m^3/s`` has the FMI unit ``m^3/s`` with ``<BaseUnit m="3" s="-1"/>``;
the k-th time derivative of a quantity gets ``(unit)/s^k``. FMI's base-unit exponents are
integers: a unit with a fractional power (a valve gain in ``m^3/(s*Pa^0.5)``) is declared
by its name alone.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from backsim.units import UnitError, parse_unit, registry

__all__ = ["FmiUnit", "unit_definitions", "unit_label"]

#: FMI's BaseUnit attributes by the name pint gives each SI base unit.
_BASE = {
    "kilogram": "kg",
    "meter": "m",
    "second": "s",
    "ampere": "A",
    "kelvin": "K",
    "mole": "mol",
    "candela": "cd",
    "radian": "rad",
}


@dataclass(frozen=True)
class FmiUnit:
    """A ``<Unit>``: its name, and its SI base (``factor`` times the product of the
    base units to the ``exponents``), or no base (``exponents`` None) where FMI cannot
    state it."""

    name: str
    factor: float = 1.0
    exponents: tuple[tuple[str, int], ...] | None = ()


def unit_label(unit: str, order: int) -> str:
    """The name of the unit of the ``order``-th time derivative of a quantity in ``unit``
    (``""`` for a dimensionless quantity's value): ``m``, ``m/s``, ``(m^3/s)/s^2``."""
    if unit in ("", "1"):
        unit = ""
    if order == 0:
        return unit
    per = "/s" if order == 1 else f"/s^{order}"
    if not unit:
        return f"1{per}"
    simple = not any(c in unit for c in "/*. ")
    return f"{unit}{per}" if simple else f"({unit}){per}"


def unit_definitions(units: Iterable[tuple[str, int]]) -> list[FmiUnit]:
    """The definitions of the units of ``(unit, order)`` pairs (declared unit, order of
    the time derivative), each once, in the order first met."""
    out: dict[str, FmiUnit] = {}
    for unit, order in units:
        label = unit_label(unit, order)
        if label and label not in out:
            out[label] = _definition(label, unit, order)
    return list(out.values())


def _definition(label: str, unit: str, order: int) -> FmiUnit:
    ureg = registry()
    try:
        base = ureg.Quantity(1.0, parse_unit(unit or "1")) / ureg.second**order
        si = base.to_base_units()
    except (UnitError, ValueError, TypeError, AttributeError):
        return FmiUnit(label, exponents=None)  # a unit pint cannot read: named only
    exponents = []
    for name, power in si.unit_items():
        attr = _BASE.get(name)
        if attr is None or float(power) != int(power):
            return FmiUnit(label, exponents=None)
        exponents.append((attr, int(power)))
    return FmiUnit(label, float(si.magnitude), tuple(exponents))
