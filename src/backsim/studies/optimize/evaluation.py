"""One simulated design: the model built once per process, the simulation, and what
the search reads from it (the objective, the normalized constraints, feasibility).

The constraints are every limit of the case (``[limits]`` and the model's declared
min/max) over the whole cycle, one per bound, its value the worst excess over the
output grid and the extremes located between its points, divided by the variable's
scale (the largest magnitude among its bounds): ``max(x_V) <= 1`` becomes
``max(x_V) - 1 <= 0`` and ``p_A <= p_S`` becomes ``(max(p_A) - p_S)/p_S <= 0`` (bounds
that name a parameter follow it); then the extra constraints of the settings.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from backsim.formatting import with_unit
from backsim.simulate import SimulationError, Simulator
from backsim.simulate.limits import TOLERANCE, Bound
from backsim.studies.case import Case, Variant, load_case
from backsim.studies.evaluate import VariantRun, analyse, build_simulator
from backsim.studies.optimize.settings import Settings
from backsim.studies.simulators import BuiltSimulator, cached_simulator, caught_notes

__all__ = [
    "RUN_ERRORS",
    "Evaluation",
    "bound_name",
    "built_model",
    "design_variant",
    "evaluation_of",
    "measure",
    "simulate_design",
]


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


def bound_name(b: Bound) -> str:
    """The constraint's name of a limit's bound: ``x_V <= 1``, ``p_A <= p_S``."""
    op = ">=" if b.side == "lower" else "<="
    if b.parameter:
        return f"{b.variable} {op} {b.parameter}"
    return f"{b.variable} {op} {with_unit(f'{b.limit:g}', b.unit)}"


def _scales(bounds: Sequence[Bound]) -> dict[str, float]:
    """Per variable: the largest magnitude among its bounds (1 if all are 0)."""
    out: dict[str, float] = {}
    for b in bounds:
        out[b.variable] = max(out.get(b.variable, 0.0), abs(b.limit))
    return {k: (v if v > 0.0 else 1.0) for k, v in out.items()}


def measure(run: VariantRun, settings: Settings) -> tuple[float, dict[str, float], bool]:
    """The objective [its unit], the normalized constraints (name -> value, <= 0 holds)
    and the feasibility of a simulated design. A bound holds within the tolerance of
    :func:`backsim.simulate.limits.find_violations`, so that a feasible design is one
    with no violation in its summary."""
    scales = _scales(run.bounds)
    values: dict[str, float] = {}
    feasible = True
    for b in run.bounds:
        if b.variable not in run.result:
            continue
        e = run.result.extreme(b.variable)  # located between output points
        worst = float(e.max - b.limit) if b.side == "upper" else float(b.limit - e.min)
        values[bound_name(b)] = worst / scales[b.variable]
        feasible = feasible and worst <= TOLERANCE * max(1.0, abs(b.limit))
    for c in settings.constraints:
        g = c.excess(run)
        values[c.text] = g
        feasible = feasible and g <= 0.0
    objective = settings.objective.value(run)
    return objective, values, feasible and math.isfinite(objective)


def evaluation_of(
    run: VariantRun, settings: Settings, design: Mapping[str, float], start: int, seconds: float
) -> Evaluation:
    """The evaluation of a design that simulated (``run``), not yet numbered."""
    objective, values, feasible = measure(run, settings)
    return Evaluation(
        -1, start, dict(design), objective, run.total.energy_in, values, feasible, "", seconds
    )


#: Errors of a run that make a design infeasible (RuntimeError: a CasADi/SUNDIALS
#: failure that the simulator did not translate).
RUN_ERRORS = (SimulationError, ArithmeticError, ValueError, RuntimeError)


def _texts(caught: Sequence[warnings.WarningMessage]) -> tuple[str, ...]:
    """The warnings' messages on one line each, each once (as the journal keeps them)."""
    return tuple(text for _, text in caught_notes(caught))


def built_model(case_path: str, settings: Settings, case: Case | None = None) -> BuiltSimulator:
    """The simulator of the case at ``case_path`` (read unless ``case`` is given) for
    ``settings`` (jit, step limit, time limit) in this process, built on first use
    (:func:`backsim.studies.simulators.cached_simulator`); it watches the variables of
    the report's peaks, the objective and the constraints."""

    def make() -> tuple[Case, Simulator]:
        c = case if case is not None else load_case(case_path)
        watched = [k.figure.variable for k in settings.constraints if k.figure.variable]
        watched += [settings.objective.variable] if settings.objective.variable else []
        sim = build_simulator(
            c,
            watch=tuple(dict.fromkeys([*c.report.peaks, *watched])),
            jit=settings.jit,
            max_num_steps=settings.max_steps,
            max_wall_s=settings.time_limit_s,
        )
        return c, sim

    key = ("optimize", str(case_path), settings.jit, settings.max_steps, settings.time_limit_s)
    return cached_simulator(key, make)


def design_variant(name: str, base: Mapping[str, float], design: Mapping[str, float]) -> Variant:
    """A variant called ``name``: the parameters ``base`` [SI] with ``design`` in place."""
    params = dict(base)
    params.update(design)
    return Variant(name, name, MappingProxyType(params), tuple(design))


def simulate_design(
    built: BuiltSimulator, variant: Variant
) -> tuple[VariantRun | None, str, float, tuple[str, ...]]:
    """Simulate and analyse ``variant``: (run or None, the error message if it failed,
    wall time [s], the warnings' texts). A failed simulation is not an error here: the
    design is infeasible, its message is kept."""
    tic = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            # The simulator keeps the solvers' messages in result.stats, off the terminal.
            result = built.sim.run(dict(variant.parameters))
        except RUN_ERRORS as err:
            kind = "" if isinstance(err, SimulationError) else f"{type(err).__name__}: "
            return None, kind + " ".join(str(err).split()), time.perf_counter() - tic, ()
    run = analyse(built.case, variant, result, built.build_s, built.aliases)
    return run, "", time.perf_counter() - tic, _texts(caught)
