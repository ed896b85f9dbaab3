"""Hermite interpolation: the piecewise polynomial through samples and their derivatives.

Given times ``t_0 < t_1 < ... < t_n`` [s] and, at each, the value ``y_i`` and the first
``m`` time derivatives ``y_i', ..., y_i^(m)``, the Hermite interpolant is, on every interval
``[t_i, t_{i+1}]``, the one polynomial of degree ``2m + 1`` that takes the value and the
``m`` derivatives given at both ends (Burden & Faires, *Numerical Analysis*, ch. 3,
"Hermite interpolation"; ``m = 1`` is the cubic Hermite spline, ``m = 2`` the quintic).
Consequences, used by the tests:

* it reproduces every polynomial of degree <= ``2m + 1`` exactly (to rounding);
* it is ``m`` times continuously differentiable (C^m) at the samples, and the
  ``(m + 1)``-th derivative jumps there;
* for a smooth function its error is ``O(h^(2m + 2))`` in the largest step ``h``
  (``h^4`` for the cubic, ``h^6`` for the quintic).

``m = 0`` (values only) is the piecewise-linear interpolant. :func:`hermite_function`
returns the interpolant as a CasADi function of time, which the known signals of
:mod:`backsim.library.signals` differentiate exactly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import casadi as ca
import numpy as np

from backsim.model.errors import ModelError

__all__ = ["hermite_coefficients", "hermite_function"]


def hermite_coefficients(times: np.ndarray, columns: Sequence[np.ndarray]) -> np.ndarray:
    """The power-basis coefficients of the Hermite interpolant, one row per interval.

    On ``[t_i, t_(i+1)]``, ``h = t_(i+1) - t_i``, ``tau = (t - t_i)/h``, the polynomial
    is ``p_i = sum_k alpha_k tau^k``. Its first ``m + 1`` coefficients are the Taylor
    coefficients at ``t_i``, ``alpha_k = h^k y_i^(k)/k!``; the other ``m + 1`` solve the
    conditions at the right end, ``sum_k alpha_k k!/(k - j)! = h^j y_(i+1)^(j)``
    (j = 0..m), a system whose matrix is the same for every interval. So the value and
    the derivatives given at ``t_i`` are reproduced to rounding, without the loss of
    digits of a conversion from another basis.

    Parameters
    ----------
    times
        Sample times [s], strictly increasing, at least two.
    columns
        ``[y, y', ..., y^(m)]``: the values and the first ``m`` derivatives at ``times``
        (each as long as ``times``; ``y^(k)`` in the unit of ``y`` per s^k).

    Returns
    -------
    numpy.ndarray
        Shape ``(n, 2m + 2)``: row ``i`` holds ``c_0 ... c_(2m+1)`` of
        ``p_i(t) = sum_k c_k (t - t_i)^k`` on ``[t_i, t_(i+1)]``.

    Raises
    ------
    ModelError
        Fewer than two samples, times not strictly increasing, a column of another
        length or a number that is not finite.
    """
    t = np.asarray(times, dtype=float)
    data = np.asarray([np.asarray(c, dtype=float) for c in columns])
    if t.ndim != 1 or t.size < 2:
        raise ModelError("Hermite interpolation needs at least two sample times")
    if data.ndim != 2 or data.shape[1] != t.size:
        raise ModelError(
            f"Hermite interpolation: the values and each derivative must have one entry per "
            f"time ({t.size})"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(data))):
        raise ModelError("Hermite interpolation: times, values and derivatives must be finite")
    h = np.diff(t)
    if np.any(h <= 0.0):
        raise ModelError("Hermite interpolation: times must be strictly increasing")
    m = data.shape[0] - 1
    k = np.arange(2 * m + 2)
    scale = h[None, :] ** np.arange(m + 1)[:, None]  # h^j, shape (m + 1, n)
    factorial = np.array([math.factorial(j) for j in range(m + 1)], dtype=float)[:, None]
    low = scale * data[:, :-1] / factorial  # alpha_0 ... alpha_m
    # d^j/dtau^j tau^k at tau = 1 is k!/(k - j)!: columns k of the low and high halves.
    falling = np.array([[math.perm(int(kk), j) for kk in k] for j in range(m + 1)], dtype=float)
    right = scale * data[:, 1:] - falling[:, : m + 1] @ low
    high = np.linalg.solve(falling[:, m + 1 :], right)  # alpha_(m+1) ... alpha_(2m+1)
    alpha = np.vstack([low, high])
    return np.ascontiguousarray((alpha / h[None, :] ** k[:, None]).T)


def hermite_function(name: str, times: np.ndarray, columns: Sequence[np.ndarray]) -> ca.Function:
    """The Hermite interpolant of ``columns`` (see :func:`hermite_coefficients`) as a
    CasADi function ``y(t)`` of one scalar time [s], meant for ``t`` in
    ``[times[0], times[-1]]`` (outside, the end polynomials are extended).

    The interval is found by an O(log n) lookup, so the expression does not grow with the
    number of samples: a linear interpolant maps ``t`` to its fractional sample index,
    whose floor (held constant by differentiation) selects the interval's row of
    coefficients from a second interpolant, evaluated at the integer row itself, which
    reproduces the stored numbers exactly. ``p_i`` is then evaluated by Horner's rule in
    ``t - t_i``, so ``ca.jacobian`` gives its derivatives exactly.
    """
    t_k = np.asarray(times, dtype=float)
    coef = hermite_coefficients(t_k, columns)
    n, width = coef.shape
    # Row i: (t_i, c_0, ..., c_(2m+1)); a copy of the last row so that every row starts
    # an interval of the row lookup (weight 0 on its right neighbour).
    rows = np.column_stack([t_k[:-1], coef])
    rows = np.vstack([rows, rows[-1:]])
    index = ca.interpolant(f"{name}_index", "linear", [t_k], np.arange(t_k.size, dtype=float))
    table = ca.interpolant(
        f"{name}_rows",
        "linear",
        [np.arange(n + 1, dtype=float)],
        rows.ravel(order="C"),
        {"lookup_mode": ["exact"]},
    )
    t = ca.SX.sym("t")
    row = ca.fmin(ca.fmax(ca.floor(index(t)), 0.0), float(n - 1))
    entry = table(row)
    local = t - entry[0]
    value = entry[width]
    for k in range(width - 1, 0, -1):
        value = value * local + entry[k]
    return ca.Function(name, [t], [value])
