"""Limits of variables and the windows of a run in which they are violated.

A :class:`Bound` is one side of a limit (``lower`` or ``upper``) with its value resolved
for one parameter set. Limits are declared in several places (the ``min``/``max`` of a
model's variables, ``build(limits=...)``, a case file's ``[limits]``): each declaration is
a :class:`DeclaredLimit`, and :func:`resolve_limits` turns them into bounds, the same
bound declared twice kept once with both sources. :func:`find_violations` returns each
contiguous window of a time series in which a variable lies beyond a bound, with the
crossing times interpolated linearly between samples and the extreme value reached in
the window; :func:`violations` does so for every bound of a run on its *dense* data (the
output points and every crossing and extreme the integrator located between them), so
that the windows do not depend on the output step.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from backsim.formatting import with_unit

if TYPE_CHECKING:
    from backsim.simulate.result import Result

__all__ = [
    "TOLERANCE",
    "Aliases",
    "Bound",
    "DeclaredLimit",
    "Phases",
    "Violation",
    "find_violations",
    "resolve_limits",
    "violations",
]

#: A sample violates a bound when it lies beyond it by more than this, relative to
#: ``max(1, |limit|)`` (round-off of the integrator is not a violation).
TOLERANCE = 1e-9

#: Named time windows: name -> (start, end) [s]; a window is ``[start, end)``.
Phases = Mapping[str, tuple[float, float]]


@dataclass(frozen=True)
class Bound:
    """``variable`` must stay above (``side="lower"``) or below (``"upper"``) ``limit``
    [``unit``]; ``parameter`` names the parameter that gives the value, if any;
    ``sources`` says where the bound was declared (``"model"``: a variable's min/max,
    ``"limits"``: ``build(limits=...)``, ``"case"``: a case file's ``[limits]``)."""

    variable: str
    side: str
    limit: float
    unit: str
    sources: tuple[str, ...] = ()
    parameter: str | None = None
    label: str = ""

    def describe(self) -> str:
        """``"x_V <= 1"``, ``"p_A >= p_T"``, ``"x_p <= 0.8 m"``: the bound in words."""
        op = ">=" if self.side == "lower" else "<="
        value = self.parameter if self.parameter else with_unit(f"{self.limit:g}", self.unit)
        return f"{self.variable} {op} {value}"


@dataclass(frozen=True)
class Violation:
    """A window ``[t_start, t_end]`` [s] in which ``bound`` is violated; the variable
    reaches ``extreme`` [``bound.unit``] at ``t_extreme`` [s]; ``phases``: the named
    windows overlapping it (when phases were given)."""

    bound: Bound
    t_start: float
    t_end: float
    extreme: float
    t_extreme: float
    phases: tuple[str, ...] = ()

    @property
    def variable(self) -> str:
        return self.bound.variable

    @property
    def excess(self) -> float:
        """How far beyond the limit the extreme lies (positive) [unit]."""
        d = self.extreme - self.bound.limit
        return d if self.bound.side == "upper" else -d

    def describe(self) -> str:
        """One line: the bound, the window, the extreme and the phases."""
        b = self.bound
        op = ">=" if b.side == "lower" else "<="
        limit = with_unit(f"{b.limit:.6g}", b.unit) + (f" ({b.parameter})" if b.parameter else "")
        where = f" ({', '.join(self.phases)})" if self.phases else ""
        return (
            f"{b.variable} {op} {limit} violated from {self.t_start:.6g} to "
            f"{self.t_end:.6g} s{where}: {with_unit(f'{self.extreme:.6g}', b.unit)} at "
            f"{self.t_extreme:.6g} s"
        )

    def to_dict(self) -> dict[str, object]:
        """Plain data (the entries of ``summary.json``'s ``violations``)."""
        b = self.bound
        return {
            "variable": b.variable,
            "bound": b.side,
            "limit": b.limit,
            "limit_parameter": b.parameter,
            "unit": b.unit,
            "t_start_s": self.t_start,
            "t_end_s": self.t_end,
            "extreme": self.extreme,
            "t_extreme_s": self.t_extreme,
            "sources": list(b.sources),
            "label": b.label,
            "phases": list(self.phases),
        }


@dataclass(frozen=True)
class Aliases:
    """Names that stand for the same quantity: ``links[name] = (target, sign)`` says
    ``name = sign * target`` (the aliases the compiler eliminated). The *preferred* name
    of a quantity is a top-level one where there is one (``x_V`` before ``valve.x_V``)."""

    links: Mapping[str, tuple[str, float]]

    @classmethod
    def of_flat(cls, flat: object) -> Aliases:
        """From a compiled model's flat model (``sim.compiled.sorted.model.flat``)."""
        variables = flat.variables  # type: ignore[attr-defined]
        return cls(
            {a.name: (variables[a.variable].name, float(a.sign)) for a in flat.aliases}  # type: ignore[attr-defined]
        )

    def canonical(self, name: str) -> tuple[str, float]:
        """The variable the compiler kept for ``name``, and the sign: ``name = sign * it``."""
        return self.links.get(name, (name, 1.0))

    def preferred(self, name: str) -> tuple[str, float]:
        """The preferred name for the quantity ``name`` and its sign relative to it:
        ``name = sign * preferred``."""
        target, sign = self.canonical(name)
        best, best_sign = target, 1.0
        for other, (t, s) in self.links.items():
            if t == target and _rank(other) < _rank(best):
                best, best_sign = other, s
        return best, sign * best_sign


def _rank(name: str) -> tuple[int, int, str]:
    return (name.count("."), len(name), name)


@dataclass(frozen=True)
class DeclaredLimit:
    """One side of a limit as declared: ``variable`` must stay above (``side="lower"``)
    or below (``"upper"``) ``value``, a number in the variable's unit or the name of the
    parameter that gives it; ``source`` and ``label`` say where and why."""

    variable: str
    side: str
    value: float | str
    source: str
    label: str = ""


def resolve_limits(
    declared: Iterable[DeclaredLimit],
    units: Mapping[str, str],
    parameters: Mapping[str, float],
    aliases: Aliases | None = None,
) -> tuple[Bound, ...]:
    """The bounds of ``declared`` with parameter names replaced by their values in
    ``parameters`` (name -> SI value) and ``units`` (variable -> unit) attached.

    Bounds on names that stand for the same quantity (``aliases``) are expressed on its
    preferred name (a side flips where the sign is negative), and a bound declared
    twice is kept once, with both sources, in the order first declared.
    """
    names = aliases or Aliases({})
    found: dict[tuple[str, str, float], Bound] = {}
    for d in declared:
        side = d.side
        if isinstance(d.value, str):
            value, par = float(parameters[d.value]), d.value
        else:
            value, par = float(d.value), None
        shown, sign = names.preferred(d.variable)  # variable = sign * shown
        if sign < 0:
            side = "upper" if side == "lower" else "lower"
            value, par = -value, None
        key = (shown, side, value)
        old = found.get(key)
        if old is None:
            unit = units.get(shown, units.get(d.variable, ""))
            found[key] = Bound(shown, side, value, unit, (d.source,), par, d.label)
        elif d.source not in old.sources:
            found[key] = Bound(
                shown,
                side,
                value,
                old.unit,
                (*old.sources, d.source),
                old.parameter or par,
                old.label or d.label,
            )
    return tuple(found.values())


def _crossing(t: np.ndarray, excess: np.ndarray, i_out: int, i_in: int) -> float:
    """Time where ``excess`` reaches 0 between sample ``i_out`` (inside the limit) and
    ``i_in`` (beyond it), linearly interpolated and kept between the two samples."""
    e0, e1 = excess[i_out], excess[i_in]
    if e1 == e0:
        return float(t[i_in])
    frac = min(1.0, max(0.0, -e0 / (e1 - e0)))
    return float(t[i_out] + frac * (t[i_in] - t[i_out]))


def find_violations(
    time: np.ndarray,
    values: np.ndarray,
    bound: Bound,
    phases: Phases | None = None,
) -> list[Violation]:
    """The windows of ``time`` [s] in which ``values`` violate ``bound``, in order.

    A sample violates the bound when it lies beyond it by more than :data:`TOLERANCE`
    relative to ``max(1, |limit|)``; a window begins and ends where the linear
    interpolation between the last sample inside and the first beyond reaches the limit
    (at the first or last time if the series starts or ends beyond it). Each violation
    names the ``phases`` (name -> (start, end) [s]) overlapping its window.
    """
    t = np.asarray(time, dtype=float)
    y = np.asarray(values, dtype=float)
    excess = y - bound.limit if bound.side == "upper" else bound.limit - y
    beyond = excess > TOLERANCE * max(1.0, abs(bound.limit))
    if not beyond.any():
        return []
    edges = np.diff(np.concatenate([[0], beyond.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    out = []
    for i0, i1 in zip(starts.tolist(), ends.tolist(), strict=True):
        t0 = float(t[0]) if i0 == 0 else _crossing(t, excess, i0 - 1, i0)
        t1 = float(t[-1]) if i1 == len(t) - 1 else _crossing(t, excess, i1 + 1, i1)
        window = slice(i0, i1 + 1)
        j = i0 + int(np.argmax(excess[window]))
        overlapping = tuple(
            name for name, (start, end) in (phases or {}).items() if start <= t1 and t0 < end
        )
        out.append(Violation(bound, t0, t1, float(y[j]), float(t[j]), overlapping))
    return out


def violations(
    result: Result, bounds: Iterable[Bound], phases: Phases | None = None
) -> tuple[Violation, ...]:
    """Every violation of ``bounds`` in ``result``, read from its dense data (the output
    points and every crossing and extreme located between them), ordered by start time,
    variable and side. Bounds on variables the result does not hold are skipped."""
    found: list[Violation] = []
    for b in bounds:
        if b.variable in result:
            t, y = result.dense(b.variable)
            found += find_violations(t, y, b, phases)
    found.sort(key=lambda v: (v.t_start, v.variable, v.bound.side))
    return tuple(found)
