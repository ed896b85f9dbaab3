"""Concrete known signals: constants, steps, ramps, tables, expressions, sines, filters.

Every class here is a :class:`~backsim.model.signal.Signal`: a known function of time
``y(t)`` whose derivatives ``y^(k)`` are CasADi expressions. Values carry the unit of the
variable they drive (SI); time is in seconds, frequencies in Hz, phases in rad.

Times, frequencies and phases take a number in that unit or a quantity, a string
(``"100 ms"``, ``"2 Hz"``, ``"90 deg"``) or a pint quantity of
:func:`backsim.units.registry`, converted by :func:`backsim.units.to_unit`:
``Sine(1, f="2 Hz")``, ``Step(1, start_time="100 ms")``, ``Filter(s, 5, f_cut="1 kHz")``.
One of another dimension, or Hz given for rad/s, is a :class:`ModelError` naming the
block, the argument, the value and the unit needed. Values, amplitudes, heights,
offsets, gains and weights have no declared unit (they take the unit of the driven
variable) and are plain numbers.

Piecewise signals (:class:`Step`, :class:`Ramp`, :class:`PiecewiseLinear`, :class:`Table`,
:class:`Sine` with a start time) choose their piece by ``t_seg`` (a time strictly inside the
current segment between two breakpoints) and evaluate that piece's formula at ``t``; they
never compare ``t`` itself, so the integrator sees smooth right-hand sides (a sampled
:class:`Table`, large measured data, is the exception: it interpolates at ``t`` with no
breakpoints, continuous but kinked at every sample). Derivatives of any order ``k >= 0``
are returned piecewise (a jump at a breakpoint contributes no Dirac
term); ``supplies`` says up to which order they are exact:

==================  ==========================  =============================================
signal              supplies                    first derivative that jumps at a breakpoint
==================  ==========================  =============================================
Constant            inf                         none
Expression          inf                         none
Sine                inf (0 or 1 with a start)   value / slope at ``start_time``
Step                0                           the value
Ramp, PWL, Table    1                           the slope
Table, sampled      0                           none: no breakpoints (see Table)
Spline              2                           the third derivative (at knots)
Spline, m ders      m                           ``y^(m+1)`` (at knots)
Gain(s)             s.supplies
Sum(s1, s2, ...)    min(s_i.supplies)
Filter(s, order)    order + s.supplies          ``y^(order + s.supplies)``
==================  ==========================  =============================================
"""

from __future__ import annotations

import csv
import functools
import itertools
import math
import re
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from backsim.errors import BacksimError
from backsim.library.filters import (
    HALF_POWER,
    LowPassDesign,
    SecondOrderSection,
    design_lowpass,
)
from backsim.library.hermite import hermite_function
from backsim.model.arguments import check_integer, check_real
from backsim.model.errors import ModelError
from backsim.model.signal import Signal, segment_time
from backsim.resources import available_memory
from backsim.units import UnitError, parse_unit, registry

__all__ = [
    "Constant",
    "Expression",
    "Filter",
    "Gain",
    "PiecewiseLinear",
    "Ramp",
    "Sine",
    "Spline",
    "Step",
    "Sum",
    "MAX_TABLE_POINTS",
    "MAX_EXACT_POINTS",
    "SAMPLED_ABOVE",
    "TABLE_BYTES_PER_POINT",
    "Table",
    "TableError",
    "TableTooLarge",
]


# -- argument checks -------------------------------------------------------------------


def _signal(name: str, value: object) -> Signal:
    if not isinstance(value, Signal):
        raise ModelError(
            f"{name} must be a Signal (e.g. Step(...), PiecewiseLinear(...)); got {value!r}"
        )
    return value


def _time(block: str, name: str, value: object) -> float:
    """A time argument [s] of ``block``: a number in s or a quantity (``"100 ms"``)."""
    return check_real(name, value, unit="s", block=block)


def _order_k(k: object) -> int:
    return check_integer("k (derivative order)", k, 0)


def _sx(v: Any) -> ca.SX:
    return v if isinstance(v, ca.SX) else ca.SX(v)


def _ordinal(n: int) -> str:
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def _filter_advice(needed: int, supplies: float) -> str:
    return f"use a filter of order >= {int(needed - supplies)}"


def _value_at(signal: Signal, t0: float, x0: np.ndarray) -> float:
    """Numeric value of ``signal`` at ``t0`` (right piece at a breakpoint), states ``x0``."""
    t = ca.SX.sym("t")
    ts = ca.SX.sym("t_seg")
    x = ca.SX.sym("x", signal.n_states)
    f = ca.Function("value", [t, ts, x], [signal.derivative(0, t, ts, x)])
    return float(f(t0, segment_time(t0, tuple(signal.breakpoints())), ca.DM(x0)))


# -- smooth signals --------------------------------------------------------------------


@dataclass(frozen=True)
class Constant(Signal):
    """A constant ``y(t) = value`` (unit of the driven variable); ``y^(k) = 0`` for k >= 1."""

    value: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", check_real("value", self.value))

    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        return ca.SX(self.value if _order_k(k) == 0 else 0.0)

    def describe(self) -> str:
        return f"the constant {self.value:g}"

    def advice(self, needed: int) -> str:
        return "a constant supplies every derivative"


@dataclass(frozen=True)
class Expression(Signal):
    """A smooth analytic trajectory ``y(t) = fn(t)``.

    ``fn`` takes time as a CasADi ``SX`` scalar [s] and returns an ``SX`` scalar built from
    it with CasADi operations (``ca.sin``, ``ca.exp``, ...), e.g.
    ``Expression(lambda t: 0.1 * ca.sin(2 * ca.pi * t))``. The derivatives
    ``y^(k) = d^k fn / dt^k`` are obtained by symbolic differentiation, so ``supplies`` is
    infinite; ``fn`` must be smooth (no ``if_else`` on ``t``: use piecewise signals for
    that). ``description`` is used in messages.
    """

    fn: Callable[[ca.SX], Any]
    description: str = "an analytic expression"
    _tau: ca.SX = field(init=False, repr=False, compare=False)
    _cache: list[ca.SX] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not callable(self.fn):
            raise ModelError(f"fn must be a callable t -> SX; got {self.fn!r}")
        if not isinstance(self.description, str):
            raise ModelError(f"description must be a string; got {self.description!r}")
        tau = ca.SX.sym("tau")
        try:
            expr = _sx(self.fn(tau))
        except Exception as exc:  # the user's function failed on an SX argument
            raise ModelError(
                f"fn must accept a casadi SX time and return an SX scalar; calling it failed: "
                f"{type(exc).__name__}: {exc}"
            ) from exc
        if expr.shape != (1, 1):
            raise ModelError(f"fn must return a scalar; got shape {expr.shape}")
        others = [v for v in ca.symvar(expr) if not ca.is_equal(v, tau)]
        if others:
            raise ModelError(
                f"fn must depend on time only; its result contains {', '.join(map(str, others))}"
            )
        object.__setattr__(self, "_tau", tau)
        object.__setattr__(self, "_cache", [expr])

    def _in_tau(self, k: int) -> ca.SX:
        while len(self._cache) <= k:
            self._cache.append(ca.jacobian(self._cache[-1], self._tau))
        return self._cache[k]

    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        return ca.substitute(self._in_tau(_order_k(k)), self._tau, _sx(t))

    def describe(self) -> str:
        return self.description

    def advice(self, needed: int) -> str:
        return "an analytic expression supplies every derivative"


@dataclass(frozen=True)
class Sine(Signal):
    """A sine ``y = offset + amplitude*sin(2*pi*f*(t - t0) + phase)``.

    ``f`` [Hz] >= 0 (the frequency), ``phase`` [rad], ``start_time`` [s] (numbers in these
    units or quantities, see the module docstring); ``amplitude`` and ``offset`` are
    plain numbers in the unit of the driven variable. Without ``start_time`` (None) the
    formula holds for all t (``t0 = 0``, ``supplies = inf``). With ``start_time = t0``
    (as Modelica's ``Sources.Sine``) ``y = offset`` for ``t < t0``; the value jumps at
    ``t0`` unless ``sin(phase) = 0`` (supplies 0), otherwise the slope jumps (supplies 1).
    ``y^(k) = amplitude*w^k*sin(w*(t - t0) + phase + k*pi/2)``, ``w = 2*pi*f``.
    """

    amplitude: float
    f: float
    phase: float = 0.0
    offset: float = 0.0
    start_time: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", check_real("amplitude", self.amplitude))
        f = check_real("f (the frequency)", self.f, unit="Hz", block="Sine", nonneg=True)
        object.__setattr__(self, "f", f)
        object.__setattr__(self, "phase", check_real("phase", self.phase, unit="rad", block="Sine"))
        object.__setattr__(self, "offset", check_real("offset", self.offset))
        if self.start_time is not None:
            object.__setattr__(self, "start_time", _time("Sine", "start_time", self.start_time))

    @property
    def supplies(self) -> float:  # type: ignore[override]
        if self.start_time is None or self.amplitude == 0.0:
            return math.inf
        if abs(math.sin(self.phase)) > 1e-12:
            return 0
        return 1 if self.f > 0.0 else math.inf

    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        k = _order_k(k)
        w = 2.0 * math.pi * self.f
        t0 = 0.0 if self.start_time is None else self.start_time
        on = self.amplitude * w**k * ca.sin(w * (_sx(t) - t0) + self.phase + k * math.pi / 2)
        if k == 0:
            on = on + self.offset
        if self.start_time is None:
            return on
        before = ca.SX(self.offset if k == 0 else 0.0)
        return ca.if_else(_sx(t_seg) < self.start_time, before, on)

    def breakpoints(self) -> tuple[float, ...]:
        return () if self.start_time is None else (self.start_time,)

    def describe(self) -> str:
        return f"a sine of amplitude {self.amplitude:g} at {self.f:g} Hz"

    def advice(self, needed: int) -> str:
        return _filter_advice(needed, self.supplies)


# -- piecewise signals -----------------------------------------------------------------


#: Tables with more knots than this select their piece with a lookup (see _PieceLookup).
_TREE_MAX = 32


def _pwl(
    times: tuple[float, ...],
    values: tuple[float, ...],
    k: int,
    t: Any,
    t_seg: Any,
    lookup: _PieceLookup | None = None,
) -> ca.SX:
    """Piece of a piecewise-linear function with constant extrapolation, chosen by t_seg.

    Piece 0 is ``t_seg < times[0]``, piece j (1..n-1) is ``times[j-1] <= t_seg < times[j]``,
    piece n is ``t_seg >= times[-1]``; piece j's formula ``v_j + s_j*(t - t_j)`` (k = 0),
    ``s_j`` (k = 1), ``0`` (k >= 2) is evaluated at ``t``. Small tables use a balanced tree
    of ``if_else`` on ``t_seg`` (pure SX); large ones the O(log n) ``lookup``.
    """
    if k >= 2:
        return ca.SX(0.0)
    n = len(times)
    t = _sx(t)
    t_seg = _sx(t_seg)
    if lookup is not None:
        v_j, s_j, t_j = lookup(t_seg)
        return s_j if k == 1 else v_j + s_j * (t - t_j)

    def piece(j: int) -> ca.SX:
        if j == 0 or j == n:
            return ca.SX(values[0] if j == 0 else values[-1]) if k == 0 else ca.SX(0.0)
        t_a, t_b = times[j - 1], times[j]
        slope = (values[j] - values[j - 1]) / (t_b - t_a)
        if k == 1:
            return ca.SX(slope)
        return values[j - 1] + slope * (t - t_a)

    def select(lo: int, hi: int) -> ca.SX:  # balanced tree of if_else on t_seg
        if lo == hi:
            return piece(lo)
        mid = (lo + hi + 1) // 2
        return ca.if_else(t_seg < times[mid - 1], select(lo, mid - 1), select(mid, hi))

    return select(0, n)


class _PieceLookup:
    """Exact O(log n) piece selection for large tables, as two CasADi interpolants.

    ``idx`` maps ``t_seg`` (clamped to the table) to the fractional knot index
    ``i + (t_seg - t_i)/(t_{i+1} - t_i)``; its floor (+1, -1 before the table) is the piece
    number ``j``. ``coef`` returns piece j's ``(v_j, s_j, t_j)`` by linear interpolation at
    the integer node j, which reproduces the stored numbers exactly (weight 0). The result
    is an SX expression of ~20 instructions calling the two functions.
    """

    def __init__(self, times: tuple[float, ...], values: tuple[float, ...]) -> None:
        tt = np.asarray(times, dtype=float)
        vv = np.asarray(values, dtype=float)
        n = len(tt)
        slopes = np.diff(vv) / np.diff(tt)
        # pieces 0..n, plus a copy of piece n so that node n starts an interval (weight 0)
        coef = np.column_stack(
            [
                np.r_[vv[0], vv[:-1], vv[-1], vv[-1]],
                np.r_[0.0, slopes, 0.0, 0.0],
                np.r_[tt[0], tt[:-1], tt[-1], tt[-1]],
            ]
        )
        self.t_first, self.t_last = float(tt[0]), float(tt[-1])
        self.idx = ca.interpolant("pwl_index", "linear", [tt], np.arange(n, dtype=float))
        self.coef = ca.interpolant(
            "pwl_piece",
            "linear",
            [np.arange(n + 2, dtype=float)],
            coef.ravel(order="C"),
            {"lookup_mode": ["exact"]},
        )

    def __call__(self, t_seg: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        clamped = ca.fmin(ca.fmax(t_seg, self.t_first), self.t_last)
        j = ca.floor(self.idx(clamped)) + 1 - (t_seg < self.t_first)
        c = self.coef(j)
        return c[0], c[1], c[2]


@dataclass(frozen=True)
class PiecewiseLinear(Signal):
    """Linear interpolation through ``(times[i], values[i])``, constant outside.

    ``times`` [s] strictly increasing (at least one point; numbers in s or quantities,
    ``["0 s", "100 ms"]``), ``values`` plain numbers in the unit of the driven variable.
    ``y = values[0]`` before ``times[0]``, ``y = values[-1]`` after ``times[-1]``, in
    between ``y = v_i + s_i*(t - t_i)`` with the segment slope
    ``s_i = (v_{i+1} - v_i)/(t_{i+1} - t_i)``. ``y' = s_i`` (0 outside), ``y^(k>=2) = 0``.
    Every knot is a breakpoint (the slope jumps there); ``supplies = 1``. Up to 32 knots the
    piece is selected by a tree of ``if_else`` on ``t_seg``; larger tables use an exact
    O(log n) lookup through two CasADi ``interpolant`` calls, so the expression size does
    not grow with the table.
    """

    times: tuple[float, ...]
    values: tuple[float, ...]
    _lookup: _PieceLookup | None = field(init=False, repr=False, compare=False, default=None)

    supplies = 1

    def __post_init__(self) -> None:
        times, values = _knots(self.times, self.values, type(self).__name__)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)
        if len(times) > _TREE_MAX:
            object.__setattr__(self, "_lookup", _PieceLookup(times, values))

    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        return _pwl(self.times, self.values, _order_k(k), t, t_seg, self._lookup)

    def breakpoints(self) -> tuple[float, ...]:
        return self.times

    def describe(self) -> str:
        return f"a piecewise-linear signal ({len(self.times)} points)"

    def advice(self, needed: int) -> str:
        return _filter_advice(needed, self.supplies)


def _real_sequence(
    name: str, seq: object, unit: str | None = None, block: str | None = None
) -> tuple[float, ...]:
    """``seq`` as a tuple of finite floats; with ``unit``, items may be quantities."""
    if isinstance(seq, (str, bytes)) or not hasattr(seq, "__iter__"):
        raise ModelError(f"{name} must be a sequence of real numbers; got {seq!r}")
    if isinstance(seq, np.ndarray) and seq.ndim == 1 and seq.dtype.kind in "iuf":
        if np.all(np.isfinite(seq)):  # measured tables: checked at once, not item by item
            return tuple(seq.astype(float).tolist())
    elif isinstance(seq, tuple) and set(map(type, seq)) == {float}:  # C speed, no bools
        if np.all(np.isfinite(np.fromiter(seq, float, len(seq)))):
            return seq  # already a tuple of finite floats: kept, not copied
    items = list(seq)  # type: ignore[call-overload]
    return tuple(check_real(f"{name}[{i}]", v, unit=unit, block=block) for i, v in enumerate(items))


def _knots(
    times: object, values: object, block: str
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``(times, values)`` of a table as tuples of floats (times in s, quantities
    accepted), or a ModelError naming the first bad entry: at least one point, as many
    values as times, times strictly increasing."""
    tt = _real_sequence("times", times, "s", block)
    vv = _real_sequence("values", values)
    if len(tt) == 0:
        raise ModelError("times must contain at least one point")
    if len(vv) != len(tt):
        raise ModelError(f"values must have as many entries as times ({len(tt)}); got {len(vv)}")
    bad = np.flatnonzero(~(np.diff(np.fromiter(tt, float, len(tt))) > 0.0))
    if bad.size:
        i = int(bad[0]) + 1
        raise ModelError(
            f"times must be strictly increasing; times[{i}] = {tt[i]!r} follows "
            f"times[{i - 1}] = {tt[i - 1]!r}"
        )
    return tt, vv


@dataclass(frozen=True)
class Step(Signal):
    """A step ``y = offset`` for ``t < start_time``, ``y = offset + height`` from then on.

    ``start_time`` [s] (a number in s or a quantity); ``height`` and ``offset`` are plain
    numbers in the unit of the driven variable. ``y^(k>=1) = 0`` (the jump's Dirac
    impulse is not represented: ``supplies = 0``). At ``start_time`` the new value holds
    (as Modelica's ``Sources.Step``).
    """

    height: float
    start_time: float = 0.0
    offset: float = 0.0

    supplies = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "height", check_real("height", self.height))
        object.__setattr__(self, "start_time", _time("Step", "start_time", self.start_time))
        object.__setattr__(self, "offset", check_real("offset", self.offset))

    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        if _order_k(k) > 0:
            return ca.SX(0.0)
        after = self.offset + self.height
        return ca.if_else(_sx(t_seg) < self.start_time, ca.SX(self.offset), ca.SX(after))

    def breakpoints(self) -> tuple[float, ...]:
        return (self.start_time,)

    def describe(self) -> str:
        return f"a step of {self.height:g} at t = {self.start_time:g} s"

    def advice(self, needed: int) -> str:
        return _filter_advice(needed, self.supplies)


@dataclass(frozen=True)
class Ramp(Signal):
    """A ramp from ``offset`` to ``offset + height`` during ``[start_time, start_time +
    duration]`` (as Modelica's ``Sources.Ramp``), constant before and after.

    ``duration`` [s] > 0 (use :class:`Step` for a jump) and ``start_time`` [s] take a
    number in s or a quantity; ``height`` and ``offset`` are plain numbers. Slope
    ``height/duration`` inside, 0 outside; breakpoints at both ends; ``supplies = 1``.
    """

    height: float
    duration: float
    start_time: float = 0.0
    offset: float = 0.0

    supplies = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "height", check_real("height", self.height))
        d = _time("Ramp", "duration", self.duration)
        if d <= 0.0:
            raise ModelError(f"Ramp: duration must be > 0 s (use Step for a jump); got {d!r}")
        object.__setattr__(self, "duration", d)
        object.__setattr__(self, "start_time", _time("Ramp", "start_time", self.start_time))
        object.__setattr__(self, "offset", check_real("offset", self.offset))
        if not self.start_time + d > self.start_time:
            raise ModelError(f"duration {d!r} is too small for start_time {self.start_time!r}")

    def _knots(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        t0 = self.start_time
        return (t0, t0 + self.duration), (self.offset, self.offset + self.height)

    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        times, values = self._knots()
        return _pwl(times, values, _order_k(k), t, t_seg)

    def breakpoints(self) -> tuple[float, ...]:
        return self._knots()[0]

    def describe(self) -> str:
        return f"a ramp of {self.height:g} over {self.duration:g} s from t = {self.start_time:g} s"

    def advice(self, needed: int) -> str:
        return _filter_advice(needed, self.supplies)


# -- tables from CSV files -------------------------------------------------------------


class TableError(BacksimError, ValueError):
    """A CSV table that cannot be used; the message names the file (and line or column)."""

    def __init__(
        self, path: str | Path, message: str, *, line: int | None = None, column: str | None = None
    ) -> None:
        self.path = str(path)
        self.line = line
        self.column = column
        where = self.path
        if line is not None:
            where += f", line {line}"
        if column is not None:
            where += f", column {column!r}"
        super().__init__(f"{where}: {message}")


_HEADER_UNIT = re.compile(r"^(?P<name>.*?)\s*(?:\[(?P<u1>[^\]]*)\]|\((?P<u2>[^)]*)\))\s*$")


def _split_header(cell: str) -> tuple[str, str | None]:
    """``"x [mm]"`` or ``"x (mm)"`` -> ``("x", "mm")``; ``"x"`` -> ``("x", None)``."""
    m = _HEADER_UNIT.match(cell)
    if m and m.group("name"):
        unit = (m.group("u1") if m.group("u1") is not None else m.group("u2")).strip()
        return m.group("name").strip(), unit or None
    return cell.strip(), None


def _unit(text: str) -> Any:
    # The strict grammar of backsim.units: a header's unit is read, never evaluated.
    return parse_unit(text)


def _blank(row: list[str]) -> bool:
    return len(row) == 0 or (len(row) == 1 and row[0].strip() == "")


#: Tables with more points than this are taken as sampled data (see :class:`Table`).
SAMPLED_ABOVE = 1000
#: The longest line of a CSV table [bytes] (a point is a few dozen bytes).
MAX_LINE_BYTES = 1 << 20
#: Most points of an exact table (every point is a restart of the integration).
MAX_EXACT_POINTS = 100_000

#: Most points a table read from a CSV file may have, whatever the memory available.
MAX_TABLE_POINTS = 20_000_000

#: Memory one table point may cost while a case is read, built and run [bytes]. Measured
#: for a 1e6-point duty cycle of the servo case: about 150 B interpreted (the tuples of
#: times and values, the CasADi interpolant), about 1 kB with jit (the generated C code
#: holds the data as text, and gcc needs about 480 B per point to compile it); 1.5 times
#: that, as a margin.
TABLE_BYTES_PER_POINT = 1500


class TableTooLarge(TableError):
    """A CSV table with more rows than fit in memory; ``rows`` is the count found and
    ``limit`` the most points allowed here."""

    def __init__(self, path: str | Path, message: str, *, rows: int, limit: int) -> None:
        self.rows = rows
        self.limit = limit
        super().__init__(path, message)


def _check_rows(path: Path) -> None:
    """Refuse a file with more lines than table points fit here, before parsing it.

    The lines are counted in 16 MB blocks (a bound on the rows: the header and blank
    lines are counted too), so nothing of the size of the table is allocated first.
    """
    avail = available_memory()
    limit = MAX_TABLE_POINTS
    why = f"at most {MAX_TABLE_POINTS:,} points"
    if avail is not None and avail // TABLE_BYTES_PER_POINT < limit:
        limit = avail // TABLE_BYTES_PER_POINT
        why = (
            f"about {TABLE_BYTES_PER_POINT} bytes per point, {avail / 1e9:.1f} GB of memory "
            f"available"
        )
    rows, tail, stopped, run = 0, b"\n", False, 0  # run: bytes since the last line break
    with path.open("rb") as fh:
        while block := fh.read(1 << 24):
            breaks = np.flatnonzero(np.frombuffer(block, dtype=np.uint8) == 10)
            if len(breaks):
                inner = int(np.diff(breaks).max()) - 1 if len(breaks) > 1 else 0
                longest = max(run + int(breaks[0]), inner)
                run = len(block) - int(breaks[-1]) - 1
            else:
                run += len(block)
                longest = run
            if longest > MAX_LINE_BYTES:
                # A line the CSV reader would hold whole in memory (a table is short lines).
                raise TableError(
                    path,
                    f"a line after line {rows:,} is longer than {MAX_LINE_BYTES // 2**20} MiB; "
                    "a table has one short line per point",
                )
            rows += len(breaks)
            tail = block[-1:]
            if rows > limit + 1:
                stopped = True  # enough counted: the rest need not be read
                break
    rows += tail != b"\n"  # a last line without a line break
    data_rows = rows - 1  # the header is no point
    if data_rows > limit:
        found = f"over {data_rows:,}" if stopped else f"{data_rows:,}"
        raise TableTooLarge(
            path,
            f"{found} data rows, more points than a table may have here ({limit:,}: {why}); "
            "resample the measurement to fewer points (e.g. at the simulation's output step) "
            "or simulate it in parts",
            rows=data_rows,
            limit=limit,
        )


def _fast_columns(
    path: Path, delimiter: str, skip: int, ti: int, vi: int
) -> tuple[np.ndarray, np.ndarray] | None:
    """The time and value columns below the header, parsed by numpy in C; None where
    anything is unusual (a bad or missing cell, a non-finite number, times not strictly
    increasing, no rows): the row-by-row reader then gives the precise message.

    ``numpy.loadtxt`` converts with the same function as Python's ``float``, so an
    accepted file gives the same numbers as the row-by-row reader; it is not given the
    quote character, and a file with a quote or NUL below the header is left to the
    ``csv`` module, which decides on it as before.
    """
    try:
        # A quote anywhere below the header (even in a column not read, even unbalanced) or
        # a NUL byte is the csv module's to judge: numpy would read past it.
        with path.open(newline="", encoding="utf-8-sig") as fh:
            for _ in range(skip):
                fh.readline()  # the same lines as the csv module counts (\r, \n, \r\n)
            while chunk := fh.read(1 << 24):
                if '"' in chunk or "\0" in chunk:
                    return None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data"
            data = np.loadtxt(
                path,
                dtype=float,
                delimiter=delimiter,
                comments=None,
                skiprows=skip,
                usecols=(ti, vi),
                quotechar=None,  # a quoted cell is left to the row-by-row reader
                ndmin=2,
                encoding="utf-8-sig",
            )
    except (ValueError, IndexError, OSError):
        return None
    if data.shape[0] == 0 or not np.all(np.isfinite(data)):
        return None
    t, v = np.ascontiguousarray(data[:, 0]), np.ascontiguousarray(data[:, 1])
    if not np.all(np.diff(t) > 0.0):
        return None
    return t, v


def _padded(times: tuple[float, ...], values: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The points with one more on each side, at the end values: a linear interpolant
    through them is constant outside the table.

    CasADi extrapolates the outer segments linearly, here with slope 0, so no ``fmin`` or
    ``fmax`` on time enters the model (the compiler would lock those into modes).
    """
    tt = np.fromiter(times, float, len(times))
    vv = np.fromiter(values, float, len(values))
    pad = max(1.0, float(tt[-1] - tt[0]), abs(float(tt[0])), abs(float(tt[-1])))
    grid = np.r_[tt[0] - pad, tt, tt[-1] + pad]
    if not (np.all(np.isfinite(grid)) and np.all(np.diff(grid) > 0.0)):
        raise ModelError("times are too large in magnitude for a sampled table")
    return grid, np.r_[vv[0], vv, vv[-1]]


@dataclass(frozen=True)
class Table(PiecewiseLinear):
    """Linear interpolation through measured or tabulated points, constant outside; most
    often read from a CSV file (see :meth:`from_csv`).

    ``times`` [s] strictly increasing and ``values`` (SI) as for :class:`PiecewiseLinear`;
    ``source`` is the file, ``column`` the value column, ``unit`` the unit the file's
    values were given in. ``sampled`` chooses how the table meets the integrator; None
    (default) means ``len(times) > SAMPLED_ABOVE`` (1000):

    * **exact** (``sampled=False``, small tables): as :class:`PiecewiseLinear`, every point
      is a breakpoint (the integration restarts there, a few ms each) and the piece is
      chosen by ``t_seg``: the corners are exact and the slope is supplied
      (``supplies = 1``). Up to 32 points the piece is selected by a tree of ``if_else``,
      above by an exact O(log n) lookup of two CasADi interpolants.
    * **sampled** (``sampled=True``, large measured tables, 1e5-1e6 samples): data sampled
      finely. ``y(t)`` is one CasADi ``interpolant('linear')`` evaluated at ``t`` itself
      (binary search, O(log n) per evaluation; the expression does not grow with the
      table); there are no breakpoints, so the integration never restarts at a sample
      and its step is set by its error control and the run's ``max_step``, not by the
      sample spacing: a feature shorter than the integrator's step can be stepped over.
      The value is continuous, the slope jumps at every sample, so ``supplies = 0``: a
      model that differentiates the table needs a filter (which measured data needs
      anyway); ``y'`` (the piecewise-constant slope, the interpolant's Jacobian) and
      ``y^(k>=2) = 0`` are still returned.

    Both give the same values: ``numpy.interp(t, times, values)`` to rounding.
    """

    source: str = ""
    column: str = ""
    unit: str | None = None
    sampled: bool | None = None

    def __post_init__(self) -> None:
        times, values = _knots(self.times, self.values, type(self).__name__)
        if self.sampled is not None and not isinstance(self.sampled, bool):
            raise ModelError(f"sampled must be True, False or None; got {self.sampled!r}")
        sampled = len(times) > SAMPLED_ABOVE if self.sampled is None else self.sampled
        if not sampled and len(times) > MAX_EXACT_POINTS:
            # Each point of an exact table restarts the integrator: 1e6 of them is hours.
            raise ModelError(
                f"an exact table (sampled=False) of {len(times):,} points restarts the "
                f"integration at each of them; at most {MAX_EXACT_POINTS:,} are accepted: "
                "leave sampled unset (or True) for measured data"
            )
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "sampled", sampled)
        if sampled:
            _padded(times, values)  # refuse unusable times now, not at the first use
        elif len(times) > _TREE_MAX:
            object.__setattr__(self, "_lookup", _PieceLookup(times, values))

    @property
    def supplies(self) -> float:  # type: ignore[override]
        return 0 if self.sampled else 1

    # The interpolants are built on first use (a table read only to be copied, as a case
    # file's is, never builds one); cached_property writes past the frozen __setattr__.
    @functools.cached_property
    def _sampled_fn(self) -> ca.Function:
        grid, vals = _padded(self.times, self.values)
        name = _safe(f"table_{self.column or 'values'}")
        return ca.interpolant(name, "linear", [grid], vals)  # binary search for large n

    @functools.cached_property
    def _sampled_slope(self) -> ca.Function:
        # the Jacobian function holds a second copy of the data: only if a slope is asked
        tau = ca.SX.sym("tau")
        slope = ca.jacobian(self._sampled_fn(tau), tau)
        return ca.Function(f"{self._sampled_fn.name()}_slope", [tau], [slope])

    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        k = _order_k(k)
        if not self.sampled:
            return super().derivative(k, t, t_seg, x)
        if k >= 2:
            return ca.SX(0.0)
        fn = self._sampled_fn if k == 0 else self._sampled_slope
        return fn(_sx(t))

    def breakpoints(self) -> tuple[float, ...]:
        return () if self.sampled else self.times

    def describe(self) -> str:
        kind = "sampled" if self.sampled else "piecewise-linear"
        if not self.source:
            return f"a {kind} table" + (f" ({len(self.times):,} points)" if self.sampled else "")
        where = f"{Path(self.source).name}, column {self.column!r}"
        if self.sampled:
            where += f", {len(self.times):,} points"
        return f"a {kind} table ({where})"

    def advice(self, needed: int) -> str:
        if not self.sampled:
            return super().advice(needed)
        return (
            f"use a filter of order >= {needed}: a sampled table (more than {SAMPLED_ABOVE} "
            "points) supplies no derivative, its slope jumps at every sample; or declare it "
            "exact (sampled = false), which restarts the integration at each of its points"
        )

    @classmethod
    def from_csv(
        cls,
        path: str | Path,
        time_column: str,
        value_column: str,
        unit: str | None = None,
        *,
        time_unit: str | None = None,
        delimiter: str = ",",
        sampled: bool | None = None,
    ) -> Table:
        """Read a table from a CSV file with a header row.

        Columns are found by header name; a header may carry a unit, ``"x [mm]"`` or
        ``"x (mm)"`` (then ``value_column="x"`` or the full text selects it). Times must be
        strictly increasing and every cell of the two columns a finite number; otherwise a
        :class:`TableError` (a ValueError) names the file and the line. Blank lines are
        skipped. ``sampled`` as for :class:`Table` (None: by the number of rows).

        Size: before anything is parsed, the file's lines are counted against the
        points that fit in memory (:data:`MAX_TABLE_POINTS`, and the available memory
        at :data:`TABLE_BYTES_PER_POINT` each); more raise :class:`TableTooLarge`.
        The rows are parsed by numpy (about 1 s per million rows in all); a file numpy does
        not accept as clean numbers is read again row by row for the precise message.

        Units (via pint; values are returned in SI base units):

        * time: the time header's unit if any (must be a time), else ``time_unit``, else s;
        * values: the value header's unit if any, else ``unit``, else taken as SI already.
          When both are given, the header's unit must have the dimension of ``unit``
          (``unit="m"`` refuses a column ``"x [N]"``); the header's unit is then used.
        """
        if not isinstance(time_column, str) or not time_column:
            raise ModelError(f"time_column must be a non-empty string; got {time_column!r}")
        if not isinstance(value_column, str) or not value_column:
            raise ModelError(f"value_column must be a non-empty string; got {value_column!r}")
        if not isinstance(delimiter, str) or len(delimiter) != 1:
            raise ModelError(f"delimiter must be a single character; got {delimiter!r}")
        want = _parse_unit_arg("unit", unit)
        want_t = _parse_unit_arg("time_unit", time_unit)
        if want_t is not None and not _is_time(want_t):
            raise ModelError(f"time_unit must be a unit of time; got {time_unit!r}")
        path = Path(path)
        if path.exists() and not path.is_file():
            # A folder, FIFO or device (/dev/zero) would block or never end.
            raise TableError(path, "is not a regular file (a folder, a pipe or a device)")
        try:
            fh = path.open(newline="", encoding="utf-8-sig")
        except FileNotFoundError:
            raise TableError(path, "no such file") from None
        except OSError as exc:
            raise TableError(path, f"cannot be read: {exc}") from exc
        with fh:
            reader = csv.reader(fh, delimiter=delimiter, strict=True)
            try:
                _check_rows(path)
                header, header_line, raw = None, 0, []
                for row in reader:
                    if not _blank(row):
                        raw = row
                        header, header_line = [c.strip() for c in row], reader.line_num
                        break
                if header is None:
                    raise TableError(path, "the file is empty (no header row)")
                ti = _find_column(path, header, header_line, time_column, "time_column")
                vi = _find_column(path, header, header_line, value_column, "value_column")
                if ti == vi:
                    raise ModelError("time_column and value_column name the same column")
                t_name, t_unit_text = _split_header(header[ti])
                v_name, v_unit_text = _split_header(header[vi])
                t_unit = _header_unit(path, header_line, header[ti], t_unit_text)
                if t_unit is not None and not _is_time(t_unit):
                    raise TableError(
                        path,
                        f"time column has unit {t_unit_text!r}, not a unit of time",
                        column=t_name,
                    )
                t_unit = t_unit if t_unit is not None else want_t
                v_unit = _header_unit(path, header_line, header[vi], v_unit_text)
                if (
                    v_unit is not None
                    and want is not None
                    and v_unit.dimensionality != want.dimensionality
                ):
                    raise TableError(
                        path,
                        f"unit {v_unit_text!r} has dimension {v_unit.dimensionality}, but {unit!r} "
                        f"({want.dimensionality}) is expected",
                        column=v_name,
                    )
                v_unit = v_unit if v_unit is not None else want
                # numpy counts physical lines to skip: only for a header on one line
                one_line = not any("\n" in c or "\r" in c for c in raw)
                fast = _fast_columns(path, delimiter, header_line, ti, vi) if one_line else None
                if fast is not None:
                    t_in, v_in = fast
                else:
                    t_in, v_in = _rows(path, reader, ti, vi, header, header_line)
            except csv.Error as exc:
                raise TableError(path, f"malformed CSV: {exc}", line=reader.line_num) from exc
            except UnicodeDecodeError as exc:
                raise TableError(
                    path, f"is not UTF-8 text ({exc.reason}); save it as UTF-8 CSV"
                ) from None

        t_arr = _to_si(t_in, t_unit)
        v_arr = _to_si(v_in, v_unit)
        if np.any(np.diff(t_arr) <= 0.0):  # cannot happen for a positive scale; be safe
            raise TableError(path, "times are not strictly increasing after unit conversion")
        # Arrays, not tuples: a million-row table is not copied into Python floats (the
        # fields are normalized to arrays by __post_init__ either way).
        return cls(
            times=t_arr,  # type: ignore[arg-type]
            values=v_arr,  # type: ignore[arg-type]
            source=str(path),
            column=v_name,
            unit=None if v_unit is None else str(v_unit_text or unit),
            sampled=sampled,
        )


def _rows(
    path: Path, reader: Any, ti: int, vi: int, header: list[str], header_line: int
) -> tuple[np.ndarray, np.ndarray]:
    """The two columns read row by row from ``reader`` (just below the header), with a
    :class:`TableError` naming the line of the first bad cell or time."""
    times: list[float] = []
    values: list[float] = []
    lines: list[int] = []
    for row in reader:
        if _blank(row):
            continue
        ln = reader.line_num
        t = _number(path, ln, row, ti, header[ti])
        v = _number(path, ln, row, vi, header[vi])
        if times and t <= times[-1]:
            what = "duplicate time" if t == times[-1] else "time decreases:"
            raise TableError(
                path,
                f"{what} {t!r} after {times[-1]!r} on line {lines[-1]}; "
                f"times must be strictly increasing",
                line=ln,
            )
        times.append(t)
        values.append(v)
        lines.append(ln)
    if not times:
        raise TableError(path, "no data rows below the header", line=header_line)
    return np.asarray(times, dtype=float), np.asarray(values, dtype=float)


def _parse_unit_arg(name: str, unit: str | None) -> Any:
    if unit is None:
        return None
    if not isinstance(unit, str) or not unit.strip():
        raise ModelError(f"{name} must be a unit string such as 'mm' or None; got {unit!r}")
    try:
        return _unit(unit)
    except UnitError as exc:
        raise ModelError(f"{name}: {unit!r} is not a known unit ({exc.problem})") from None


def _header_unit(path: Path, line: int, cell: str, text: str | None) -> Any:
    if text is None:
        return None
    try:
        return _unit(text)
    except UnitError as exc:
        raise TableError(
            path, f"unknown unit {text!r} in header {cell!r} ({exc.problem})", line=line
        ) from None


def _is_time(u: Any) -> bool:
    return bool(u.dimensionality == _unit("s").dimensionality)


def _to_si(arr: np.ndarray, unit: Any) -> np.ndarray:
    if unit is None:
        return arr
    q = registry().Quantity(arr, unit).to_base_units()
    return np.asarray(q.magnitude, dtype=float)


def _find_column(path: Path, header: list[str], line: int, name: str, arg: str) -> int:
    exact = [i for i, c in enumerate(header) if c == name.strip()]
    if len(exact) == 1:
        return exact[0]
    by_name = [i for i, c in enumerate(header) if _split_header(c)[0] == name.strip()]
    if not exact and not by_name:
        by_name = [
            i for i, c in enumerate(header) if _split_header(c)[0].lower() == name.strip().lower()
        ]
    hits = exact or by_name
    if len(hits) == 1:
        return hits[0]
    cols = ", ".join(repr(c) for c in header)
    if not hits:
        raise TableError(path, f"{arg}: no column {name!r}; the columns are {cols}", line=line)
    raise TableError(path, f"{arg}: several columns match {name!r} ({cols})", line=line)


def _number(path: Path, line: int, row: list[str], index: int, column: str) -> float:
    if index >= len(row):
        raise TableError(
            path, f"missing cell in column {column!r} (the row has {len(row)} cells)", line=line
        )
    text = row[index].strip()
    if not text:
        raise TableError(path, f"empty cell in column {column!r}", line=line)
    try:
        v = float(text)
    except ValueError:
        raise TableError(
            path, f"{text!r} in column {column!r} is not a number", line=line
        ) from None
    if not math.isfinite(v):
        raise TableError(path, f"{text!r} in column {column!r} is not a finite number", line=line)
    return v


# -- combinations ----------------------------------------------------------------------


@dataclass(frozen=True)
class Gain(Signal):
    """``y = k*s(t)``, ``y^(k') = k*s^(k')``; supplies, states, breakpoints those of ``s``."""

    signal: Signal
    k: float

    def __post_init__(self) -> None:
        _signal("signal", self.signal)
        object.__setattr__(self, "k", check_real("k", self.k))

    @property
    def supplies(self) -> float:  # type: ignore[override]
        return self.signal.supplies

    @property
    def n_states(self) -> int:
        return self.signal.n_states

    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        return self.k * self.signal.derivative(k, t, t_seg, x)

    def state_rhs(self, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        return self.signal.state_rhs(t, t_seg, x)

    def initial_state(self, t0: float) -> np.ndarray:
        return np.asarray(self.signal.initial_state(t0), dtype=float)

    def breakpoints(self) -> tuple[float, ...]:
        return tuple(self.signal.breakpoints())

    def describe(self) -> str:
        return f"{self.k:g} times {self.signal.describe()}"

    def advice(self, needed: int) -> str:
        return self.signal.advice(needed)


@dataclass(frozen=True, init=False)
class Sum(Signal):
    """A weighted sum ``y = sum_i w_i * s_i(t)`` (weights default to 1).

    ``Sum(a, b, c)``, ``Sum(a, b, weights=[1, -1])``, ``Sum([a, b])`` or
    ``Sum([a, b], [1, -1])``. ``supplies = min(s_i.supplies)``; the states are those of the
    inputs, concatenated in order; breakpoints are the union of the inputs'.
    """

    signals: tuple[Signal, ...]
    weights: tuple[float, ...]

    def __init__(self, *signals: Any, weights: Sequence[float] | None = None) -> None:
        items: Sequence[Any] = signals
        if signals and isinstance(signals[0], (list, tuple)):
            if len(signals) > 2:
                raise ModelError("Sum(signals, weights) takes at most two positional arguments")
            items = signals[0]
            if len(signals) == 2:
                if weights is not None:
                    raise ModelError("weights given both positionally and as a keyword")
                weights = signals[1]
        items = tuple(items)
        if not items:
            raise ModelError("Sum needs at least one signal")
        sigs = tuple(_signal(f"signals[{i}]", s) for i, s in enumerate(items))
        if weights is None:
            w: tuple[float, ...] = (1.0,) * len(sigs)
        else:
            w = _real_sequence("weights", weights)
            if len(w) != len(sigs):
                raise ModelError(f"weights must have {len(sigs)} entries (one per signal)")
        object.__setattr__(self, "signals", sigs)
        object.__setattr__(self, "weights", w)

    @property
    def supplies(self) -> float:  # type: ignore[override]
        return min(s.supplies for s in self.signals)

    @property
    def n_states(self) -> int:
        return sum(s.n_states for s in self.signals)

    def _split(self, x: ca.SX) -> list[ca.SX]:
        parts, off = [], 0
        for s in self.signals:
            parts.append(x[off : off + s.n_states])
            off += s.n_states
        return parts

    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        total = ca.SX(0.0)
        for w, s, xs in zip(self.weights, self.signals, self._split(x), strict=True):
            total = total + w * s.derivative(k, t, t_seg, xs)
        return total

    def state_rhs(self, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        parts = [
            s.state_rhs(t, t_seg, xs) for s, xs in zip(self.signals, self._split(x), strict=True)
        ]
        return ca.vertcat(ca.SX(0, 1), *parts)

    def initial_state(self, t0: float) -> np.ndarray:
        parts = [np.asarray(s.initial_state(t0), dtype=float).ravel() for s in self.signals]
        return np.concatenate([np.zeros(0), *parts])

    def breakpoints(self) -> tuple[float, ...]:
        return tuple(sorted({float(b) for s in self.signals for b in s.breakpoints()}))

    def describe(self) -> str:
        inner = ", ".join(s.describe() for s in self.signals)
        if all(w == 1.0 for w in self.weights):
            return f"the sum of ({inner})"
        return f"a weighted sum of ({inner})"

    def advice(self, needed: int) -> str:
        short = [s for s in self.signals if s.supplies < needed]
        return "; ".join(f"for {s.describe()}: {s.advice(needed)}" for s in short)


@dataclass(frozen=True)
class Filter(Signal):
    """A low-pass filtered signal ``y = H(s) u`` as Modelica's ``Blocks.Continuous.Filter``.

    ``signal`` is the input ``u``; ``order`` >= 1, ``f_cut`` [Hz] (a number in Hz or a
    quantity, ``"20 Hz"``), ``kind`` one of
    ``"CriticalDamping"``, ``"Bessel"``, ``"Butterworth"``, ``normalized`` and ``gain`` (DC
    gain) as in :func:`backsim.library.filters.design_lowpass` (``cutoff_gain``: amplitude
    at ``f_cut`` of a normalized CriticalDamping/Bessel filter, 1/sqrt(2) by default).

    Realization: the cascade of :attr:`design` sections; the first section's input is
    ``gain*u``. States: each first-order section's output ``y_i``
    (``y_i' = w*(u_i - y_i)``), each second-order section's ``(y_i, y_i')``
    (``y_i'' = a0*u_i - a0*y_i - a1*y_i'``), then the input signal's own states. The
    output's k-th derivative follows exactly by recursion through the sections::

        first order:   y^(j) = w*(u^(j-1) - y^(j-1))                 (j >= 1)
        second order:  y^(j) = a0*u^(j-2) - a0*y^(j-2) - a1*y^(j-1)  (j >= 2)

    so ``y^(k)`` needs ``u^(k - order)``: ``supplies = order + signal.supplies``. The
    initial state is the steady state for the input's value at ``t0`` (outputs
    ``gain*u(t0)``, derivative states 0), as Modelica's ``init = SteadyState``.
    """

    signal: Signal
    order: int
    f_cut: float
    kind: str = "CriticalDamping"
    normalized: bool = True
    gain: float = 1.0
    cutoff_gain: float = HALF_POWER
    design: LowPassDesign = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _signal("signal", self.signal)
        d = design_lowpass(
            self.kind,
            self.order,
            check_real("f_cut", self.f_cut, unit="Hz", block="Filter", positive=True),
            normalized=self.normalized,
            gain=self.gain,
            cutoff_gain=self.cutoff_gain,
        )
        object.__setattr__(self, "order", d.order)
        object.__setattr__(self, "f_cut", d.f_cut)
        object.__setattr__(self, "kind", d.kind)
        object.__setattr__(self, "normalized", d.normalized)
        object.__setattr__(self, "gain", d.gain)
        object.__setattr__(self, "cutoff_gain", d.cutoff_gain)
        object.__setattr__(self, "design", d)

    @property
    def supplies(self) -> float:  # type: ignore[override]
        return self.order + self.signal.supplies

    @property
    def n_states(self) -> int:
        return self.order + self.signal.n_states

    def _outputs(self, kmax: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> list[ca.SX]:
        """``[y, y', ..., y^(kmax)]`` of the filter output."""
        secs = self.design.sections
        need = []
        r = kmax
        for sec in reversed(secs):
            need.append(r)
            r -= sec.order
        need.reverse()  # need[i]: highest derivative of section i's output required
        inner = x[self.order :]
        u = [self.gain * self.signal.derivative(j, t, t_seg, inner) for j in range(r + 1)]
        off = 0
        for sec, r in zip(secs, need, strict=True):
            y: list[ca.SX] = []
            if r >= 0:
                y.append(x[off])
                if isinstance(sec, SecondOrderSection):
                    if r >= 1:
                        y.append(x[off + 1])
                    for j in range(2, r + 1):
                        y.append(sec.a0 * u[j - 2] - sec.a0 * y[j - 2] - sec.a1 * y[j - 1])
                else:
                    for j in range(1, r + 1):
                        y.append(sec.w * (u[j - 1] - y[j - 1]))
            u = y
            off += sec.order
        return u

    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        k = _order_k(k)
        return self._outputs(k, t, t_seg, x)[k]

    def state_rhs(self, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        inner = x[self.order :]
        u = self.gain * self.signal.derivative(0, t, t_seg, inner)
        rhs: list[ca.SX] = []
        off = 0
        for sec in self.design.sections:
            if isinstance(sec, SecondOrderSection):
                y, dy = x[off], x[off + 1]
                rhs += [dy, sec.a0 * u - sec.a0 * y - sec.a1 * dy]
            else:
                y = x[off]
                rhs.append(sec.w * (u - y))
            u = y
            off += sec.order
        return ca.vertcat(*rhs, self.signal.state_rhs(t, t_seg, inner))

    def initial_state(self, t0: float) -> np.ndarray:
        t0 = check_real("t0", t0)
        inner = np.asarray(self.signal.initial_state(t0), dtype=float).ravel()
        y0 = self.gain * _value_at(self.signal, t0, inner)
        own: list[float] = []
        for sec in self.design.sections:
            own += [y0, 0.0] if isinstance(sec, SecondOrderSection) else [y0]
        return np.concatenate([np.asarray(own, dtype=float), inner])

    def breakpoints(self) -> tuple[float, ...]:
        return tuple(self.signal.breakpoints())

    def describe(self) -> str:
        return (
            f"{_ordinal(self.order)}-order {self.kind} filter ({self.f_cut:g} Hz) of "
            f"{self.signal.describe()}"
        )

    def advice(self, needed: int) -> str:
        return (
            f"use a filter of order >= {int(needed - self.signal.supplies)} "
            f"(this one has order {self.order})"
        )


class Spline(Signal):
    """An exact interpolation of samples, and of their derivatives where given.

    ``times`` increase; a time given twice marks a jump (left then right limit), as
    results record at source breakpoints and events, and splits the samples into pieces,
    constant outside. Each piece passes through every sample: values only, it is the C2
    cubic spline with not-a-knot ends (CasADi's ``bspline`` interpolant; linear if the
    piece has fewer than 4 samples), ``supplies = 2``, error ``O(h^4)``. With
    ``derivatives = [y', ..., y^(m)]`` at the same times, it is the Hermite interpolant of
    degree ``2m + 1`` (:mod:`backsim.library.hermite`), which also takes the m
    derivatives given at every sample: C^m, ``supplies = m``, error ``O(h^(2m + 2))``.
    Use it to feed a backward result into a forward simulation:
    ``Spline.from_result(res, "u")``. ``times`` [s] (numbers in s or quantities),
    ``values`` plain numbers in the unit of the driven variable, ``y^(k)`` in that unit
    per s^k.
    """

    supplies = 2

    def __init__(
        self,
        times: Sequence[float],
        values: Sequence[float],
        name: str = "samples",
        *,
        derivatives: Sequence[Sequence[float] | np.ndarray] = (),
    ):
        t = _samples("times", times, "s")
        v = _samples("values", values, None)
        ders = [_samples(f"derivatives[{j}]", d, None) for j, d in enumerate(derivatives)]
        if t.shape != v.shape or t.size < 2 or any(d.shape != t.shape for d in ders):
            raise ModelError(
                "Spline: times, values and each derivative must be arrays of one length >= 2"
            )
        if not all(np.all(np.isfinite(a)) for a in (t, v, *ders)):
            raise ModelError("Spline: times, values and derivatives must be finite")
        dt = np.diff(t)
        if np.any(dt < 0) or np.any((dt[1:] == 0) & (dt[:-1] == 0)):
            raise ModelError("Spline: times must increase (a time may repeat once, at a jump)")
        cuts = [0, *(int(i) + 1 for i in np.flatnonzero(dt == 0)), t.size]
        self.name = name
        self.supplies = len(ders) if ders else 2
        self.pieces: list[tuple[float, float, ca.Function]] = []
        for k, (a, b) in enumerate(itertools.pairwise(cuts)):
            columns = [v[a:b], *(d[a:b] for d in ders)]
            self.pieces.append(_spline_piece(f"{_safe(name)}_piece{k}", t[a:b], columns))

    @classmethod
    def from_result(cls, result: Any, name: str) -> Spline:
        """The spline of variable ``name`` of a simulation result: through its values
        and the derivatives ``der(name)``, ``der(name,2)``, ... the result carries (the
        first ones in a row; a backward run records those of its prescribed and
        differentiated variables). The result's jumps, times recorded twice at source
        breakpoints and events, are the spline's breakpoints.

        With one derivative only it stays the values' cubic spline (C2, supplying two
        derivatives): a cubic Hermite spline would supply one less, and a model
        needing the second derivative would no longer build."""
        ders: list[np.ndarray] = []
        while (key := _derivative_name(name, len(ders) + 1)) in result:
            ders.append(result[key])
        if len(ders) < 2:
            ders = []
        return cls(result.time, result[name], name=name, derivatives=ders)

    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        k = _order_k(k)
        out = ca.SX(0)
        for i, (a, b, fn) in reversed(list(enumerate(self.pieces))):
            # Held outside [a, b]; strict comparisons, so that at a and b themselves
            # the derivatives are the piece's (fmin/fmax would halve them there).
            arg = ca.if_else(t < a, a, ca.if_else(t > b, b, t))
            e = fn(arg)
            for _ in range(k):
                e = ca.jacobian(e, t)
            out = e if i == len(self.pieces) - 1 else ca.if_else(t_seg < self.pieces[i][1], e, out)
        return out

    def breakpoints(self) -> tuple[float, ...]:
        return tuple(b for _, b, _ in self.pieces[:-1])

    def describe(self) -> str:
        return f"a spline of the samples of {self.name}"


def _spline_piece(
    name: str, times: np.ndarray, columns: list[np.ndarray]
) -> tuple[float, float, ca.Function]:
    """``(first time, last time, y(t))`` of one piece of a :class:`Spline`: the samples'
    values (``columns[0]``) and derivatives (the rest) between two jumps."""
    values = columns[0]
    if times.size == 1:  # one sample between two jumps: its value, held
        times, values = np.array([times[0], times[0] + 1e-12]), np.array([values[0]] * 2)
        fn = ca.interpolant(name, "linear", [times], values)
    elif len(columns) > 1:
        fn = hermite_function(name, times, columns)
    else:
        method = "bspline" if times.size >= 4 else "linear"
        fn = ca.interpolant(name, method, [times], values)
    return float(times[0]), float(times[-1]), fn


def _derivative_name(name: str, k: int) -> str:
    """How a result names the k-th time derivative of ``name``: ``der(x)``, ``der(x,2)``."""
    return f"der({name})" if k == 1 else f"der({name},{k})"


def _samples(name: str, seq: object, unit: str | None) -> np.ndarray:
    """A Spline's samples as a flat float array: an array as it is, any other sequence
    item by item (times in s or quantities)."""
    if isinstance(seq, np.ndarray) and seq.dtype.kind in "iuf":
        return np.asarray(seq, dtype=float).ravel()
    return np.asarray(_real_sequence(name, seq, unit, "Spline"), dtype=float)


def _safe(name: str) -> str:
    cleaned = re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_")
    return cleaned if cleaned and cleaned[0].isalpha() else f"s_{cleaned}"
