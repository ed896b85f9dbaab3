"""Constrained sizing: the design that minimizes a figure while every limit holds.

The problem: choose design parameters ``x`` (each within ``[lower, upper]``) to minimize a
figure of the duty cycle (by default the energy drawn, ``energy_in`` [J]) subject to

- every limit of the case (``[limits]`` and the model's declared min/max) over the whole
  cycle: one constraint per bound, its value the worst excess over the output grid
  divided by the variable's scale (the largest magnitude among its bounds), so that
  ``max(x_V) <= 1`` becomes ``max(x_V) - 1 <= 0`` and ``p_A <= p_S`` becomes
  ``(max(p_A) - p_S)/p_S <= 0``; bounds that name a parameter (``p_S``) follow it;
- optional extra constraints such as ``max(p_A) <= 180 bar`` (:func:`parse_constraint`).

The simulator gives no sensitivities, so the search is derivative-free: scipy's COBYQA
(Powell's derivative-free trust-region SQP with quadratic models, default) or COBYLA
(linear models), on normalized design coordinates in ``[0, 1]`` (logarithmic for a
parameter whose bounds span a factor of 10 or more), started from several points of a
Latin hypercube (fixed seed) to avoid poor local optima. Each evaluation is
one backward simulation of the model, built once per process (``jit=True``); the starts
run in worker processes (``workers``), the result does not depend on how many. A
simulation that fails (the inverse ceases to exist: the drive cannot follow the duty
cycle) is infeasible: every constraint gets a penalty, the objective that of the nearest
design that ran, so that the models of the search stay smooth; its error is recorded.
The optimum is the best feasible evaluation; it is simulated once more and analysed
like a variant of the case (energies, violations), and compared with every named
variant. Constraints within a tolerance of 0 there, and design bounds reached, are
reported active.

``backsim optimize CASE --design A_p=3cm^2:10cm^2 ...`` writes ``optimum.json``,
``evaluations.csv`` (every simulation of the search) and the time series of the optimum
and of the variants (``NAME/timeseries.parquet``) to the output folder; the design
bounds may also come from the case's ``[study.optimize]`` table (see
:func:`settings_from_case`).

Every simulated design is also appended to ``evaluations.jsonl`` in the output folder
as soon as it is done (the journal). Interrupted (Ctrl-C, SIGTERM, even SIGKILL), the
optimization keeps it; the same command run again into the same folder reads the
designs of the same problem from it and does not simulate them again: the search is
deterministic, so it replays to where it stopped in moments and goes on.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import hashlib
import json
import math
import os
import re
import sys
import time as _time
import tomllib
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from backsim import __version__, interrupts
from backsim.io import OutputFolder
from backsim.simulate import SimulationError
from backsim.studies.case import Case, Reader, Variant, convert, load_case
from backsim.studies.evaluate import VariantRun, analyse, build_simulator
from backsim.studies.limits import TOLERANCE, Aliases, Bound
from backsim.studies.outputs import write_csv, write_json, write_parquet, write_png

__all__ = [
    "METHODS",
    "Constraint",
    "DesignVariable",
    "Evaluation",
    "Figure",
    "Optimum",
    "Settings",
    "StartReport",
    "optimize",
    "parse_constraint",
    "parse_design",
    "parse_figure",
    "register",
    "settings_from_case",
]

#: Bounds on the search's size (a guard against a typo: each evaluation is a simulation).
MAX_STARTS = 10_000
MAX_EVALS = 1_000_000
#: The file whose presence says that an optimize folder is complete.
OPTIMUM = "optimum.json"

#: Derivative-free local methods of scipy.optimize.minimize that are offered.
METHODS = ("cobyqa", "cobyla")
#: A failed simulation is infeasible: every normalized constraint gets this value, the
#: normalized objective that of the nearest design of the same search that ran (so that
#: the objective's model stays smooth and the constraints' models learn the edge), or
#: PENALTY_OBJECTIVE if none ran yet.
PENALTY_CONSTRAINT = 0.5
PENALTY_OBJECTIVE = 2.0
#: Log coordinates for a design parameter whose bounds span at least this factor.
LOG_SPAN = 10.0
#: First step of each local search (trust-region radius), in normalized coordinates.
FIRST_STEP = 0.25


# -- the problem -----------------------------------------------------------------------


@dataclass(frozen=True)
class DesignVariable:
    """A design parameter ``name`` varied within ``[lower, upper]`` [``unit``, the
    model's]; shown in ``display_unit``; searched on a log scale if ``log``."""

    name: str
    lower: float
    upper: float
    unit: str
    display_unit: str
    log: bool = False

    def to_value(self, z: float) -> float:
        """The value [unit] at normalized coordinate ``z`` in [0, 1]."""
        z = min(1.0, max(0.0, float(z)))
        if self.log:
            return float(self.lower * (self.upper / self.lower) ** z)
        return float(self.lower + z * (self.upper - self.lower))

    def to_coordinate(self, value: float) -> float:
        """The normalized coordinate of ``value`` [unit] (outside [0, 1] if out of bounds)."""
        if self.upper == self.lower:
            return 0.0
        if self.log:
            return math.log(value / self.lower) / math.log(self.upper / self.lower)
        return (value - self.lower) / (self.upper - self.lower)

    def shown(self, value: float) -> float:
        """``value`` [unit] in the display unit."""
        return convert(value, self.unit, self.display_unit)


_FIGURES = ("energy_in", "energy_mech", "losses")
_STATISTICS = ("max", "min", "mean", "final")
_FIGURE = re.compile(
    r"^(?P<func>[A-Za-z_]\w*)\s*(?:\(\s*(?:(?P<abs>abs)\s*\(\s*(?P<inner>[^()]+?)\s*\)"
    r"|(?P<arg>[^()]+?))\s*\))?$"
)
_FIGURE_HELP = (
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
        """The figure of ``run`` [unit]."""
        if self.kind in _FIGURES:
            balance = run.phases[self.phase] if self.phase else run.total
            if self.kind == "energy_in":
                return balance.energy_in
            if self.kind == "energy_mech":
                return math.nan if balance.energy_mech is None else balance.energy_mech
            return balance.losses_total
        if self.kind in ("max", "min"):
            # The output points and the extremes located between them.
            _, y = run.result.dense(self.variable)
            y = np.abs(y) if self.absolute else y
            return float(np.max(y) if self.kind == "max" else np.min(y))
        y = np.asarray(run.result[self.variable], dtype=float)
        if self.absolute:
            y = np.abs(y)
        if self.kind == "mean":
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


@dataclass(frozen=True)
class Settings:
    """What to optimize and how.

    ``design``: the parameters varied; ``objective``: the figure minimized;
    ``constraints``: extra constraints (the case's limits always apply); ``variant``:
    the variant giving every other parameter (default: the baseline); ``starts``:
    Latin-hypercube starting points (``seed``); ``max_evals``: simulations in all
    (shared by the starts); ``method``: one of :data:`METHODS`; ``margin``: the
    normalized constraints are held to ``<= -margin`` in the search so that its points
    land strictly inside; ``active_tol``: a constraint whose normalized value is within
    this of 0 (a design bound within it in normalized coordinates) is reported active;
    ``jit``: compile the model with gcc; ``max_steps``: the integrator's step limit
    between two output points (``SimulationOptions.max_num_steps``): a design whose
    inverse ceases to exist makes the integrator grind with tiny steps; the limit stops
    it after a fixed amount of work, the same on every machine, so the same command gives
    the same optimum anywhere; ``time_limit`` [s]: a last-resort wall-clock guard
    (``SimulationOptions.max_wall_s``; 0, the default: none; a run stopped by it makes
    the result depend on the machine's load).
    """

    design: tuple[DesignVariable, ...]
    objective: Figure
    constraints: tuple[Constraint, ...] = ()
    variant: str = ""
    starts: int = 6
    max_evals: int = 300
    seed: int = 0
    method: str = "cobyqa"
    margin: float = 1e-4
    active_tol: float = 5e-3
    jit: bool = True
    max_steps: int = 500
    time_limit: float = 0.0


def _reader(case: Case) -> Reader:
    return Reader(case.path)


_NUMBER = re.compile(r"^\s*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*")


def _quantity(case: Case, text: object, key: str, unit: str, what: str) -> tuple[float, str]:
    """A quantity (number in ``unit`` or a string with its own unit) in ``unit``, and
    the unit it was written in (``unit`` for a bare number)."""
    r = _reader(case)
    if isinstance(text, str):
        stripped = text.strip()
        m = _NUMBER.match(stripped)
        if m and m.end() == len(stripped):
            return r.quantity(float(stripped), key, unit, what=what), unit
        written = stripped[m.end() :].strip() if m else ""
        return r.quantity(stripped, key, unit, what=what), written or unit
    return r.quantity(text, key, unit, what=what), unit


def parse_design(
    case: Case,
    name: str,
    lower: object,
    upper: object,
    key: str = "--design",
) -> DesignVariable:
    """The design variable ``name`` in ``[lower, upper]``: each bound a number in the
    model's unit of the parameter or a string with a unit (``"3 cm^2"``, ``"100bar"``).
    Raises CaseError naming ``key``."""
    r = _reader(case)
    params = case.model.parameters
    if name not in params:
        close = difflib.get_close_matches(name, list(params), n=3, cutoff=0.6)
        hint = f"; did you mean {' or '.join(close)}?" if close else ""
        raise r.error(
            key,
            f"the model {case.model.name!r} has no parameter {name!r}{hint}",
            "NAME=LOW:HIGH with NAME a parameter of the model",
        )
    unit = params[name].unit
    what = f"a bound of parameter {name} [{unit}]"
    lo, shown = _quantity(case, lower, key, unit, what)
    hi, _ = _quantity(case, upper, key, unit, what)
    if not lo < hi:
        raise r.error(key, f"{name}: the lower bound is not below the upper bound", "LOW < HIGH")
    log = lo > 0.0 and hi / lo >= LOG_SPAN
    return DesignVariable(name, lo, hi, unit, shown, log)


def parse_design_option(case: Case, text: str, key: str = "--design") -> DesignVariable:
    """``NAME=LOW:HIGH`` (``A_p=3cm^2:10cm^2``, ``alpha=0.3:1``) as a design variable."""
    expected = "NAME=LOW:HIGH, e.g. A_p=3cm^2:10cm^2 or p_S=100bar:300bar"
    name, eq, rng = text.partition("=")
    lo, colon, hi = rng.partition(":")
    if not eq or not colon or not name.strip() or not lo.strip() or not hi.strip():
        raise _reader(case).error(key, f"got {text!r}", expected)
    return parse_design(case, name.strip(), lo.strip(), hi.strip(), key)


def parse_figure(case: Case, text: str, key: str = "--objective") -> Figure:
    """A figure (:class:`Figure`) written as ``energy_in``, ``energy_in(PHASE)``,
    ``max(VAR)``, ``max(abs(VAR))``, ``min(VAR)``, ``mean(VAR)`` or ``final(VAR)``."""
    r = _reader(case)
    m = _FIGURE.match(text.strip())
    if not m:
        raise r.error(key, f"cannot read {text!r}", _FIGURE_HELP)
    func, arg = m.group("func"), m.group("arg") or m.group("inner")
    absolute = m.group("abs") is not None
    if func in _FIGURES:
        if absolute:
            raise r.error(key, f"{text!r}: abs() is for statistics of variables", _FIGURE_HELP)
        unit = case.unit(case.report.energy_in)
        if func == "energy_mech" and case.report.energy_mech is None:
            raise r.error(key, "the case names no energy_mech in [report]", _FIGURE_HELP)
        phases = [p.name for p in case.phases]
        if arg is not None and arg not in phases:
            raise r.error(
                key,
                f"there is no phase {arg!r}",
                f"one of the phases {', '.join(phases) or '(none defined)'}",
            )
        return Figure(text.strip(), func, unit, phase=arg or "")
    if func not in _STATISTICS or arg is None:
        raise r.error(key, f"unknown figure {text!r}", _FIGURE_HELP)
    variable = r.known_variable(arg, key, case.model)
    return Figure(text.strip(), func, case.unit(variable), variable=variable, absolute=absolute)


_CONSTRAINT = re.compile(r"^(?P<lhs>.+?)\s*(?P<op><=|>=)\s*(?P<rhs>[^<>=]+)$")


def parse_constraint(case: Case, text: str, key: str = "--constraint") -> Constraint:
    """``FIGURE <= VALUE`` or ``FIGURE >= VALUE``: a figure as in :func:`parse_figure`,
    a value as a number in the figure's unit or with a unit (``max(p_A) <= 180 bar``)."""
    r = _reader(case)
    m = _CONSTRAINT.match(text.strip())
    expected = (
        f"FIGURE <= VALUE or FIGURE >= VALUE, e.g. 'max(p_A) <= 180 bar'; FIGURE: {_FIGURE_HELP}"
    )
    if not m:
        raise r.error(key, f"cannot read {text!r}", expected)
    figure = parse_figure(case, m.group("lhs"), key)
    value, _ = _quantity(
        case, m.group("rhs").strip(), key, figure.unit, f"the limit of {figure.text}"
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


# -- reading [study.optimize] ------------------------------------------------------------

_STUDY_KEYS = (
    "design",
    "objective",
    "constraints",
    "variant",
    "starts",
    "max_evals",
    "seed",
    "method",
)


def study_table(case: Case) -> dict[str, Any]:
    """The case file's ``[study.optimize]`` table (empty if there is none)."""
    data = tomllib.loads(Path(case.path).read_text(encoding="utf-8"))
    r = _reader(case)
    study = data.get("study", {})
    r.table(study, "study", None)
    table = study.get("optimize", {})
    return r.table(table, "study.optimize", _STUDY_KEYS)


def settings_from_case(case: Case, **overrides: Any) -> Settings:
    """Settings from the case's ``[study.optimize]`` table::

        [study.optimize]
        objective = "energy_in"                     # default
        constraints = ["max(p_A) <= 180 bar"]       # extra constraints (default none)
        variant = "table2"                          # gives the other parameters
        starts = 6
        max_evals = 300
        seed = 0
        method = "cobyqa"
        design = { A_p = ["3 cm^2", "10 cm^2"], alpha = [0.3, 1] }

    ``overrides`` (Settings fields, already parsed) replace what the table says; a
    ``design`` override replaces the table's design as a whole.
    """
    t = study_table(case)
    r = _reader(case)
    values: dict[str, Any] = {}
    if "design" in t:
        d = r.table(t["design"], "study.optimize.design", None)
        design = []
        for name, pair in d.items():
            key = f"study.optimize.design.{name}"
            if not isinstance(pair, list) or len(pair) != 2:
                raise r.error(key, f"got {pair!r}", "[LOW, HIGH] (numbers or strings with units)")
            design.append(parse_design(case, name, pair[0], pair[1], key))
        values["design"] = tuple(design)
    if "objective" in t:
        values["objective"] = parse_figure(
            case, r.text(t["objective"], "study.optimize.objective"), "study.optimize.objective"
        )
    if "constraints" in t:
        items = t["constraints"]
        if not isinstance(items, list):
            raise r.error("study.optimize.constraints", "not an array", "an array of strings")
        values["constraints"] = tuple(
            parse_constraint(
                case,
                r.text(c, f"study.optimize.constraints[{i}]"),
                f"study.optimize.constraints[{i}]",
            )
            for i, c in enumerate(items)
        )
    if "variant" in t:
        name = r.text(t["variant"], "study.optimize.variant")
        case.variant(name)
        values["variant"] = name
    for k in ("starts", "max_evals", "seed"):
        if k in t:
            values[k] = r.integer(t[k], f"study.optimize.{k}", 0 if k == "seed" else 1)
    if "method" in t:
        values["method"] = _method(case, t["method"], "study.optimize.method")
    values.update({k: v for k, v in overrides.items() if v is not None})
    if not values.get("design"):
        raise r.error(
            "--design",
            "no design parameter is given",
            "at least one --design NAME=LOW:HIGH or a [study.optimize] design table",
        )
    values.setdefault("objective", parse_figure(case, "energy_in"))
    settings = Settings(**values)
    for name, value, top in (
        ("starts", settings.starts, MAX_STARTS),
        ("max_evals", settings.max_evals, MAX_EVALS),
    ):
        given = overrides.get(name) is not None
        key = f"--{name.replace('_', '-')}" if given else f"study.optimize.{name}"
        if not 1 <= value <= top:
            raise r.error(key, f"got {value:,}", f"an integer from 1 to {top:,}")
    if settings.starts > settings.max_evals:
        # Each start needs at least one simulation of the budget max_evals.
        raise r.error(
            "--starts" if overrides.get("starts") is not None else "study.optimize.starts",
            f"{settings.starts:,} starts for {settings.max_evals:,} simulations in all",
            "no more starts than --max-evals (each start simulates at least once)",
        )
    return settings


def _method(case: Case, value: object, key: str) -> str:
    text = str(value).strip().lower()
    if text not in METHODS:
        raise _reader(case).error(key, f"got {value!r}", f"one of {', '.join(METHODS)}")
    return text


# -- evaluations -----------------------------------------------------------------------


@dataclass(frozen=True)
class Evaluation:
    """One simulated design: ``design`` (name -> value [model unit]), the figure
    ``objective`` [its unit] (nan if the run failed), ``energy_in`` [J], the normalized
    ``constraints`` (name -> value, <= 0 where it holds), ``feasible`` (no limit broken
    beyond the tolerance of the violation check, every extra constraint held),
    ``error`` (the simulation's message, empty if it ran), the ``start`` it belongs to
    (-1: not part of a local search) and its wall time [s]. Mappings are plain dicts
    (picklable for worker processes); treat them as read-only."""

    index: int
    start: int
    design: Mapping[str, float]
    objective: float
    energy_in: float
    constraints: Mapping[str, float]
    feasible: bool
    error: str = ""
    seconds: float = 0.0

    @property
    def worst(self) -> float:
        """The largest normalized constraint value (> 0: something is broken)."""
        return max(self.constraints.values(), default=math.inf)

    def row(self) -> dict[str, Any]:
        """A flat row for ``evaluations.csv``."""
        out: dict[str, Any] = {"evaluation": self.index, "start": self.start}
        out.update(self.design)
        out.update(
            objective=self.objective,
            energy_in_J=self.energy_in,
            feasible=self.feasible,
            worst_constraint=self.worst if self.constraints else math.nan,
        )
        out.update({f"g[{k}]": v for k, v in self.constraints.items()})
        out.update(error=self.error, seconds=self.seconds)
        return out


@dataclass(frozen=True)
class StartReport:
    """One local search: its start point (normalized and in model units), the number
    of simulations it used, the best feasible objective it reached (nan if none), and
    scipy's message."""

    index: int
    start: tuple[float, ...]
    design: Mapping[str, float]
    evaluations: int
    best_objective: float
    message: str


def _bound_name(b: Bound) -> str:
    op = ">=" if b.side == "lower" else "<="
    if b.parameter:
        return f"{b.variable} {op} {b.parameter}"
    unit = "" if b.unit in ("", "1") else f" {b.unit}"
    return f"{b.variable} {op} {b.limit:g}{unit}"


def _scales(bounds: Sequence[Bound]) -> dict[str, float]:
    """Per variable: the largest magnitude among its bounds (1 if all are 0)."""
    out: dict[str, float] = {}
    for b in bounds:
        out[b.variable] = max(out.get(b.variable, 0.0), abs(b.limit))
    return {k: (v if v > 0.0 else 1.0) for k, v in out.items()}


def measure(run: VariantRun, settings: Settings) -> tuple[float, dict[str, float], bool]:
    """The objective [its unit], the normalized constraints (name -> value, <= 0 holds)
    and the feasibility of a simulated design. A bound holds within the tolerance of
    :func:`backsim.studies.limits.find_violations`, so that a feasible design is one
    with no violation in its summary."""
    scales = _scales(run.bounds)
    values: dict[str, float] = {}
    feasible = True
    for b in run.bounds:
        if b.variable not in run.result:
            continue
        e = run.result.extreme(b.variable)  # located between output points
        worst = float(e.max - b.limit) if b.side == "upper" else float(b.limit - e.min)
        values[_bound_name(b)] = worst / scales[b.variable]
        feasible = feasible and worst <= TOLERANCE * max(1.0, abs(b.limit))
    for c in settings.constraints:
        g = c.excess(run)
        values[c.text] = g
        feasible = feasible and g <= 0.0
    objective = settings.objective.value(run)
    return objective, values, feasible and math.isfinite(objective)


#: Errors of a run that make a design infeasible (RuntimeError: a CasADi/SUNDIALS
#: failure that the simulator did not translate).
_RUN_ERRORS = (SimulationError, ArithmeticError, ValueError, RuntimeError)


@dataclass(frozen=True, eq=False)
class _Built:
    """A case with its simulator, built once per process."""

    case: Case
    sim: Any
    aliases: Aliases
    build_s: float
    notes: tuple[str, ...]


#: Simulators built in THIS process, by (case file, jit, step and time limits): CasADi
#: functions cannot be pickled, so each worker process builds its own once and keeps it
#: for its starts.
_BUILT: dict[tuple[str, bool, int, float], _Built] = {}


def _built(case_path: str, settings: Settings, case: Case | None = None) -> _Built:
    """The simulator of the case at ``case_path`` for ``settings`` (jit, step limit,
    time limit) in this process, built on first use."""
    key = (str(case_path), settings.jit, settings.max_steps, settings.time_limit)
    if key not in _BUILT:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            case = case if case is not None else load_case(case_path)
            watched = [c.figure.variable for c in settings.constraints if c.figure.variable]
            watched += [settings.objective.variable] if settings.objective.variable else []
            sim = build_simulator(
                case,
                watch=tuple(dict.fromkeys([*case.report.peaks, *watched])),
                jit=settings.jit,
                max_num_steps=settings.max_steps,
                max_wall_s=settings.time_limit or None,
            )
        notes = tuple(dict.fromkeys(" ".join(str(w.message).split()) for w in caught))
        aliases = Aliases.of_flat(sim.compiled.sorted.model.flat)
        _BUILT.clear()  # one case per process at a time
        _BUILT[key] = _Built(case, sim, aliases, float(sim.build_s), notes)
    return _BUILT[key]


def _design_variant(name: str, base: Mapping[str, float], design: Mapping[str, float]) -> Variant:
    params = dict(base)
    params.update(design)
    return Variant(name, name, MappingProxyType(params), tuple(design))


def simulate_design(
    built: _Built, variant: Variant
) -> tuple[VariantRun | None, str, float, tuple[str, ...]]:
    """Simulate and analyse ``variant``: (run or None, the error message if it failed,
    wall time [s], the warnings' texts)."""
    tic = _time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            # The simulator keeps the solvers' messages in result.stats, off the terminal.
            result = built.sim.run(dict(variant.parameters))
        except _RUN_ERRORS as err:
            kind = "" if isinstance(err, SimulationError) else f"{type(err).__name__}: "
            return None, kind + " ".join(str(err).split()), _time.perf_counter() - tic, ()
    notes = tuple(dict.fromkeys(" ".join(str(w.message).split()) for w in caught))
    run = analyse(built.case, variant, result, built.build_s, built.aliases)
    return run, "", _time.perf_counter() - tic, notes


class _Budget(Exception):
    """The local search has used the simulations given to it."""


@dataclass(frozen=True)
class _Task:
    """What a local search needs, picklable: the case file, the settings, the base
    parameters [SI], the names of the constraints in order (and those held without the
    margin) and the reference objective (that of the base variant: the objective is
    divided by it); the journal that every new evaluation is appended to ("": none),
    the identity of this problem in it, and the evaluations read from it (design key,
    see :func:`_design_key` -> saved evaluation), which are not simulated again."""

    case_path: str
    settings: Settings
    base: Mapping[str, float]
    names: tuple[str, ...]
    unmargined: frozenset[str]
    reference: float
    journal: str = ""
    identity: str = ""
    memo: Mapping[tuple[str, ...], _Saved] = field(default_factory=dict)


@dataclass(frozen=True)
class _Saved:
    """A simulated design as the journal keeps it: the evaluation, whether the
    simulation ran (else it failed), and the notes (warnings) it gave."""

    evaluation: Evaluation
    ran: bool
    notes: tuple[str, ...] = ()


# -- the journal: evaluations kept as they finish, reused by a later run ---------------

#: The journal's file in the output folder (JSON lines, one per simulated design).
JOURNAL = "evaluations.jsonl"
_JOURNAL_FORMAT = "backsim-evaluations/1"


def _design_key(design: Mapping[str, float], names: Sequence[str]) -> tuple[str, ...]:
    """The exact design values in the order of ``names`` (hex floats): the memo's key."""
    return tuple(float(design[n]).hex() for n in names)


def _identity(case: Case, settings: Settings, base: Mapping[str, float]) -> str:
    """What decides the outcome of simulating a design, as a hash: the case file, the
    other parameters, the objective and constraints, the build and step settings, and
    backsim's version (not the bounds, starts or method: they only steer the search)."""
    what = {
        "format": _JOURNAL_FORMAT,
        "backsim": __version__,
        "case_sha256": hashlib.sha256(Path(case.path).read_bytes()).hexdigest(),
        "base": {k: float(v).hex() for k, v in sorted(base.items())},
        "design": [d.name for d in settings.design],
        "objective": repr(settings.objective),
        "constraints": [repr(c) for c in settings.constraints],
        "jit": settings.jit,
        "max_steps": settings.max_steps,
        "time_limit": float(settings.time_limit).hex(),
    }
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:20]


def _read_journal(path: Path, identity: str, names: Sequence[str]) -> dict[tuple[str, ...], _Saved]:
    """The evaluations of problem ``identity`` in the journal at ``path`` (none if there
    is no journal); lines of other problems, and a last line cut off by a kill, are
    skipped."""
    memo: dict[tuple[str, ...], _Saved] = {}
    try:  # a damaged byte spoils its line only
        lines = path.read_bytes().decode("utf-8", errors="replace").splitlines()
    except FileNotFoundError:
        return memo
    for line in lines:
        try:
            d = json.loads(line)
            if not isinstance(d, dict) or d.get("problem") != identity:
                continue
            design = {n: float(d["design"][n]) for n in names}
            ev = Evaluation(
                -1, -1, design, float(d["objective"]), float(d["energy_in"]),
                {str(k): float(v) for k, v in d["constraints"].items()}, bool(d["feasible"]),
                str(d["error"]), float(d["seconds"]),
            )  # fmt: skip
            saved = _Saved(ev, bool(d["ran"]), tuple(str(n) for n in d.get("notes", ())))
        except (ValueError, KeyError, TypeError, AttributeError):
            continue
        memo[_design_key(design, names)] = saved
    return memo


def _append_journal(path: str, identity: str, saved: _Saved) -> None:
    """Append one evaluation to the journal: one line in one write, so that processes
    appending at once do not mix their lines, and a kill loses at most that line."""
    ev = saved.evaluation
    line = json.dumps(
        {
            "problem": identity,
            "design": dict(ev.design),
            "objective": ev.objective,
            "energy_in": ev.energy_in,
            "constraints": dict(ev.constraints),
            "feasible": ev.feasible,
            "error": ev.error,
            "seconds": ev.seconds,
            "ran": saved.ran,
            "notes": list(saved.notes),
        }
    )  # floats as repr (exact); NaN as NaN, which json reads back
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o666)
    try:
        os.write(fd, (line + "\n").encode())
    finally:
        os.close(fd)


def _end_line(path: Path) -> None:
    """End the journal's last line if a kill cut it off, so that the next line appended
    stands on its own."""
    try:
        with open(path, "rb+") as f:
            if f.seek(0, os.SEEK_END) == 0:
                return
            f.seek(-1, os.SEEK_END)
            if f.read(1) != b"\n":
                f.write(b"\n")
    except FileNotFoundError:
        return


def _journal_size(path: Path, identity: str, names: Sequence[str]) -> int:
    """The number of designs of problem ``identity`` in the journal."""
    with contextlib.suppress(OSError):
        return len(_read_journal(path, identity, names))
    return 0


def _kept(case: Case, settings: Settings, journal: Path) -> str:
    """What an interrupted optimization leaves in ``journal``, in words."""
    base = case.variant(settings.variant) if settings.variant else case.baseline
    identity = _identity(case, settings, base.parameters)
    n = _journal_size(journal, identity, [d.name for d in settings.design])
    if not n:
        return "no simulation of the search had finished"
    return (
        f"{n} simulated designs are kept in {journal}; the same command run again reuses "
        "them and goes on from there"
    )


@dataclass
class _Search:
    """One local search's evaluations (a working object)."""

    built: _Built
    task: _Task
    start: int
    budget: int
    log: list[Evaluation] = field(default_factory=list)
    cache: dict[tuple[float, ...], tuple[float, np.ndarray]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    ran: list[tuple[np.ndarray, float]] = field(default_factory=list)

    def point(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        """Normalized objective and constraint vector (<= 0 holds) at coordinates ``z``."""
        key = tuple(float(v) for v in np.clip(z, 0.0, 1.0))
        if key in self.cache:
            return self.cache[key]
        if len(self.log) >= self.budget:
            raise _Budget
        s = self.task.settings
        design = {d.name: d.to_value(v) for d, v in zip(s.design, key, strict=True)}
        # A design simulated before (an interrupted run of the same problem) is not
        # simulated again: the search is deterministic, so it replays up to there.
        saved = self.task.memo.get(_design_key(design, [d.name for d in s.design]))
        if saved is None:
            saved = self._simulate(design)
        ev = replace(saved.evaluation, start=self.start)
        self.notes.extend(n for n in saved.notes if n not in self.notes)
        n = len(self.task.names)
        if not saved.ran:
            out = (self.nearest(key), np.full(n, PENALTY_CONSTRAINT))
        else:
            margin = [0.0 if k in self.task.unmargined else s.margin for k in self.task.names]
            g = np.array([ev.constraints.get(k, PENALTY_CONSTRAINT) for k in self.task.names])
            out = (ev.objective / self.task.reference, g + np.array(margin))
            self.ran.append((np.array(key), out[0]))
        self.log.append(ev)
        self.cache[key] = out
        return out

    def _simulate(self, design: Mapping[str, float]) -> _Saved:
        """Simulate ``design`` and append it to the journal."""
        variant = _design_variant("design", self.task.base, design)
        run, error, seconds, notes = simulate_design(self.built, variant)
        if run is None:
            ev = Evaluation(-1, self.start, design, math.nan, math.nan, {}, False, error, seconds)
        else:
            objective, values, feasible = measure(run, self.task.settings)
            ev = Evaluation(
                -1, self.start, design, objective, run.total.energy_in, values, feasible, "",
                seconds,
            )  # fmt: skip
        saved = _Saved(ev, run is not None, notes)
        if self.task.journal:
            _append_journal(self.task.journal, self.task.identity, saved)
        return saved

    def nearest(self, z: Sequence[float]) -> float:
        """The normalized objective of the design nearest to ``z`` that ran."""
        if not self.ran:
            return PENALTY_OBJECTIVE
        dist = [float(np.sum((p - np.asarray(z)) ** 2)) for p, _ in self.ran]
        return self.ran[int(np.argmin(dist))][1]


def _local_search(
    task: _Task, start: int, z0: Sequence[float], budget: int
) -> tuple[list[Evaluation], str, list[str]]:
    """One local search from ``z0`` with at most ``budget`` simulations, in this
    process (a worker's or the caller's): its evaluations, scipy's message, notes."""
    from scipy.optimize import Bounds, NonlinearConstraint, minimize

    s = task.settings
    search = _Search(_built(task.case_path, s), task, start, budget)
    d = len(z0)
    cons = NonlinearConstraint(lambda z: search.point(z)[1], -np.inf, 0.0)
    if s.method == "cobyqa":
        options: dict[str, Any] = {
            "maxfev": budget,
            "initial_tr_radius": FIRST_STEP,
            "final_tr_radius": 1e-4,
        }
    else:
        options = {"maxiter": budget, "rhobeg": FIRST_STEP, "tol": 1e-4}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # scipy's notes on infeasible starts
            res = minimize(
                lambda z: search.point(z)[0],
                np.asarray(z0, dtype=float),
                method=s.method.upper(),
                bounds=Bounds(np.zeros(d), np.ones(d)),
                constraints=[cons],
                options=options,
            )
        message = str(res.message)
    except _Budget:
        message = f"stopped after {budget} simulations (its share of max_evals)"
    return search.log, message, search.notes


# -- the search ------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Optimum:
    """The outcome of :func:`optimize`.

    ``best``: the best feasible evaluation (else the least infeasible one; then
    ``feasible`` is False); ``run``: its simulation analysed like a variant (None when
    no design of the search simulated: then ``best.error`` says why);
    ``active``: the constraints and design bounds active at it; ``variants``: the
    case's variants simulated for comparison (name -> run, None if the run failed, see
    ``variant_errors``) with their figures (``variant_figures``); ``evaluations``: every
    simulation of the search, in the order of the starts; ``seconds``: wall time of the
    whole optimization, builds included [s].
    """

    case: Case
    settings: Settings
    base: Variant
    best: Evaluation
    run: VariantRun | None
    active: tuple[str, ...]
    evaluations: tuple[Evaluation, ...]
    starts: tuple[StartReport, ...]
    variants: Mapping[str, VariantRun | None]
    variant_figures: Mapping[str, Evaluation]
    variant_errors: Mapping[str, str]
    build_s: float
    seconds: float
    method: Mapping[str, Any]
    notes: tuple[str, ...] = ()

    @property
    def feasible(self) -> bool:
        return self.best.feasible

    @property
    def design(self) -> Mapping[str, float]:
        return self.best.design

    @property
    def failed(self) -> int:
        """Evaluations whose simulation failed."""
        return sum(bool(e.error) for e in self.evaluations)

    def comparison(self) -> dict[str, dict[str, Any]]:
        """Every named variant against the optimum."""
        s = self.settings
        out = {}
        for name, vrun in self.variants.items():
            v = self.case.variant(name)
            entry: dict[str, Any] = {
                "label": v.label,
                "design": {d.name: v.parameters[d.name] for d in s.design},
                "within_bounds": all(d.lower <= v.parameters[d.name] <= d.upper for d in s.design),
            }
            if vrun is None:
                entry.update(error=self.variant_errors.get(name, ""), energy_in_J=None)
            else:
                ev = self.variant_figures[name]
                change = None
                if ev.objective and math.isfinite(ev.objective):
                    change = 100.0 * (self.best.objective - ev.objective) / abs(ev.objective)
                entry.update(
                    energy_in_J=vrun.total.energy_in,
                    objective=ev.objective,
                    feasible=ev.feasible,
                    violations=len(vrun.violations),
                    optimum_change_pct=change,
                )
            out[name] = entry
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``optimum.json`` (SI units; names carry the unit)."""
        s = self.settings
        run = self.run
        parameters = (
            dict(run.variant.parameters) if run else {**self.base.parameters, **self.design}
        )
        return {
            "backsim_version": __version__,
            "case": str(self.case.path),
            "title": self.case.title,
            **self.case.presentation(),
            "base_variant": self.base.name,
            "objective": {"figure": s.objective.text, "unit": s.objective.unit},
            "objective_value": self.best.objective,
            "design": dict(self.design),
            "design_units": {d.name: d.unit for d in s.design},
            "design_display": {
                d.name: {"value": d.shown(self.design[d.name]), "unit": d.display_unit}
                for d in s.design
            },
            "bounds": {d.name: [d.lower, d.upper] for d in s.design},
            "feasible": self.feasible,
            "energy_in_J": run.total.energy_in if run else None,
            "phases": {name: b.to_dict() for name, b in run.phases.items()} if run else {},
            "violations": [v.to_dict() for v in run.violations] if run else [],
            "error": "" if run else self.best.error,
            "constraints": {
                name: {"value": g, "active": name in self.active}
                for name, g in self.best.constraints.items()
            },
            "extra_constraints": [c.text for c in s.constraints],
            "active_constraints": list(self.active),
            "method": dict(self.method),
            "evaluations": len(self.evaluations),
            "failed_evaluations": self.failed,
            "best_evaluation": self.best.index,
            "starts": [
                {
                    "start": st.index,
                    "design": dict(st.design),
                    "evaluations": st.evaluations,
                    "best_objective": st.best_objective,
                    "message": st.message,
                }
                for st in self.starts
            ],
            "comparison": self.comparison(),
            "variant_summaries": {
                name: r.summary() for name, r in self.variants.items() if r is not None
            },
            "parameters": parameters,
            "summary": run.summary() if run else None,
            "build_s": self.build_s,
            "seconds": self.seconds,
            "notes": list(self.notes),
        }


def _latin_hypercube(n: int, d: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc

    try:
        engine = qmc.LatinHypercube(d, rng=np.random.default_rng(seed))
    except TypeError:  # scipy < 1.15 names the argument seed
        engine = qmc.LatinHypercube(d, seed=np.random.default_rng(seed))
    return np.asarray(engine.random(n), dtype=float)


def _select(log: Sequence[Evaluation]) -> Evaluation:
    """The best feasible evaluation, else the one that breaks its constraints least."""
    feasible = [e for e in log if e.feasible]
    if feasible:
        return min(feasible, key=lambda e: (e.objective, e.index))
    ran = [e for e in log if not e.error]
    if ran:
        return min(ran, key=lambda e: (e.worst, e.index))
    return log[0]


def _active(settings: Settings, best: Evaluation, fixed: frozenset[str]) -> tuple[str, ...]:
    """Constraints within ``active_tol`` of 0 at ``best`` (not those that hold the same
    for every design, ``fixed``) and design bounds within it in normalized coordinates."""
    out = [
        name
        for name, g in best.constraints.items()
        if abs(g) <= settings.active_tol and name not in fixed
    ]
    for d in settings.design:
        z = d.to_coordinate(best.design[d.name])
        unit = "" if d.display_unit in ("", "1") else f" {d.display_unit}"
        if z <= settings.active_tol:
            out.append(f"{d.name} >= {d.shown(d.lower):g}{unit} (lower bound)")
        elif z >= 1.0 - settings.active_tol:
            out.append(f"{d.name} <= {d.shown(d.upper):g}{unit} (upper bound)")
    return tuple(out)


def _method_description(settings: Settings, workers: int) -> dict[str, Any]:
    name = {"cobyqa": "COBYQA", "cobyla": "COBYLA"}[settings.method]
    what = {
        "cobyqa": "derivative-free trust-region SQP with quadratic models (scipy.optimize)",
        "cobyla": "derivative-free, linear approximations of objective and constraints "
        "(scipy.optimize)",
    }[settings.method]
    return {
        "name": name,
        "description": what,
        "derivative_free": True,
        "why_derivative_free": "the simulator exposes no sensitivities of the trajectory "
        "with respect to the parameters",
        "starts": settings.starts,
        "first_step": FIRST_STEP,
        "start_design": "Latin hypercube in normalized coordinates (scipy.stats.qmc)",
        "seed": settings.seed,
        "max_evals": settings.max_evals,
        "coordinates": {d.name: "log" if d.log else "linear" for d in settings.design},
        "constraint_margin": settings.margin,
        "active_tolerance": settings.active_tol,
        "failed_simulation": "infeasible: every normalized constraint "
        f"{PENALTY_CONSTRAINT}, the objective of the nearest design that ran",
        "jit": settings.jit,
        "max_steps": settings.max_steps,
        "time_limit_s": settings.time_limit,
        "workers": workers,
    }


def _prescribed(built: _Built) -> frozenset[str]:
    """Preferred names of the variables the duty cycle prescribes."""
    return frozenset(built.aliases.preferred(s.variable)[0] for s in built.case.duty_cycle)


def _fixed_constraints(
    runs: Sequence[VariantRun], prescribed: frozenset[str], design: Sequence[DesignVariable]
) -> frozenset[str]:
    """Bounds on prescribed variables whose limit no design parameter moves: they hold
    (or not) the same for every design, so the search keeps no margin to them and they
    are never reported active."""
    names = {d.name for d in design}
    out = set()
    for run in runs:
        for b in run.bounds:
            if b.variable in prescribed and (b.parameter is None or b.parameter not in names):
                out.add(_bound_name(b))
    return frozenset(out)


def optimize(
    case: Case,
    settings: Settings,
    *,
    workers: int = 1,
    progress: Callable[[str], None] | None = None,
    journal: str | Path | None = None,
) -> Optimum:
    """Minimize ``settings.objective`` over ``settings.design`` subject to the case's
    limits and ``settings.constraints`` (see the module docstring).

    ``workers``: processes running the local searches (each builds the model once; the
    result does not depend on it); ``progress`` gets a line per finished start.
    ``journal``: a file (JSON lines) that every simulated design is appended to as it
    finishes; designs of the same problem found there (a run that was interrupted or
    killed) are not simulated again, so the same search replays up to where it stopped
    and goes on. Ctrl-C or SIGTERM (:class:`backsim.interrupts.Interrupted`) stop the
    workers at once.
    """
    tic = _time.perf_counter()
    say = progress or (lambda _text: None)
    base = case.variant(settings.variant) if settings.variant else case.baseline
    build_tic = _time.perf_counter()
    built = _built(str(case.path), settings, case)
    build_s = _time.perf_counter() - build_tic
    notes = list(built.notes)

    # The named variants: for the comparison, the constraint names and the reference.
    variants: dict[str, VariantRun | None] = {}
    figures: dict[str, Evaluation] = {}
    errors: dict[str, str] = {}
    for v in case.variants:
        run, error, seconds, more = simulate_design(built, v)
        notes.extend(n for n in more if n not in notes)
        variants[v.name] = run
        if run is None:
            errors[v.name] = error
            continue
        objective, values, feasible = measure(run, settings)
        design = {d.name: v.parameters[d.name] for d in settings.design}
        figures[v.name] = Evaluation(
            -1, -1, design, objective, run.total.energy_in, values, feasible, "", seconds
        )
    ran = [r for r in variants.values() if r is not None]
    if base.name in figures:
        reference = abs(figures[base.name].objective) or 1.0
    else:
        center = {d.name: d.to_value(0.5) for d in settings.design}
        run, error, _, _ = simulate_design(
            built, _design_variant("center", base.parameters, center)
        )
        if run is None:
            raise SimulationError(
                f"neither the variant {base.name!r} nor the center of the design box "
                f"simulates: {errors.get(base.name, '')} / {error}"
            )
        ran.append(run)
        reference = abs(measure(run, settings)[0]) or 1.0
    names = [_bound_name(b) for b in ran[0].bounds if b.variable in ran[0].result]
    names += [c.text for c in settings.constraints]
    fixed = _fixed_constraints(ran, _prescribed(built), settings.design)
    identity = _identity(case, settings, base.parameters)
    memo: dict[tuple[str, ...], _Saved] = {}
    if journal is not None:
        Path(journal).parent.mkdir(parents=True, exist_ok=True)
        memo = _read_journal(Path(journal), identity, [d.name for d in settings.design])
        _end_line(Path(journal))
    task = _Task(
        str(case.path), settings, dict(base.parameters), tuple(names), fixed, reference,
        "" if journal is None else str(Path(journal).resolve()), identity, memo,
    )  # fmt: skip

    d = len(settings.design)
    z_starts = _latin_hypercube(settings.starts, d, settings.seed)
    share, extra = divmod(settings.max_evals, settings.starts)
    budgets = [share + (1 if i < extra else 0) for i in range(settings.starts)]
    jobs = [(i, z, b) for i, (z, b) in enumerate(zip(z_starts, budgets, strict=True)) if b > 0]
    outcomes: dict[int, tuple[list[Evaluation], str, list[str]]] = {}

    def finished(i: int, outcome: tuple[list[Evaluation], str, list[str]]) -> None:
        outcomes[i] = outcome
        ok = [e.objective for e in outcome[0] if e.feasible]
        best_text = f"best {min(ok):.6g} {settings.objective.unit}" if ok else "none feasible"
        say(
            f"start {i + 1}/{settings.starts}: {len(outcome[0])} simulations, {best_text} "
            f"({len(outcomes)}/{len(jobs)} done, {_time.perf_counter() - tic:.0f} s)"
        )

    if workers <= 1 or len(jobs) <= 1:
        for i, z, b in jobs:
            finished(i, _local_search(task, i, tuple(z), b))
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        pool = ProcessPoolExecutor(
            max_workers=min(workers, len(jobs)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(str(case.path), settings, os.getpid()),
        )
        try:
            with interrupts.starting_workers():  # the pool starts its workers as tasks come
                futures = {pool.submit(_local_search, task, i, tuple(z), b): i for i, z, b in jobs}
            for f in as_completed(futures):
                finished(futures[f], f.result())
        except BaseException:
            # Ctrl-C, SIGTERM, a failed search: the other searches are not waited for
            # (what they simulated is in the journal).
            interrupts.stop_pool(pool)
            raise
        pool.shutdown()

    log: list[Evaluation] = []
    reports = []
    for i, z, _ in jobs:
        evs, message, more = outcomes[i]
        notes.extend(n for n in more if n not in notes)
        evs = [replace(e, index=len(log) + k) for k, e in enumerate(evs)]
        log += evs
        ok = [e.objective for e in evs if e.feasible]
        reports.append(
            StartReport(
                i,
                tuple(float(v) for v in z),
                {s.name: s.to_value(v) for s, v in zip(settings.design, z, strict=True)},
                len(evs),
                min(ok) if ok else math.nan,
                message,
            )
        )
    if not log:
        raise SimulationError("the optimization made no simulation (max_evals is 0)")
    best = _select(log)
    run = None
    if not best.error:  # else no design simulated: the files say so, exit code 1
        run, error, _, _ = simulate_design(
            built, _design_variant("optimum", base.parameters, best.design)
        )
        if run is None:  # the runs are deterministic: only past a time limit
            raise SimulationError(f"the optimum does not simulate again: {error}")
        run = replace(run, variant=replace(run.variant, label="optimum"))
    else:
        notes.append(f"none of the {len(log)} designs simulated; the first failure: {best.error}")
    return Optimum(
        case=case,
        settings=settings,
        base=base,
        best=best,
        run=run,
        active=_active(settings, best, fixed) if run is not None else (),
        evaluations=tuple(log),
        starts=tuple(reports),
        variants=MappingProxyType(variants),
        variant_figures=MappingProxyType(figures),
        variant_errors=MappingProxyType(errors),
        build_s=build_s,
        seconds=_time.perf_counter() - tic,
        method=MappingProxyType(_method_description(settings, workers)),
        notes=tuple(notes),
    )


def _init_worker(case_path: str, settings: Settings, parent: int) -> None:
    """Initializer of a worker process: end with the ``parent`` process (pid), however
    that ends; build the simulator once, right away. Ctrl-C (which a terminal sends to
    every process of the command) is the parent's to handle: it stops the pool."""
    interrupts.become_worker(parent)
    _built(case_path, settings)


# -- command line ----------------------------------------------------------------------


def register(subparsers: Any) -> None:
    """Add the ``optimize`` command to the ``backsim`` command line."""
    p = subparsers.add_parser(
        "optimize",
        help="find the design that draws the least energy while every limit holds",
        description="Minimize a figure of the duty cycle (default: the energy drawn) over "
        "design parameters within bounds, subject to every limit of the case over the "
        "whole cycle and to extra constraints. Derivative-free (scipy COBYQA by default, "
        "or COBYLA) on normalized coordinates, from several Latin-hypercube starts with a "
        "fixed seed; the model is built once (jit). Writes DIR/optimum.json, "
        "DIR/evaluations.csv, the time series of the optimum and of every variant "
        "(DIR/NAME/timeseries.parquet) and, with --pareto, DIR/pareto.json and "
        "DIR/pareto.png. The design may also come from a [study.optimize] table of the "
        "case file; options given here replace its entries. Exit code 1 if no feasible "
        "design was found (the files are written all the same). Every simulated design "
        "is appended to DIR/evaluations.jsonl as soon as it is done; Ctrl-C or SIGTERM "
        "stops the optimization at once (exit code 130 or 143) and keeps that file, and "
        "the same command run again into DIR reuses the designs found there (none is "
        "simulated twice): the search replays to where it stopped and goes on.",
    )
    p.add_argument("case", type=Path, metavar="CASE", help="the case file (TOML)")
    p.add_argument(
        "--design",
        action="append",
        default=[],
        metavar="NAME=LOW:HIGH",
        help="a design parameter and its bounds, repeatable; values in the model's unit "
        "or with a unit: A_p=3cm^2:10cm^2, p_S=100bar:300bar",
    )
    p.add_argument(
        "--objective",
        metavar="FIGURE",
        help="the figure to minimize (default: energy_in): " + _FIGURE_HELP,
    )
    p.add_argument(
        "--constraint",
        action="append",
        default=[],
        metavar="'FIGURE <= VALUE'",
        help="an extra constraint, repeatable: 'max(p_A) <= 180 bar', "
        "'max(abs(x_V)) <= 0.9', 'energy_in(return) <= 1.2 kJ'",
    )
    p.add_argument("--variant", help="the variant giving the other parameters (default: baseline)")
    p.add_argument("--starts", type=int, metavar="N", help="Latin-hypercube starts (default 6)")
    p.add_argument(
        "--max-evals",
        type=int,
        metavar="N",
        help="simulations in all, shared equally by the starts (default 300)",
    )
    p.add_argument("--seed", type=int, metavar="N", help="seed of the starts (default 0)")
    p.add_argument("--method", choices=METHODS, help="local method (default cobyqa)")
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="processes for the starts (default: all cores; the result does not depend on it)",
    )
    p.add_argument(
        "--time-limit",
        type=float,
        metavar="S",
        help="last-resort guard: a simulation running longer than S seconds of wall-clock "
        "time counts as failed (default 0: none; with a limit the result can depend on the "
        "machine's load; the step limit already stops hopeless designs deterministically)",
    )
    p.add_argument("--no-jit", action="store_true", help="do not compile the model with gcc")
    p.add_argument(
        "--pareto",
        metavar="NAME[:max]",
        help="also compute the Pareto front of the objective against design parameter NAME "
        "over the feasible evaluations (NAME minimized, NAME:max maximized)",
    )
    from backsim.cli import add_out_option

    add_out_option(p)
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(command=_command)


def settings_from_args(case: Case, args: argparse.Namespace) -> Settings:
    """The settings of ``backsim optimize``: [study.optimize] of the case, entries
    replaced by the command-line options."""
    r = _reader(case)
    for key, value, low in (
        ("--starts", args.starts, 1),
        ("--max-evals", args.max_evals, 1),
        ("--seed", args.seed, 0),
        ("--workers", args.workers, 1),
    ):
        if value is not None and value < low:
            raise r.error(key, f"got {value}", f"an integer >= {low}")
    if args.time_limit is not None and not args.time_limit >= 0:
        raise r.error("--time-limit", f"got {args.time_limit}", "seconds >= 0 (0: no limit)")
    overrides: dict[str, Any] = {
        "design": tuple(parse_design_option(case, t) for t in args.design) or None,
        "objective": parse_figure(case, args.objective) if args.objective else None,
        "constraints": tuple(parse_constraint(case, t) for t in args.constraint) or None,
        "variant": case.variant(args.variant).name if args.variant else None,
        "starts": args.starts,
        "max_evals": args.max_evals,
        "seed": args.seed,
        "method": args.method,
        "time_limit": args.time_limit,
    }
    if args.no_jit:
        overrides["jit"] = False
    settings = settings_from_case(case, **overrides)
    names = [d.name for d in settings.design]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise r.error("--design", f"{', '.join(twice)} given twice", "each parameter once")
    return settings


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _pareto_option(case: Case, settings: Settings, text: str) -> tuple[str, bool]:
    name, _, goal = text.partition(":")
    names = [d.name for d in settings.design]
    if name not in names or goal not in ("", "min", "max"):
        raise _reader(case).error(
            "--pareto",
            f"got {text!r}",
            f"NAME or NAME:max with NAME one of the design parameters ({', '.join(names)})",
        )
    return name, goal == "max"


def _command(args: argparse.Namespace) -> int:
    with OutputFolder(args.out, marker=OPTIMUM) as folder:
        return _optimize_into(folder, args)


def _optimize_into(folder: OutputFolder, args: argparse.Namespace) -> int:
    case = load_case(args.case)
    settings = settings_from_args(case, args)
    pareto = _pareto_option(case, settings, args.pareto) if args.pareto else None

    def progress(text: str) -> None:
        if not args.quiet:
            print(f"backsim: {text}", file=sys.stderr, flush=True)

    workers = args.workers if args.workers is not None else _cores()
    journal = folder.final(JOURNAL)  # written as the search goes, not staged
    try:
        opt = optimize(case, settings, workers=workers, progress=progress, journal=journal)
    except KeyboardInterrupt as err:  # Ctrl-C, SIGTERM: say what is kept
        raise interrupts.as_interrupted(err, _kept(case, settings, journal)) from None
    for text in opt.notes:
        print(f"backsim: note: {text}", file=sys.stderr)
    out = sys.stdout
    print_optimum(opt, out)
    written = write_outputs(opt, folder, pareto=pareto)
    folder.commit()
    print(f"\nwrote {len(written)} files to {args.out}:", file=out)
    for path in written:
        print(f"  {path}", file=out)
    if not opt.feasible:
        print("backsim: no feasible design was found", file=sys.stderr)
        return 1
    return 0


def _num(value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    if value == 0.0:
        return "0"
    if 1e-3 <= abs(value) < 1e6:
        return f"{value:.5g}"
    return f"{value:.4e}"


def _table(rows: Sequence[Sequence[str]], align: str) -> str:
    """Aligned columns; the first row is the header, followed by a rule."""
    n = max(len(r) for r in rows)
    widths = [max(len(r[i]) if i < len(r) else 0 for r in rows) for i in range(n)]
    lines = []
    for k, r in enumerate(rows):
        cells = []
        for i in range(n):
            cell = r[i] if i < len(r) else ""
            right = (align[i] if i < len(align) else "l") == "r"
            cells.append(cell.rjust(widths[i]) if right else cell.ljust(widths[i]))
        lines.append("  ".join(cells).rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def print_optimum(opt: Optimum, out: Any) -> None:
    """The optimum as text: the search, the design against every variant, figures,
    violations and active constraints."""
    s, case, m = opt.settings, opt.case, opt.method
    print(f"{case.title}  ({case.path})", file=out)
    names = ", ".join(d.name for d in s.design)
    print(
        f"minimize {s.objective.text} [{s.objective.unit}] over {names}"
        f" (other parameters: variant {opt.base.name}), subject to the case's limits"
        + (f" and {len(s.constraints)} extra constraint(s)" if s.constraints else ""),
        file=out,
    )
    print(
        f"method: {m['name']} ({m['description']}), {s.starts} Latin-hypercube starts "
        f"(seed {s.seed}), normalized coordinates"
        + (
            f" (log for {', '.join(d.name for d in s.design if d.log)})"
            if any(d.log for d in s.design)
            else ""
        ),
        file=out,
    )
    print(
        f"evaluations: {len(opt.evaluations)} simulations ({opt.failed} failed), "
        f"best at evaluation {opt.best.index}; {opt.seconds:.1f} s in all "
        f"(model built in {opt.build_s:.2f} s)",
        file=out,
    )
    names = list(opt.variants)
    header = ["", "lower", "optimum", "upper", *names]
    rows = [header]
    for d in s.design:
        unit = "" if d.display_unit in ("", "1") else f" [{d.display_unit}]"
        values = [_num(d.shown(case.variant(n).parameters[d.name])) for n in names]
        rows.append(
            [
                f"{d.name}{unit}",
                _num(d.shown(d.lower)),
                _num(d.shown(opt.design[d.name])),
                _num(d.shown(d.upper)),
                *values,
            ]
        )
    comp = opt.comparison()
    unit = case.unit(case.report.energy_in)
    rows.append(
        [
            f"energy in [{unit}]",
            "",
            f"{opt.run.total.energy_in:.1f}" if opt.run else "-",
            "",
            *(
                "-" if comp[n]["energy_in_J"] is None else f"{comp[n]['energy_in_J']:.1f}"
                for n in names
            ),
        ]
    )
    if s.objective.kind != "energy_in" or s.objective.phase:
        rows.append(
            [
                f"{s.objective.text} [{s.objective.unit}]",
                "",
                _num(opt.best.objective),
                "",
                *(_num(comp[n].get("objective")) for n in names),
            ]
        )
    rows.append(
        [
            "violations",
            "",
            str(len(opt.run.violations)) if opt.run else "-",
            "",
            *("-" if comp[n]["energy_in_J"] is None else str(comp[n]["violations"]) for n in names),
        ]
    )
    if s.constraints:
        rows.append(
            [
                "feasible (limits and extra constraints)",
                "",
                _yes(opt.feasible),
                "",
                *(
                    "-" if comp[n]["energy_in_J"] is None else _yes(comp[n]["feasible"])
                    for n in names
                ),
            ]
        )
    rows.append(
        [
            "optimum vs variant [%]",
            "",
            "",
            "",
            *(_pct(comp[n].get("optimum_change_pct")) for n in names),
        ]
    )
    print("\n" + _table(rows, "lrrr" + "r" * len(names)), file=out)
    status = "feasible: every limit holds" if opt.feasible else "NOT feasible"
    if opt.run is None:
        status = "none: no design within the bounds simulates"
    print(f"\noptimum: {status}", file=out)
    if opt.run is not None and opt.run.violations:
        for v in opt.run.violations:
            print(
                f"  violation: {v.bound.describe()} from {v.t_start:.4f} s to {v.t_end:.4f} s, "
                f"extreme {_num(v.extreme)} {v.bound.unit}",
                file=out,
            )
    print(
        f"active constraints (within {s.active_tol:g}, normalized): "
        + (", ".join(opt.active) if opt.active else "none"),
        file=out,
    )


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def _pct(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:+.1f}"


def write_outputs(
    opt: Optimum, folder: OutputFolder, *, pareto: tuple[str, bool] | None = None
) -> list[Path]:
    """Write ``optimum.json``, ``evaluations.csv``, the time series of the optimum and
    of the variants (``NAME/timeseries.parquet`` and ``.csv``) and, with ``pareto``
    (design parameter, maximize it?), ``pareto.json`` and ``pareto.png``."""
    import pandas as pd

    written: list[Path] = []
    runs = [r for r in (opt.run, *opt.variants.values()) if r is not None]
    for run in runs:
        written.append(write_parquet(run, folder, f"{run.name}/timeseries.parquet"))
        written.append(write_csv(run.result, folder, f"{run.name}/timeseries.csv"))
    frame = pd.DataFrame([e.row() for e in opt.evaluations])
    written.append(
        folder.write(
            "evaluations.csv",
            lambda tmp: frame.to_csv(tmp, index=False, float_format="%.10g"),
        )
    )
    data = opt.to_dict()
    if pareto is not None:
        from backsim.studies.pareto import pareto_figure, pareto_front

        name, maximize = pareto
        d = next(v for v in opt.settings.design if v.name == name)
        obj = opt.settings.objective
        table = pd.DataFrame(
            {name: frame[name], obj.text: frame["objective"], "feasible": frame["feasible"]}
        )
        front = pareto_front(
            table,
            name,
            obj.text,
            maximize=(maximize, False),
            units={name: d.unit, obj.text: obj.unit},
            source="evaluations of backsim optimize (feasible ones)",
        )
        written.append(write_json(front.to_dict(), folder, "pareto.json"))
        fig = pareto_figure(
            front,
            x_scale=d.shown(1.0) if d.display_unit != d.unit else 1.0,
            x_unit=d.display_unit,
            title=f"{opt.case.title}: {obj.text} against {name}",
        )
        written.append(write_png(fig, folder, "pareto.png"))
        data["pareto"] = {"file": "pareto.json", "x": name, "front": len(front.front)}
    written.append(write_json(data, folder, OPTIMUM))
    return written
