"""Limits and their violations over a simulated time series.

A :class:`Bound` is one side of a limit (``lower`` or ``upper``) with its value resolved
for one parameter set. Bounds come from two places: the case file's ``[limits]`` and the
``min``/``max`` the model declares on its variables; the same bound found in both is kept
once, with both sources. :func:`find_violations` returns each contiguous window of the
output grid in which a variable lies beyond a bound, with the crossing times interpolated
linearly between grid points and the extreme value reached in the window.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from backsim.studies.case import Limit, ModelVariable, Phase

__all__ = ["Aliases", "Bound", "Violation", "resolve_bounds", "find_violations"]

#: A sample violates a bound when it lies beyond it by more than this, relative to
#: ``max(1, |limit|)`` (round-off of the integrator is not a violation).
TOLERANCE = 1e-9


@dataclass(frozen=True)
class Bound:
    """``variable`` must stay above (``side="lower"``) or below (``"upper"``) ``limit``
    [``unit``]; ``parameter`` names the parameter that gives the value, if any;
    ``sources`` says where the bound was declared (``"case"``, ``"model"``)."""

    variable: str
    side: str
    limit: float
    unit: str
    sources: tuple[str, ...] = ("case",)
    parameter: str | None = None
    label: str = ""

    def describe(self) -> str:
        op = ">=" if self.side == "lower" else "<="
        value = self.parameter if self.parameter else f"{self.limit:g} {self.unit}"
        return f"{self.variable} {op} {value}"


@dataclass(frozen=True)
class Violation:
    """A window ``[t_start, t_end]`` [s] in which ``bound`` is violated; the variable
    reaches ``extreme`` [``bound.unit``] at ``t_extreme``; ``phases`` overlapping it."""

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

    def to_dict(self) -> dict[str, object]:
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


def _value(raw: float | str, parameters: Mapping[str, float]) -> tuple[float, str | None]:
    if isinstance(raw, str):
        return float(parameters[raw]), raw
    return float(raw), None


def resolve_bounds(
    limits: Iterable[Limit],
    variables: Mapping[str, ModelVariable],
    parameters: Mapping[str, float],
    aliases: Aliases | None = None,
) -> tuple[Bound, ...]:
    """Every bound of the case's ``limits`` and of the model's declared min/max, with
    parameter names replaced by their values in ``parameters``. Bounds on names that
    stand for the same quantity (``aliases``) are expressed on its preferred name, and
    duplicates are merged."""
    names = aliases or Aliases({})
    found: dict[tuple[str, str, float], Bound] = {}

    def add(variable: str, side: str, raw: float | str | None, source: str, label: str) -> None:
        if raw is None:
            return
        value, par = _value(raw, parameters)
        shown, sign = names.preferred(variable)  # variable = sign * shown
        if sign < 0:
            side = "upper" if side == "lower" else "lower"
            value, par = -value, None
        key = (shown, side, value)
        old = found.get(key)
        if old is None:
            unit = variables[shown].unit if shown in variables else variables[variable].unit
            found[key] = Bound(shown, side, value, unit, (source,), par, label)
        elif source not in old.sources:
            found[key] = Bound(
                shown,
                side,
                value,
                old.unit,
                (*old.sources, source),
                old.parameter or par,
                old.label or label,
            )

    for lim in limits:
        add(lim.variable, "lower", lim.lower, "case", lim.label)
        add(lim.variable, "upper", lim.upper, "case", lim.label)
    for var in variables.values():
        add(var.name, "lower", var.min, "model", var.description)
        add(var.name, "upper", var.max, "model", var.description)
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
    phases: Sequence[Phase] = (),
) -> list[Violation]:
    """The windows of ``time`` in which ``values`` violate ``bound``, in order."""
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
    for i0, i1 in zip(starts, ends, strict=True):
        t0 = float(t[0]) if i0 == 0 else _crossing(t, excess, i0 - 1, i0)
        t1 = float(t[-1]) if i1 == len(t) - 1 else _crossing(t, excess, i1 + 1, i1)
        window = slice(i0, i1 + 1)
        j = i0 + int(np.argmax(excess[window]))
        overlapping = tuple(p.name for p in phases if p.start <= t1 and t0 < p.end)
        out.append(Violation(bound, t0, t1, float(y[j]), float(t[j]), overlapping))
    return out
