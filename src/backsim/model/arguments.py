"""Checks of the plain numbers a model element is given (a gain, an order, a time).

Each returns the value as a Python number or raises a :class:`ModelError` that names the
argument and what it must be (``f_cut must be > 0; got -1.0``). An argument with a
declared unit (a time in s, a frequency in Hz) also takes a quantity, a string such as
``"100 ms"`` or a pint quantity, converted by :func:`backsim.units.to_unit`.
"""

from __future__ import annotations

import math
import operator

import numpy as np

from backsim.model.errors import ModelError
from backsim.units import UnitError, to_unit

__all__ = ["check_integer", "check_real"]


def check_integer(name: str, value: object, minimum: int) -> int:
    """``value`` as an int >= ``minimum`` (a bool is refused), or a ModelError naming
    ``name``."""
    expected = f"{name} must be an integer >= {minimum}"
    if isinstance(value, bool):
        raise ModelError(f"{expected}; got {value!r}")
    try:
        n = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise ModelError(f"{expected}; got {value!r}") from None
    if n < minimum:
        raise ModelError(f"{expected}; got {n}")
    return n


def check_real(
    name: str,
    value: object,
    *,
    unit: str | None = None,
    block: str | None = None,
    positive: bool = False,
    nonneg: bool = False,
) -> float:
    """``value`` as a finite float, or a ModelError naming ``block`` and ``name``.

    Parameters
    ----------
    name:
        The argument, as the message names it (``"f_cut"``).
    value:
        A real number (a bool is refused). With ``unit``, also a quantity: a string
        (``"20 Hz"``, ``"100 ms"``) or a pint quantity, converted to ``unit``; a bare
        number is taken to be in ``unit`` already. Without ``unit`` the argument has no
        declared unit and only a number is taken.
    unit:
        The unit of the argument (``"s"``, ``"Hz"``, ``"rad"``), or None.
    block:
        The model element the argument is given to (``"Sine"``), named first in messages.
    positive, nonneg:
        Require ``> 0`` or ``>= 0``.

    Raises
    ------
    ModelError
        Not a number (nor, with ``unit``, a quantity of the dimension of ``unit``; Hz and
        rad/s are told apart), not finite, or out of the required range:
        ``Sine: f (in Hz): '3 m' has dimension [length], but Hz (1 / [time]) is needed``.
    """
    where = f"{block}: {name}" if block else name
    number = isinstance(value, (int, float, np.integer, np.floating))
    if isinstance(value, bool) or not number:
        if unit is None:
            quantity = isinstance(value, str) or hasattr(value, "units")
            plain = " (it has no declared unit)" if quantity else ""
            raise ModelError(f"{where} must be a real number{plain}; got {value!r}")
        try:
            value = to_unit(value, unit)
        except UnitError as err:
            raise ModelError(f"{where} (in {unit}): {err}") from None
    v = float(value)  # type: ignore[arg-type]
    if not math.isfinite(v):
        raise ModelError(f"{where} must be finite; got {v!r}")
    shown = f" {unit}" if unit else ""
    if positive and v <= 0.0:
        raise ModelError(f"{where} must be > 0{shown}; got {v!r}")
    if nonneg and v < 0.0:
        raise ModelError(f"{where} must be >= 0{shown}; got {v!r}")
    return v
