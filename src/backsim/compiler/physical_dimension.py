"""Physical dimensions as exact powers of the SI base dimensions (for the units check).

A :class:`Dimension` is what a unit leaves when its scale is dropped: ``"N"``,
``"kN"`` and ``"kg.m/s^2"`` have one dimension, kg*m/s^2. Powers are fractions, so a
square root halves them exactly (``sqrt(Pa)`` is kg^(1/2)*m^(-1/2)/s). The plane angle
rad has no dimension, as in the SI and pint: ``rad/s`` and ``1/s`` are one dimension.

Example
-------
>>> from backsim.compiler.physical_dimension import Dimension
>>> str(Dimension.of("N.m/rad") * Dimension.of("rad"))
'kg*m^2/s^2 (J or N.m)'
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from backsim.units import parse_unit

__all__ = ["Dimension", "as_fraction", "SECOND", "NO_DIMENSION"]

#: The SI base dimensions (pint's names) and their units, in the order they are written.
_BASE_UNITS = {
    "[mass]": "kg",
    "[length]": "m",
    "[time]": "s",
    "[current]": "A",
    "[temperature]": "K",
    "[substance]": "mol",
    "[luminosity]": "cd",
}
#: Derived SI units named beside a dimension in messages (``kg*m/s^2 (N)``).
_NAMED_UNITS = {
    "N": "N",
    "Pa": "Pa",
    "J": "J or N.m",
    "W": "W",
    "V": "V",
    "Ohm": "Ohm",
    "H": "H",
    "F": "F",
    "C": "C",
    "Wb": "Wb",
    "T": "T",
}
#: The largest denominator of a power read from a float (``0.333333``: 1/3).
MAX_DENOMINATOR = 1000


def as_fraction(value: float) -> Fraction:
    """``value`` as the nearest fraction with a denominator up to
    :data:`MAX_DENOMINATOR` (``0.5`` -> 1/2, ``0.333333`` -> 1/3)."""
    return Fraction(value).limit_denominator(MAX_DENOMINATOR)


def _power_text(base: str, power: Fraction) -> str:
    """``m``, ``m^2``, ``m^(1/2)`` (the notation :func:`backsim.units.parse_unit` reads)."""
    if power == 1:
        return base
    if power.denominator == 1:
        return f"{base}^{power.numerator}"
    return f"{base}^({power})"


def _rank(name: str) -> tuple[int, str]:
    """Where a base dimension is written: the SI order, then any other by name."""
    order = list(_BASE_UNITS)
    return (order.index(name) if name in order else len(order), name)


@dataclass(frozen=True)
class Dimension:
    """A physical dimension: the power of each base dimension (pint's names,
    ``[mass]``, ``[length]``, ``[time]``, ...), exact fractions, zero powers left out.

    ``Dimension.of("N")`` is kg*m/s^2; ``*``, ``/`` and ``**`` (a Fraction) combine
    dimensions; ``str()`` writes them in SI units and names a derived unit where there is
    one: ``kg*m/s^2 (N)``, ``1 (no dimension)``.
    """

    powers: tuple[tuple[str, Fraction], ...] = ()

    @staticmethod
    def from_powers(powers: Mapping[str, Fraction]) -> Dimension:
        """The dimension with these ``powers`` (base dimension -> power)."""
        return Dimension(tuple((k, powers[k]) for k in sorted(powers, key=_rank) if powers[k]))

    @staticmethod
    def of(unit: str | Any) -> Dimension:
        """The dimension of ``unit``: a unit string (the grammar of
        :func:`backsim.units.parse_unit`, ``""`` and ``"1"`` a pure number) or a pint unit.

        Raises :class:`~backsim.units.UnitError` for a string that is not a unit.
        """
        parsed = parse_unit(unit) if isinstance(unit, str) else unit
        dims = parsed.dimensionality
        return Dimension.from_powers({str(k): as_fraction(float(dims[k])) for k in dims})

    @property
    def dimensionless(self) -> bool:
        """True for a pure number (a ratio, rad, %)."""
        return not self.powers

    def __mul__(self, other: Dimension) -> Dimension:
        total = dict(self.powers)
        for name, p in other.powers:
            total[name] = total.get(name, Fraction(0)) + p
        return Dimension.from_powers(total)

    def __truediv__(self, other: Dimension) -> Dimension:
        return self * other ** Fraction(-1)

    def __pow__(self, exponent: Fraction) -> Dimension:
        return Dimension.from_powers({name: p * exponent for name, p in self.powers})

    @property
    def si(self) -> str:
        """The dimension in SI base units: ``kg*m/s^2``, ``kg*m^2/(s^3*A^2)``, ``1``."""
        units = [(_BASE_UNITS.get(name, name.strip("[]")), p) for name, p in self.powers]
        above = "*".join(_power_text(u, p) for u, p in units if p > 0) or "1"
        below = [_power_text(u, -p) for u, p in units if p < 0]
        if not below:
            return above
        return f"{above}/{below[0]}" if len(below) == 1 else f"{above}/({'*'.join(below)})"

    def __str__(self) -> str:
        if self.dimensionless:
            return "1 (no dimension)"
        name = _named().get(self)
        return f"{self.si} ({name})" if name else self.si


@functools.lru_cache(maxsize=1)
def _named() -> dict[Dimension, str]:
    """The dimensions of :data:`_NAMED_UNITS`, read once."""
    return {Dimension.of(unit): shown for unit, shown in _NAMED_UNITS.items()}


#: A pure number.
NO_DIMENSION = Dimension()
#: Time.
SECOND = Dimension.from_powers({"[time]": Fraction(1)})
