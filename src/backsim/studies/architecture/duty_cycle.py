"""Whether cases share one duty cycle: the condition of an architecture comparison.

Two cases share a duty cycle when they simulate the same interval [s], define the same
phases (names and bounds [s]) and prescribe the same reference signals: the same kind
(points, steps, a constant, a CSV table), the same times [s], the same values once in
one unit, the same value before the first step and the same filter (kind, order,
cut-off [Hz], normalization). The prescribed variables may have other names (``x_p``
of a cylinder, ``x`` of a slide) and the references another order; their labels do not
count. Numbers count as equal to a relative 1e-9 (:data:`RELATIVE`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from backsim.studies.architecture.errors import DutyCycleMismatch
from backsim.studies.case import Case, DutyCycleSignal, FilterSpec, convert, same_dimension

__all__ = ["RELATIVE", "check_same_duty_cycle", "duty_cycle_difference", "signal_difference"]

#: Numbers of two duty cycles are equal to this relative tolerance.
RELATIVE = 1e-9


def check_same_duty_cycle(cases: Sequence[Case]) -> None:
    """Every case against the first one; raises :class:`DutyCycleMismatch` naming the
    first case that differs, the first case's file and the difference."""
    first = cases[0]
    for case in cases[1:]:
        difference = duty_cycle_difference(first, case)
        if difference is not None:
            raise DutyCycleMismatch(case.path, first.path, difference)


def duty_cycle_difference(a: Case, b: Case) -> str | None:
    """How the duty cycle of case ``b`` differs from that of case ``a``, in words
    (``b`` is "it", ``a`` "the other"), or None where they are the same."""
    sa, sb = a.simulation, b.simulation
    if not (_same(sa.t_start, sb.t_start) and _same(sa.t_end, sb.t_end)):
        return (
            f"it simulates {sb.t_start:g}-{sb.t_end:g} s, the other {sa.t_start:g}-{sa.t_end:g} s"
        )
    pa, pb = _phases(a), _phases(b)
    if len(pa) != len(pb) or any(
        x[0] != y[0] or not (_same(x[1], y[1]) and _same(x[2], y[2]))
        for x, y in zip(pa, pb, strict=False)
    ):
        return f"its phases are {_phase_words(pb)}, the other's {_phase_words(pa)}"
    if len(a.duty_cycle) != len(b.duty_cycle):
        return f"it prescribes {_reference_words(b)}, the other {_reference_words(a)}"
    unmatched = list(b.duty_cycle)
    for ref in a.duty_cycle:
        equal = next((s for s in unmatched if signal_difference(ref, s) is None), None)
        if equal is not None:
            unmatched.remove(equal)
            continue
        near = next((s for s in unmatched if same_dimension(s.unit, ref.unit)), unmatched[0])
        return (
            f"the other's {_describe(ref)} has no equal in this case; the nearest, "
            f"{_describe(near)}, differs in {signal_difference(ref, near)}"
        )
    return None


def signal_difference(a: DutyCycleSignal, b: DutyCycleSignal) -> str | None:
    """The first way in which reference ``b`` differs from reference ``a`` (the name of
    the prescribed variable and the label aside), in words, or None."""
    if a.source != b.source:
        return f"its kind ({b.source}, the other {a.source})"
    if not same_dimension(a.unit, b.unit):
        return f"its unit ({b.unit}, the other {a.unit})"
    if len(a.times) != len(b.times):
        return f"its number of points ({len(b.times)}, the other {len(a.times)})"
    for ta, tb in zip(a.times, b.times, strict=True):
        if not _same(ta, tb):
            return f"its times ({tb:g} s, the other {ta:g} s)"
    scale = convert(1.0, b.unit, a.unit)  # b's values in a's unit
    big = max([abs(v) for v in a.values] + [abs(a.initial), 1e-300])
    for k, (va, vb) in enumerate(zip(a.values, b.values, strict=True)):
        if not _same(va, vb * scale, big):
            at = f" at t = {a.times[k]:g} s" if a.times else ""
            return f"its values ({vb * scale:g} {a.unit}{at}, the other {va:g} {a.unit})"
    if not _same(a.initial, b.initial * scale, big):
        return (
            f"its value before the first step ({b.initial * scale:g} {a.unit}, "
            f"the other {a.initial:g} {a.unit})"
        )
    if not _same_filter(a.filter, b.filter):
        return f"its filter ({_filter_words(b.filter)}, the other {_filter_words(a.filter)})"
    return None


def _same(x: float, y: float, scale: float = 0.0) -> bool:
    return math.isclose(x, y, rel_tol=RELATIVE, abs_tol=RELATIVE * abs(scale))


def _same_filter(a: FilterSpec | None, b: FilterSpec | None) -> bool:
    if a is None or b is None:
        return a is b
    return (a.kind, a.order, a.normalized) == (b.kind, b.order, b.normalized) and _same(
        a.f_cut, b.f_cut
    )


def _filter_words(f: FilterSpec | None) -> str:
    if f is None:
        return "none"
    norm = "normalized" if f.normalized else "not normalized"
    return f"{f.kind} of order {f.order} at {f.f_cut:g} Hz, {norm}"


def _phases(case: Case) -> list[tuple[str, float, float]]:
    return [(p.name, p.start, p.end) for p in case.phases]


def _phase_words(phases: list[tuple[str, float, float]]) -> str:
    return ", ".join(f"{n} {s:g}-{e:g} s" for n, s, e in phases) or "none"


def _reference_words(case: Case) -> str:
    n = len(case.duty_cycle)
    names = ", ".join(s.variable for s in case.duty_cycle)
    return f"{n} reference{'s' if n != 1 else ''} ({names})"


def _describe(ref: DutyCycleSignal) -> str:
    label = f"{ref.label} " if ref.label else "reference "
    return f"{label}{ref.variable} ({ref.source} in {ref.unit})"
