"""What a user hands the simulator: numbers with units, and names.

Wherever the Python API takes a number (an interval, an output step, a parameter, a
start value, a limit) it also takes a quantity: a string such as ``"2 s"``,
``"300 g"`` or ``"150 bar"`` (the grammar of :func:`backsim.units.parse_quantity`), or a
pint quantity. A quantity is converted to the model's unit of what it gives (its
declared unit, which is SI) and refused, naming what it is for, when its dimension is
not that unit's. A bare number is taken to be in the model's unit already.

Example
-------
>>> from backsim.simulate.inputs import in_unit
>>> in_unit("300 g", "kg", "parameter m")
0.3
>>> in_unit(0.3, "kg", "parameter m")
0.3
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable
from typing import Any

from backsim.errors import BacksimError
from backsim.units import UnitError, convert, dimension, parse_quantity, parse_unit

__all__ = [
    "Amount",
    "QuantityError",
    "UnknownNameError",
    "did_you_mean",
    "in_unit",
    "seconds",
    "unknown_name",
]

#: A number in the model's unit, a quantity string (``"2 s"``) or a pint quantity.
Amount = float | int | str | Any


class QuantityError(BacksimError, ValueError):
    """A value given to the simulator is not a finite number or a quantity of the
    dimension needed; the message names what it is for, the unit needed and the value."""


class UnknownNameError(BacksimError, KeyError):
    """A name (a parameter, a variable, a state) that the model does not have; the
    message lists the closest names."""

    def __str__(self) -> str:  # a KeyError would show its message in quotes
        return str(self.args[0]) if self.args else ""


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """``"; did you mean a, b?"`` with up to three names of ``known`` close to ``name``,
    or ``""`` if none is close."""
    close = difflib.get_close_matches(name, list(known), n=3)
    return f"; did you mean {', '.join(close)}?" if close else ""


def unknown_name(what: str, name: str, known: Iterable[str]) -> UnknownNameError:
    """The error for ``name``, which is not one of ``known`` (``what``: "parameter", ...),
    with up to three close names as a hint."""
    return UnknownNameError(f"unknown {what} {name!r}{did_you_mean(name, known)}")


def _is_quantity(value: object) -> bool:
    """A pint quantity (of any registry): it has a magnitude and units."""
    return hasattr(value, "magnitude") and hasattr(value, "units")


def _angular_mismatch(given: Any, target: Any) -> bool:
    """Hz given where rad/s is meant, or the reverse: pint takes 1 Hz for 1 rad/s, but
    the two differ by 2*pi."""
    if given.dimensionality != parse_unit("1/s").dimensionality:
        return False
    g, t = str(given), str(target)
    return ("hertz" in g and "radian" in t) or ("radian" in g and "hertz" in t)


def in_unit(value: Amount, unit: str, what: str) -> float:
    """``value`` in ``unit`` (the model's unit of ``what``, such as ``"parameter m"``).

    Parameters
    ----------
    value:
        A number (already in ``unit``), a quantity string (``"300 g"``) or a pint
        quantity.
    unit:
        The unit needed (``"kg"``; ``""`` or ``"1"``: dimensionless, so ``"5 %"`` is
        0.05).
    what:
        What the value is for, as the message should name it.

    Returns
    -------
    float
        The value in ``unit``, finite.

    Raises
    ------
    QuantityError
        ``value`` is not a number or a quantity, is not finite, or has another dimension
        than ``unit`` (Hz and rad/s are told apart).
    """
    shown = unit if unit not in ("", "1") else "1 (no dimension)"
    if isinstance(value, bool):
        raise QuantityError(f"{what}: {value!r} is not a number in {shown}")
    if isinstance(value, (int, float)) or (
        not isinstance(value, str) and not _is_quantity(value) and _is_number(value)
    ):
        number = float(value)
        if not math.isfinite(number):
            raise QuantityError(f"{what}: {value!r} is not a finite number")
        return number
    try:
        if isinstance(value, str):
            number, given = parse_quantity(value)
        elif _is_quantity(value):
            number, given = float(value.magnitude), parse_unit(str(value.units))
        else:
            raise QuantityError(
                f"{what}: {value!r} is neither a number in {shown} nor a quantity "
                f"such as '1.5 {unit or '%'}'"
            )
        target = parse_unit(unit or "1")
        if given.dimensionality != target.dimensionality:
            raise QuantityError(
                f"{what}: {_text(value)} has dimension {dimension(given)}, but its unit "
                f"is {shown} ({dimension(target)})"
            )
        if _angular_mismatch(given, target):
            raise QuantityError(
                f"{what}: {_text(value)} is not in {shown}: Hz and rad/s differ by 2*pi"
            )
        return convert(number, given, target)
    except UnitError as err:
        raise QuantityError(f"{what} [{shown}]: {err}") from None


def seconds(value: Amount, what: str) -> float:
    """``value`` in seconds (a time or a duration: ``"10 ms"`` is 0.01)."""
    return in_unit(value, "s", what)


def _is_number(value: object) -> bool:
    """A numpy scalar or another object that converts to float (not a string)."""
    try:
        float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False
    return True


def _text(value: object) -> str:
    return repr(value) if isinstance(value, str) else f"{value}"
