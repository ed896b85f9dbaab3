"""Run a case: build the inverse model once, simulate every variant, sum up.

For each variant :func:`evaluate` reports

- energies [J] over the whole interval and per phase: the difference of the cumulated
  energy variables at the phase bounds (linearly interpolated on the output grid) for the
  energy drawn, the mechanical work delivered and each kind of loss, with the efficiency
  ``energy_mech / energy_in`` and what the listed losses leave unaccounted (the case's
  ``[report]`` names the variables; the balance is :mod:`backsim.simulate.energy`'s,
  the same as ``Result.summary`` of the Python API);
- energy regenerated [J] (sent back to the supply) where the case's ``[report]`` names it;
- peaks: maximum and minimum (with their times) of the states and freed inputs, located
  between output points; the power drawn (``report.power_in``) is watched as well;
- violations of the case's limits and of the min/max the model declares, as the
  simulator resolved them for the run (``result.bounds``, :mod:`backsim.simulate.limits`;
  :mod:`backsim.studies.limits` names the case's source);
- the build time (shared by all variants) and the simulation time of each run.

:meth:`CompareOutcome.summary` gives all of it as plain data for ``summary.json``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

from backsim import __version__
from backsim.compiler.errors import BuildError
from backsim.interrupts import Interrupted
from backsim.library.energy import EnergyFlows
from backsim.model.model import Model
from backsim.simulate import Result, SimulationError, Simulator, UnknownNameError, build
from backsim.simulate.energy import EnergyBalance, energy_summary
from backsim.simulate.limits import Aliases, Bound, Violation, violations
from backsim.studies.case import Case, Variant
from backsim.studies.limits import case_bounds

__all__ = [
    "CompareOutcome",
    "EnergyBalance",
    "Peak",
    "VariantRun",
    "analyse",
    "balance_data",
    "build_simulator",
    "evaluate",
    "watched",
]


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
        total = balance_data(self.total)
        del total["start_s"], total["end_s"]
        data.update(total)
        data["phases"] = {name: balance_data(b) for name, b in self.phases.items()}
        data["peaks"] = {p.variable: p.to_dict() for p in self.peaks}
        data["violations"] = [v.to_dict() for v in self.violations]
        data["events"] = len(self.result.events)
        data["build_s"] = self.build_s
        data["simulate_s"] = self.simulate_s
        return data


@dataclass(frozen=True, eq=False)
class CompareOutcome:
    """A case evaluated for some of its variants (one build, one run per variant);
    ``compiled_code``: whether the runs ran in compiled C code (else the interpreter;
    the two agree within the tolerances, not to the last digit)."""

    case: Case
    runs: tuple[VariantRun, ...]
    build_s: float
    structure: Mapping[str, object]
    aliases: Aliases
    compiled_code: bool = False

    def run(self, name: str) -> VariantRun:
        for r in self.runs:
            if r.name == name:
                return r
        runs = ", ".join(r.name for r in self.runs)
        raise UnknownNameError(f"no run of variant {name!r}; runs: {runs}")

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
            "compiled_code": self.compiled_code,
            "states": list(self.structure.get("states", [])),  # type: ignore[call-overload]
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
        # Phase bounds are output points: the energies per phase are read there, not
        # interpolated between points, so they do not depend on the output step.
        "output_times": tuple(
            t for p in case.phases for t in (p.start, p.end) if s.t_start <= t <= s.t_end
        ),
    }
    if model is None:
        # The case's limits and peaks are watched by the integrator: crossings and
        # extremes are located between output points, whatever the output step.
        settings["limits"] = {lim.variable: (lim.lower, lim.upper) for lim in case.limits}
        settings["watch"] = watched(case)
    settings.update(options)
    try:
        return build(
            case.build_model() if model is None else model,
            s.t_end,
            **settings,  # type: ignore[arg-type]
        )
    except BuildError as err:
        name_case(err, case)
        raise


def name_case(err: BuildError, case: Case) -> None:
    """Prefix ``err``'s message with the case file and the model it names (the same
    error, raised on by the caller): the compiler names the equation and component, the
    engineer also needs the case and the model file they came from."""
    if len(err.args) == 1 and isinstance(err.args[0], str):
        err.args = (f"{case.path}: model {case.model.target}: {err.args[0]}",)


def watched(case: Case) -> tuple[str, ...]:
    """The variables whose extremes the integrator locates for ``case``: its peaks and
    the power drawn (``report.power_in``, whose peak an architecture comparison
    reports; watching it changes no other number of the run)."""
    power = case.report.power_in
    return tuple(dict.fromkeys([*case.report.peaks, *([power] if power else [])]))


def evaluate(
    case: Case, variants: Sequence[str] | None = None, *, jit: bool | None = None
) -> CompareOutcome:
    """Build the case's inverse model once and run it for each of ``variants`` (names;
    default: all, in the order of the case file). ``jit``: compiled model code (True),
    the interpreter (False) or automatic (None, see :func:`backsim.build`)."""
    chosen = case.variants if variants is None else tuple(case.variant(n) for n in variants)
    sim = build_simulator(case, jit=jit)
    build_s = float(sim.build_s)
    structure = sim.compilation.report()
    aliases = sim.aliases
    runs: list[VariantRun] = []
    for variant in chosen:
        try:
            result = sim.run(dict(variant.parameters))
        except SimulationError as err:
            failed = SimulationError(
                f"variant {variant.name!r} ({variant.label}): {err}",
                time=err.time,
                partial=err.partial,
                variant=variant.name,
            )
            raise failed from err
        except Interrupted as err:  # its partial results are this variant's
            err.variant = variant.name
            err.finished = tuple(runs)  # type: ignore[attr-defined]  # kept by the caller
            raise
        runs.append(analyse(case, variant, result, build_s, aliases))
    return CompareOutcome(
        case, tuple(runs), build_s, MappingProxyType(structure), aliases, sim.compiled_code
    )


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
    r = case.report
    flows = EnergyFlows(r.energy_in, r.energy_mech, r.losses, regenerated=r.regenerated)
    phases = {p.name: (p.start, p.end) for p in case.phases}
    shown = dict.fromkeys(names.preferred(n)[0] for n in case.report.peaks)
    peaks = tuple(_peak(result, n, case.unit(n)) for n in shown if n in result)
    # The simulator resolved the limits for this run (the case's [limits] were passed
    # to build(limits=...) by build_simulator); only their source is renamed "case".
    bounds = case_bounds(result.bounds, case.limits, names)
    summary = energy_summary(result, flows, phases, violations(result, bounds, phases))
    return VariantRun(
        variant=variant,
        result=result,
        total=summary.total,
        phases=summary.phases,
        peaks=peaks,
        violations=summary.violations,
        build_s=build_s,
        bounds=bounds,
    )


def balance_data(balance: EnergyBalance) -> dict[str, object]:
    """``balance.to_dict()`` with the case's name for the energy delivered
    (``energy_mech_J``, as in ``summary.json``), in the same order."""
    return {
        ("energy_mech_J" if key == "energy_out_J" else key): value
        for key, value in balance.to_dict().items()
    }


def _peak(result: Result, name: str, unit: str) -> Peak:
    """Extremes located between output points where the integrator watched ``name``."""
    e = result.extreme(name)
    return Peak(name, unit, e.max, e.t_max, e.min, e.t_min)
