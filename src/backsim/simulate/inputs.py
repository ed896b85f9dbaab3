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

from collections.abc import Iterable
from typing import Any

from backsim.errors import BacksimError, did_you_mean
from backsim.units import UnitError, to_unit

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


def unknown_name(what: str, name: str, known: Iterable[str]) -> UnknownNameError:
    """The error for ``name``, which is not one of ``known`` (``what``: "parameter", ...),
    with up to three close names as a hint."""
    return UnknownNameError(f"unknown {what} {name!r}{did_you_mean(name, known)}")


def in_unit(value: Amount, unit: str, what: str) -> float:
    """``value`` in ``unit`` (the model's unit of ``what``, such as ``"parameter m"``):
    :func:`backsim.units.to_unit`, its message prefixed with ``what``.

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
        The value converted to ``unit`` (finite), as :func:`backsim.units.to_unit` reads it.

    Raises
    ------
    QuantityError
        ``value`` is not a number or a quantity, is not finite, or has another dimension
        than ``unit`` (Hz and rad/s are told apart).
    """
    try:
        return to_unit(value, unit)
    except UnitError as err:
        raise QuantityError(f"{what}: {err}") from None


def seconds(value: Amount, what: str) -> float:
    """``value`` in seconds (a time or a duration: ``"10 ms"`` is 0.01)."""
    return in_unit(value, "s", what)
