"""How numbers are written for people: the tables of the command line and of the HTML
report, and the amounts in messages.

- :func:`fixed`: a fixed count of decimals (energies [J], times [s], percentages);
- :func:`significant`: five significant digits, an exponent only below 1e-3 or from
  1e6 on in magnitude (peaks, limits, design parameters);
- :func:`with_unit`: a number and its unit, ``"180 bar"``; a dimensionless unit (``""``
  or ``"1"``) is not written (``"x_V <= 1"``, not ``"x_V <= 1 1"``).

A missing value (None), NaN or an infinity is ``-``; a value that rounds to zero is
``0``/``0.0``, never ``-0.0``.

Numerical noise
---------------
The integrator leaves round-off where the exact value is zero: an energy delivered of
-4.3e-10 J in a cycle of kilojoules, an efficiency of -1.2e-11 %. Such a value is
written as zero. The rule: a value whose magnitude is at most :data:`NOISE` (1e-9, the
tolerance of the violation check, :data:`backsim.simulate.limits.TOLERANCE`) times the
*scale* of its quantity is zero, the scale being the largest magnitude of the same
quantity in the same table (the energies of a table, the maximum and minimum of one
peak), which the caller passes as ``scale``. Without a scale nothing is taken for
noise: a lone 1e-12 is written as it is. :func:`fixed` needs no scale for this where
the noise is far below its last decimal, which is the case for energies in J.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

__all__ = ["NOISE", "fixed", "is_noise", "scale_of", "significant", "with_unit"]

#: A value at most this times its quantity's scale is round-off: written as zero.
NOISE = 1e-9


def scale_of(values: Iterable[float | None]) -> float:
    """The largest finite magnitude among ``values`` (None and NaN skipped; 0 if none):
    the scale that :func:`is_noise` compares a value of the same quantity with."""
    finite = [abs(v) for v in values if v is not None and math.isfinite(v)]
    return max(finite, default=0.0)


def is_noise(value: float, scale: float | None) -> bool:
    """Whether ``value`` is round-off of its quantity: its magnitude at most
    :data:`NOISE` times ``scale`` (> 0). Never for no scale or a zero scale."""
    return scale is not None and scale != 0.0 and abs(value) <= NOISE * abs(scale)


def _cleaned(value: float | None, scale: float | None) -> float | None:
    """``value`` as a finite number to write (noise as 0.0), or None for ``-``."""
    if value is None or not math.isfinite(value):
        return None
    return 0.0 if is_noise(value, scale) else float(value)


def fixed(value: float | None, digits: int = 1, scale: float | None = None) -> str:
    """``value`` with ``digits`` decimals: ``"-"`` for None, NaN or an infinity; a value
    that rounds to zero, or is noise against ``scale``, is ``0.0``, never ``-0.0``."""
    v = _cleaned(value, scale)
    if v is None:
        return "-"
    text = f"{v:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text


def significant(value: float | None, scale: float | None = None) -> str:
    """``value`` with five significant digits, an exponent only below 1e-3 or from 1e6
    on in magnitude: ``"-"`` for None, NaN or an infinity, ``"0"`` for zero or noise
    against ``scale``."""
    v = _cleaned(value, scale)
    if v is None:
        return "-"
    if v == 0.0:
        return "0"
    return f"{v:.5g}" if 1e-3 <= abs(v) < 1e6 else f"{v:.4e}"


def with_unit(number: str, unit: str) -> str:
    """``"180 bar"``: a written number and its unit; a dimensionless unit (``""``,
    ``"1"``) and a missing number (``"-"``) get none."""
    return number if unit in ("", "1") or number == "-" else f"{number} {unit}"
