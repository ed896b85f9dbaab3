"""Run a case: build the inverse model once, simulate every variant, sum up.

For each variant :func:`evaluate` reports

- energies [J] over the whole interval and per phase: the difference of the cumulated
  energy variables at the phase bounds (linearly interpolated on the output grid) for the
  energy drawn, the mechanical work delivered and each kind of loss, with the efficiency
  ``energy_mech / energy_in`` and what the listed losses leave unaccounted;
- peaks: maximum and minimum (with their times) of the states and freed inputs;
- violations of the case's limits and of the min/max the model declares
  (:mod:`backsim.studies.limits`);
- the build time (shared by all variants) and the simulation time of each run.

:meth:`Study.summary` gives all of it as plain data for ``summary.json``.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import casadi as ca
import numpy as np

from backsim import __version__
from backsim.interrupts import Interrupted
from backsim.library.signals import Constant, Expression
from backsim.model.model import Model
from backsim.simulate import Result, SimulationError, Simulator, build
from backsim.studies.case import Case, Variant
from backsim.studies.limits import Aliases, Bound, Violation, find_violations, resolve_bounds

__all__ = [
    "EnergyBalance",
    "FrictionCurve",
    "Peak",
    "Study",
    "VariantRun",
    "build_simulator",
    "evaluate",
    "friction_curve",
]


@dataclass(frozen=True)
class EnergyBalance:
    """Energies [J] over ``[start, end]`` [s]: drawn (``energy_in``), delivered
    (``energy_mech``, None if the case names no such variable) and lost by kind."""

    start: float
    end: float
    energy_in: float
    energy_mech: float | None
    losses: Mapping[str, float]

    @property
    def losses_total(self) -> float:
        return float(sum(self.losses.values()))

    @property
    def unaccounted(self) -> float:
        """``energy_in - energy_mech - losses_total`` [J]: what the listed kinds miss."""
        return self.energy_in - (self.energy_mech or 0.0) - self.losses_total

    @property
    def efficiency(self) -> float | None:
        """``energy_mech / energy_in`` [-], None where undefined."""
        if self.energy_mech is None or not self.energy_in > 0.0:
            return None
        return self.energy_mech / self.energy_in

    def to_dict(self) -> dict[str, object]:
        return {
            "start_s": self.start,
            "end_s": self.end,
            "energy_in_J": self.energy_in,
            "energy_mech_J": self.energy_mech,
            "losses_J": dict(self.losses),
            "losses_total_J": self.losses_total,
            "unaccounted_J": self.unaccounted,
            "efficiency": self.efficiency,
        }


@dataclass(frozen=True)
class Peak:
    """Extremes of ``variable`` [``unit``] and the times [s] they are reached."""

    variable: str
    unit: str
    max: float
    t_max: float
    min: float
    t_min: float

    def to_dict(self) -> dict[str, object]:
        return {
            "unit": self.unit,
            "max": self.max,
            "t_max_s": self.t_max,
            "min": self.min,
            "t_min_s": self.t_min,
        }


@dataclass(frozen=True, eq=False)
class VariantRun:
    """One variant's backward simulation and what it shows (``bounds``: the limits it
    was checked against, resolved for its parameters)."""

    variant: Variant
    result: Result
    total: EnergyBalance
    phases: Mapping[str, EnergyBalance]
    peaks: tuple[Peak, ...]
    violations: tuple[Violation, ...]
    build_s: float
    bounds: tuple[Bound, ...] = ()

    @property
    def name(self) -> str:
        return self.variant.name

    @property
    def simulate_s(self) -> float:
        return self.result.simulate_s

    def summary(self) -> dict[str, object]:
        """Plain data for ``summary.json`` (SI units, names carry the unit)."""
        data: dict[str, object] = {
            "label": self.variant.label,
            "parameters": dict(self.variant.parameters),
            "overrides": list(self.variant.overrides),
        }
        total = self.total.to_dict()
        del total["start_s"], total["end_s"]
        data.update(total)
        data["phases"] = {name: b.to_dict() for name, b in self.phases.items()}
        data["peaks"] = {p.variable: p.to_dict() for p in self.peaks}
        data["violations"] = [v.to_dict() for v in self.violations]
        data["events"] = len(self.result.events)
        data["build_s"] = self.build_s
        data["simulate_s"] = self.simulate_s
        return data


@dataclass(frozen=True, eq=False)
class Study:
    """A case evaluated for some of its variants (one build, one run per variant)."""

    case: Case
    runs: tuple[VariantRun, ...]
    build_s: float
    structure: Mapping[str, object]
    aliases: Aliases

    def run(self, name: str) -> VariantRun:
        for r in self.runs:
            if r.name == name:
                return r
        raise KeyError(f"no run of variant {name!r}; runs: {', '.join(r.name for r in self.runs)}")

    @property
    def baseline(self) -> VariantRun:
        """The run of the case's baseline variant, else the first run."""
        for r in self.runs:
            if r.name == self.case.report.baseline:
                return r
        return self.runs[0]

    def reduction(self, name: str) -> float:
        """Reduction of the energy drawn by variant ``name`` against the baseline [%]."""
        base = self.baseline.total.energy_in
        return 100.0 * (base - self.run(name).total.energy_in) / base

    def summary(self) -> dict[str, object]:
        """Everything for ``summary.json``."""
        c = self.case
        base = self.baseline
        return {
            "backsim_version": __version__,
            "case": str(c.path),
            "title": c.title,
            "model": {"name": c.model.name, "target": c.model.target, "free": list(c.free)},
            "phases": {
                p.name: {"start_s": p.start, "end_s": p.end, "label": p.label} for p in c.phases
            },
            **c.presentation(),
            "build_s": self.build_s,
            "states": list(self.structure.get("states", [])),
            "variants": {r.name: r.summary() for r in self.runs},
            "comparison": {
                "baseline": base.name,
                "energy_in_J": {r.name: r.total.energy_in for r in self.runs},
                "reduction_pct": {r.name: self.reduction(r.name) for r in self.runs},
                "violations": {r.name: len(r.violations) for r in self.runs},
            },
        }


def build_simulator(case: Case, model: Model | None = None, **options: object) -> Simulator:
    """Compile ``model`` (default: the case's inverse model) with the case's settings;
    ``options`` are passed on to :func:`backsim.build` (``jit=True``, for instance)."""
    s = case.simulation
    settings: dict[str, object] = {
        "t_start": s.t_start,
        "init": s.init,
        "output_step": s.output_step,
        "rtol": s.rtol,
        "atol": s.atol,
    }
    if model is None:
        # The case's limits and peaks are watched by the integrator: crossings and
        # extremes are located between output points, whatever the output step.
        settings["limits"] = {lim.variable: (lim.lower, lim.upper) for lim in case.limits}
        settings["watch"] = tuple(case.report.peaks)
    settings.update(options)
    return build(
        case.build_model() if model is None else model,
        s.t_end,
        **settings,  # type: ignore[arg-type]
    )


def evaluate(case: Case, variants: Sequence[str] | None = None) -> Study:
    """Build the case's inverse model once and run it for each of ``variants`` (names;
    default: all, in the order of the case file)."""
    chosen = case.variants if variants is None else tuple(case.variant(n) for n in variants)
    sim = build_simulator(case)
    build_s = float(sim.build_s)
    structure = sim.compilation.report()
    aliases = Aliases.of_flat(sim.compiled.sorted.model.flat)
    runs = []
    for variant in chosen:
        try:
            result = sim.run(dict(variant.parameters))
        except SimulationError as err:
            failed = SimulationError(
                f"variant {variant.name!r} ({variant.label}): {err}",
                time=err.time,
                partial=err.partial,
            )
            failed.variant = variant.name  # type: ignore[attr-defined]
            raise failed from err
        except Interrupted as err:  # its partial results are this variant's
            err.variant = variant.name
            err.finished = tuple(runs)  # the variants done before: kept by the caller
            raise
        runs.append(analyse(case, variant, result, build_s, aliases))
    return Study(case, tuple(runs), build_s, MappingProxyType(structure), aliases)


def analyse(
    case: Case,
    variant: Variant,
    result: Result,
    build_s: float = 0.0,
    aliases: Aliases | None = None,
) -> VariantRun:
    """Energies, peaks and violations of one simulated variant. Names that stand for
    the same quantity (``aliases``) are reported once, under the preferred name."""
    names = aliases or Aliases({})
    s = case.simulation
    t0, t1 = float(result.time[0]), float(result.time[-1])
    total = _balance(case, result, max(s.t_start, t0), min(s.t_end, t1))
    phases = {p.name: _balance(case, result, p.start, p.end) for p in case.phases}
    shown = dict.fromkeys(names.preferred(n)[0] for n in case.report.peaks)
    peaks = tuple(_peak(result, n, case.unit(n)) for n in shown if n in result)
    bounds = resolve_bounds(case.limits, case.model.variables, result.parameters, names)
    violations: list[Violation] = []
    for b in bounds:
        if b.variable in result:
            # The output points and every located crossing and extreme.
            t, y = result.dense(b.variable)
            violations += find_violations(t, y, b, case.phases)
    violations.sort(key=lambda v: (v.t_start, v.variable, v.bound.side))
    return VariantRun(
        variant=variant,
        result=result,
        total=total,
        phases=MappingProxyType(phases),
        peaks=peaks,
        violations=tuple(violations),
        build_s=build_s,
        bounds=bounds,
    )


def _delta(result: Result, name: str, start: float, end: float) -> float:
    t, y = result.time, result[name]
    return float(np.interp(end, t, y) - np.interp(start, t, y))


def _balance(case: Case, result: Result, start: float, end: float) -> EnergyBalance:
    r = case.report
    return EnergyBalance(
        start=start,
        end=end,
        energy_in=_delta(result, r.energy_in, start, end),
        energy_mech=None if r.energy_mech is None else _delta(result, r.energy_mech, start, end),
        losses=MappingProxyType(
            {kind: _delta(result, var, start, end) for kind, var in r.losses.items()}
        ),
    )


def _peak(result: Result, name: str, unit: str) -> Peak:
    """Extremes located between output points where the integrator watched ``name``."""
    e = result.extreme(name)
    return Peak(name, unit, e.max, e.t_max, e.min, e.t_min)


# -- friction curve --------------------------------------------------------------------


@dataclass(frozen=True)
class FrictionCurve:
    """Friction force [``force_unit``] over velocity [``velocity_unit``], as computed by
    the model's own equations in a backward simulation with a prescribed velocity sweep."""

    velocity: np.ndarray
    force: np.ndarray
    velocity_name: str
    force_name: str
    velocity_unit: str
    force_unit: str
    variant: str
    simulate_s: float


#: Shape of the sweep: v(t) = -v_max*sinh(a*(2t/T - 1))/sinh(a), slow near v = 0.
_SWEEP_SHAPE = 4.0


def friction_curve(case: Case, variant: str | None = None) -> FrictionCurve:
    """Sweep the case's friction velocity from ``+v_max`` to ``-v_max`` and record the
    friction force: a backward simulation of the case's model in which the velocity is
    prescribed instead of the duty cycle's outputs, and every prescribed input (a load)
    is held at its initial value. Raises ValueError if the case has no
    ``[figures.friction]`` entry; SimulationError/BuildError if the sweep fails."""
    sweep = case.figures.friction
    if sweep is None:
        raise ValueError(f"{case.path}: no [figures] friction entry")
    v = case.baseline if variant is None else case.variant(variant)
    t_start = case.simulation.t_start
    model = Model(case.model.factory())
    for sig in case.duty_cycle:
        is_input = case.model.variables[sig.variable].causality == "input"
        if is_input and sig.variable != sweep.velocity:
            held = float(sig.signal().evaluate(np.array([t_start]))[0])
            model = model.prescribe(sig.variable, Constant(held))
    v_max, T, a = sweep.v_max, sweep.duration, _SWEEP_SHAPE

    def velocity(t: ca.SX) -> ca.SX:
        return -v_max * ca.sinh(a * (2.0 * (t - t_start) / T - 1.0)) / math.sinh(a)

    model = model.prescribe(
        sweep.velocity, Expression(velocity, f"a velocity sweep over +-{v_max:g}")
    )
    s = case.simulation
    tic = _time.perf_counter()
    sim = build(
        model,
        t_start + T,
        t_start=t_start,
        init=s.init,
        n_points=sweep.points,
        rtol=s.rtol,
        atol=s.atol,
    )
    result = sim.run(dict(v.parameters))
    return FrictionCurve(
        velocity=np.asarray(result[sweep.velocity]),
        force=np.asarray(result[sweep.force]),
        velocity_name=sweep.velocity,
        force_name=sweep.force,
        velocity_unit=case.unit(sweep.velocity),
        force_unit=case.unit(sweep.force),
        variant=v.name,
        simulate_s=_time.perf_counter() - tic,
    )
