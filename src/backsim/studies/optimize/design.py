"""The design space of an optimization: parameters varied within bounds.

A design variable is a parameter of the model with a lower and an upper bound [the
parameter's unit]. The search works on normalized coordinates in ``[0, 1]``, linear, or
logarithmic where the bounds span a factor of :data:`LOG_SPAN` or more (a valve
coefficient from 2e-8 to 5e-7 is searched as evenly per decade as an area is per cm^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from backsim.errors import did_you_mean
from backsim.studies.case import (
    Case,
    Reader,
    convert,
    parameter_value,
    text_number,
    written_unit,
)

__all__ = [
    "LOG_SPAN",
    "DesignVariable",
    "parse_design",
    "parse_design_option",
]

#: Log coordinates for a design parameter whose bounds span at least this factor.
LOG_SPAN = 10.0


@dataclass(frozen=True)
class DesignVariable:
    """A design parameter ``name`` varied within ``[lower, upper]`` [``unit``, the
    model's]; shown in ``display_unit`` (the unit its lower bound was written in);
    searched on a log scale if ``log``."""

    name: str
    lower: float
    upper: float
    unit: str
    display_unit: str
    log: bool = False

    def to_value(self, z: float) -> float:
        """The value [unit] at normalized coordinate ``z`` (clipped to [0, 1])."""
        z = min(1.0, max(0.0, float(z)))
        if self.log:
            return float(self.lower * (self.upper / self.lower) ** z)
        return float(self.lower + z * (self.upper - self.lower))

    def to_coordinate(self, value: float) -> float:
        """The normalized coordinate of ``value`` [unit] (outside [0, 1] if out of bounds)."""
        if self.upper == self.lower:
            return 0.0
        if self.log:
            return math.log(value / self.lower) / math.log(self.upper / self.lower)
        return (value - self.lower) / (self.upper - self.lower)

    def shown(self, value: float) -> float:
        """``value`` [unit] in the display unit."""
        return convert(value, self.unit, self.display_unit)


def parse_design(
    case: Case,
    name: str,
    lower: object,
    upper: object,
    key: str = "--design",
) -> DesignVariable:
    """The design variable ``name`` in ``[lower, upper]``.

    Parameters
    ----------
    case
        The case file whose model has the parameter ``name``.
    lower, upper
        Each bound a number in the model's unit of the parameter or a string with a unit
        (``"3 cm^2"``, ``"100bar"``).
    key
        What the messages name: the option or the case file's key.

    Raises
    ------
    CaseError
        No such parameter, a bound of the wrong dimension, or ``lower >= upper``.
    """
    r = Reader(case.path)
    params = case.model.parameters
    if name not in params:
        hint = did_you_mean(name, params)
        raise r.error(
            key,
            f"the model {case.model.name!r} has no parameter {name!r}{hint}",
            "NAME=LOW:HIGH with NAME a parameter of the model",
        )
    parameter = params[name]
    unit = parameter.unit
    what = f"a bound of parameter {name} [{unit}]"
    lo = parameter_value(r, text_number(lower), key, parameter, what=what)
    hi = parameter_value(r, text_number(upper), key, parameter, what=what)
    if not lo < hi:
        raise r.error(key, f"{name}: the lower bound is not below the upper bound", "LOW < HIGH")
    log = lo > 0.0 and hi / lo >= LOG_SPAN
    return DesignVariable(name, lo, hi, unit, written_unit(lower, unit), log)


def parse_design_option(case: Case, text: str, key: str = "--design") -> DesignVariable:
    """``NAME=LOW:HIGH`` (``A_p=3cm^2:10cm^2``, ``alpha=0.3:1``) as a design variable;
    a bound without a unit is in the model's unit (see :func:`parse_design`)."""
    expected = "NAME=LOW:HIGH, e.g. A_p=3cm^2:10cm^2 or p_S=100bar:300bar"
    name, eq, rng = text.partition("=")
    lo, colon, hi = rng.partition(":")
    if not eq or not colon or not name.strip() or not lo.strip() or not hi.strip():
        raise Reader(case.path).error(key, f"got {text!r}", expected)
    return parse_design(case, name.strip(), lo.strip(), hi.strip(), key)
