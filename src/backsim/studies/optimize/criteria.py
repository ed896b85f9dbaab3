"""What an optimization minimizes and holds: figures of a simulated design and extra
constraints on them.

A *figure* is one number of a simulated duty cycle: an energy of the balance [J] over
the whole cycle or a phase (``energy_in``, ``energy_mech``, ``losses``,
``energy_in(working)``), or a statistic of a variable over the cycle (``max(p_A)``,
``min(p_B)``, ``max(abs(x_V))``, ``mean(F_f)``, ``final(x_p)``) [the variable's unit].
An extra *constraint* bounds a figure: ``max(p_A) <= 180 bar``; the case's limits apply
besides, always.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from backsim.studies.case import Case, Reader, text_number
from backsim.studies.evaluate import VariantRun

__all__ = [
    "FIGURE_HELP",
    "PENALTY_CONSTRAINT",
    "Constraint",
    "Figure",
    "parse_constraint",
    "parse_figure",
]

#: A constraint whose figure is not a number (a failed simulation, no mechanical energy)
#: is broken by this much (normalized), so that the search's models stay bounded.
PENALTY_CONSTRAINT = 0.5

_ENERGIES = ("energy_in", "energy_mech", "losses")
_STATISTICS = ("max", "min", "mean", "final")
_FIGURE = re.compile(
    r"^(?P<func>[A-Za-z_]\w*)\s*(?:\(\s*(?:(?P<abs>abs)\s*\(\s*(?P<inner>[^()]+?)\s*\)"
    r"|(?P<arg>[^()]+?))\s*\))?$"
)
_CONSTRAINT = re.compile(r"^(?P<lhs>.+?)\s*(?P<op><=|>=)\s*(?P<rhs>[^<>=]+)$")

#: The figures one can write, in words (for messages and ``--help``).
FIGURE_HELP = (
    "energy_in, energy_mech or losses (whole cycle), the same with a phase as in "
    "energy_in(working), or a statistic of a variable over the cycle: max(p_A), min(p_B), "
    "max(abs(x_V)), mean(F_f), final(x_p)"
)


@dataclass(frozen=True)
class Figure:
    """A figure of a simulated design: an energy of the balance [J] over the cycle or a
    phase (``kind`` energy_in, energy_mech, losses), or a statistic (max, min, mean,
    final; of the absolute value if ``absolute``) of ``variable`` [``unit``]."""

    text: str
    kind: str
    unit: str
    variable: str = ""
    phase: str = ""
    absolute: bool = False

    def value(self, run: VariantRun) -> float:
        """The figure of ``run`` [unit]; nan for ``energy_mech`` where there is none."""
        if self.kind in _ENERGIES:
            balance = run.phases[self.phase] if self.phase else run.total
            if self.kind == "energy_in":
                return balance.energy_in
            if self.kind == "energy_mech":
                return math.nan if balance.energy_out is None else balance.energy_out
            return balance.losses_total
        if self.kind in ("max", "min"):
            # The output points and the extremes located between them.
            _, y = run.result.dense(self.variable)
            y = np.abs(y) if self.absolute else y
            return float(np.max(y) if self.kind == "max" else np.min(y))
        y = np.asarray(run.result[self.variable], dtype=float)
        if self.absolute:
            y = np.abs(y)
        if self.kind == "mean":  # over time (trapezoids), not over the output points
            t = np.asarray(run.result.time, dtype=float)
            area = float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))
            return area / float(t[-1] - t[0])
        return float(y[-1])


@dataclass(frozen=True)
class Constraint:
    """An extra constraint ``figure <= value`` (``op`` "<=") or ``>=``, ``value`` in the
    figure's unit. Its normalized value (:meth:`excess`) is <= 0 where it holds."""

    text: str
    figure: Figure
    op: str
    value: float
    scale: float

    def excess(self, run: VariantRun) -> float:
        """How far ``run`` breaks the constraint, divided by ``scale`` (<= 0: holds)."""
        lhs = self.figure.value(run)
        if not math.isfinite(lhs):
            return PENALTY_CONSTRAINT
        d = lhs - self.value if self.op == "<=" else self.value - lhs
        return d / self.scale


def parse_figure(case: Case, text: str, key: str = "--objective") -> Figure:
    """A figure written as ``energy_in``, ``energy_in(PHASE)``, ``max(VAR)``,
    ``max(abs(VAR))``, ``min(VAR)``, ``mean(VAR)`` or ``final(VAR)``.

    Raises
    ------
    CaseError
        Not a figure, an unknown phase or variable (the message names ``key``).
    """
    r = Reader(case.path)
    m = _FIGURE.match(text.strip())
    if not m:
        raise r.error(key, f"cannot read {text!r}", FIGURE_HELP)
    func, arg = m.group("func"), m.group("arg") or m.group("inner")
    absolute = m.group("abs") is not None
    if func in _ENERGIES:
        if absolute:
            raise r.error(key, f"{text!r}: abs() is for statistics of variables", FIGURE_HELP)
        unit = case.unit(case.report.energy_in)
        if func == "energy_mech" and case.report.energy_mech is None:
            raise r.error(key, "the case names no energy_mech in [report]", FIGURE_HELP)
        phases = [p.name for p in case.phases]
        if arg is not None and arg not in phases:
            raise r.error(
                key,
                f"there is no phase {arg!r}",
                f"one of the phases {', '.join(phases) or '(none defined)'}",
            )
        return Figure(text.strip(), func, unit, phase=arg or "")
    if func not in _STATISTICS or arg is None:
        raise r.error(key, f"unknown figure {text!r}", FIGURE_HELP)
    variable = r.known_variable(arg, key, case.model)
    return Figure(text.strip(), func, case.unit(variable), variable=variable, absolute=absolute)


def parse_constraint(case: Case, text: str, key: str = "--constraint") -> Constraint:
    """``FIGURE <= VALUE`` or ``FIGURE >= VALUE``: a figure as in :func:`parse_figure`,
    a value as a number in the figure's unit or with a unit (``max(p_A) <= 180 bar``).

    The constraint is normalized by the value's magnitude (for a value of 0: by the
    largest bound of the case's limits on the variable, else 1).

    Raises
    ------
    CaseError
        Not a constraint, or a value of another dimension than the figure's.
    """
    r = Reader(case.path)
    m = _CONSTRAINT.match(text.strip())
    expected = (
        f"FIGURE <= VALUE or FIGURE >= VALUE, e.g. 'max(p_A) <= 180 bar'; FIGURE: {FIGURE_HELP}"
    )
    if not m:
        raise r.error(key, f"cannot read {text!r}", expected)
    figure = parse_figure(case, m.group("lhs"), key)
    value = r.quantity(
        text_number(m.group("rhs").strip()), key, figure.unit, what=f"the limit of {figure.text}"
    )
    scale = abs(value)
    if scale == 0.0:
        scale = _variable_scale(case, figure.variable) if figure.variable else 1.0
    return Constraint(text.strip(), figure, m.group("op"), value, scale)


def _variable_scale(case: Case, variable: str) -> float:
    """The largest magnitude among the numeric and parameter bounds on ``variable``
    (baseline values), else 1."""
    params = case.baseline.parameters
    values = []
    for lim in case.limits:
        if lim.variable == variable:
            for raw in (lim.lower, lim.upper):
                if isinstance(raw, str):
                    values.append(abs(params[raw]))
                elif raw is not None:
                    values.append(abs(float(raw)))
    return max([v for v in values if v > 0.0], default=1.0)
