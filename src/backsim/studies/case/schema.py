"""What a case holds: the frozen records :func:`~backsim.studies.case.load_case` fills.

Every record is immutable and checked when it is read: names exist in the model,
quantities are in the model's units (SI in the bundled models), times in s, cut-off
frequencies in Hz. :class:`CaseError` is the one error of a case file.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from backsim.compiler.ir import ParameterInfo
from backsim.errors import BacksimError
from backsim.library.signals import Constant, Filter, PiecewiseLinear, Step, Sum, Table
from backsim.model.component import Component
from backsim.model.model import Model
from backsim.model.signal import Signal
from backsim.model.variables import Domain
from backsim.studies.case.keys import did_you_mean

if TYPE_CHECKING:  # the [control] records are read by their own module, which reads these
    from backsim.studies.case.control import ControlSpec


class CaseError(BacksimError, ValueError):
    """A case file that cannot be used.

    ``path`` is the file, ``key`` the dotted path of the offending entry (empty for the
    file as a whole), ``problem`` what is wrong and ``expected`` what would be right.
    """

    def __init__(self, path: str | Path, key: str, problem: str, expected: str = "") -> None:
        self.path = str(path)
        self.key = key
        self.problem = problem
        self.expected = expected
        where = f"{self.path}: {key}" if key else self.path
        text = f"{where}: {problem}"
        if expected:
            # After a question ("did you mean b?") a new sentence reads better than "?;".
            text += f" Expected {expected}" if problem.endswith("?") else f"; expected {expected}"
        super().__init__(text)


# -- the model, as the case file sees it -----------------------------------------------


@dataclass(frozen=True)
class ModelVariable:
    """A variable of the model: name, unit, whether it is a signal input and whether its
    time derivative appears in the model's equations (a state of the forward model).
    ``min``/``max`` are numbers (in ``unit``), parameter names, or None."""

    name: str
    unit: str
    causality: str = "internal"
    is_state: bool = False
    min: float | str | None = None
    max: float | str | None = None
    description: str = ""


@dataclass(frozen=True)
class ModelParameter:
    """A parameter of the model with its default value [unit] and unit, the path of the
    component that declares it (empty: the model) and its admissible values (``domain``
    [unit], None: any)."""

    name: str
    unit: str
    value: float
    description: str = ""
    component: str = ""
    domain: Domain | None = None

    def domain_problem(self, value: float) -> str:
        """Empty if ``value`` [unit] is admissible, else the sentence naming the
        parameter, its component, the value and the domain, in the compiler's words
        (:meth:`backsim.compiler.ir.ParameterInfo.domain_problem`)."""
        info = ParameterInfo(
            self.name, self.value, self.unit, self.description, self.component, self.domain
        )
        return info.domain_problem(value)


@dataclass(frozen=True, eq=False)
class ModelInfo:
    """Names and units of a model, found by flattening a fresh instance of it.

    ``factory()`` makes a new instance (a :class:`~backsim.model.component.Component`);
    ``target`` is the ``"module:Class"`` it was imported from.
    """

    name: str
    target: str
    factory: Callable[[], Component]
    variables: Mapping[str, ModelVariable]
    parameters: Mapping[str, ModelParameter]
    #: Each variable an alias equation makes equal to another (``name = sign*kept``):
    #: name -> (the kept variable, sign), as the compiler eliminates them.
    aliases: Mapping[str, tuple[str, float]] = field(default_factory=lambda: MappingProxyType({}))

    def same(self, name: str) -> tuple[str, float]:
        """The variable the compiler keeps for ``name`` and the sign between them
        (``(name, 1.0)`` where ``name`` is no alias)."""
        return self.aliases.get(name, (name, 1.0))

    def state_behind(self, name: str) -> str | None:
        """The state ``name`` stands for: itself, or the state it is an alias of (with
        the same sign); None if neither is a state."""
        kept, sign = self.same(name)
        for candidate in (name, kept if sign == 1.0 else None):
            if candidate is not None and self.variables[candidate].is_state:
                return candidate
        return None

    @property
    def inputs(self) -> tuple[str, ...]:
        """Signal inputs of the system itself (not of its sub-components)."""
        return tuple(
            v.name for v in self.variables.values() if v.causality == "input" and "." not in v.name
        )

    @property
    def states(self) -> tuple[str, ...]:
        """Variables whose time derivative the model's equations use."""
        return tuple(v.name for v in self.variables.values() if v.is_state)


# -- the duty cycle --------------------------------------------------------------------


@dataclass(frozen=True)
class FilterSpec:
    """A low-pass filter on a reference: ``kind`` (CriticalDamping, Bessel, Butterworth),
    ``order`` >= 1, cut-off ``f_cut`` [Hz], ``normalized`` (amplitude 1/sqrt(2) at f_cut)."""

    kind: str
    order: int
    f_cut: float
    normalized: bool = True


@dataclass(frozen=True)
class DutyCycleSignal:
    """One reference signal of the duty cycle and the variable it prescribes.

    ``source`` is ``"points"`` (piecewise linear through ``(times[i], values[i])``),
    ``"csv"`` (the same, read from ``csv``), ``"steps"`` (``initial`` before
    ``times[0]``, then ``values[i]`` from ``times[i]`` on) or ``"constant"``
    (``values[0]``). Times in s, values in the model's unit of ``variable`` (``unit``).
    ``sampled`` (csv only): exact breakpoints or sampled data, see
    :class:`~backsim.library.signals.Table` (None: by the number of points).
    """

    variable: str
    source: str
    times: tuple[float, ...]
    values: tuple[float, ...]
    unit: str
    initial: float = 0.0
    filter: FilterSpec | None = None
    csv: Path | None = None
    column: str = ""
    label: str = ""
    sampled: bool | None = None

    def raw_signal(self) -> Signal:
        """The reference before its filter."""
        if self.source == "constant":
            return Constant(self.values[0])
        if self.source == "steps":
            steps: list[Signal] = []
            level = self.initial
            for t, v in zip(self.times, self.values, strict=True):
                steps.append(Step(v - level, start_time=t, offset=level if not steps else 0.0))
                level = v
            return steps[0] if len(steps) == 1 else Sum(*steps)
        if self.source == "csv":
            assert self.csv is not None
            return Table(
                self.times,
                self.values,
                source=str(self.csv),
                column=self.column,
                sampled=self.sampled,
            )
        return PiecewiseLinear(self.times, self.values)

    def signal(self) -> Signal:
        """The prescribed signal: the reference, filtered if a filter is given."""
        raw = self.raw_signal()
        f = self.filter
        if f is None:
            return raw
        return Filter(raw, f.order, f.f_cut, f.kind, f.normalized)


# -- variants, phases, limits ----------------------------------------------------------


@dataclass(frozen=True)
class Variant:
    """A design variant: its full parameter set (name -> value, in the model's units) and
    the names it overrides relative to ``[parameters]``."""

    name: str
    label: str
    parameters: Mapping[str, float]
    overrides: tuple[str, ...] = ()
    description: str = ""


@dataclass(frozen=True)
class Phase:
    """A named time window ``[start, end)`` [s] (closed at the end of the simulation)."""

    name: str
    start: float
    end: float
    label: str = ""


@dataclass(frozen=True)
class Limit:
    """Bounds on a variable: numbers in the variable's unit or names of parameters."""

    variable: str
    lower: float | str | None = None
    upper: float | str | None = None
    label: str = ""


# -- what to report and show -----------------------------------------------------------


@dataclass(frozen=True)
class ReportSpec:
    """What to report: the cumulated energy variables [J] of the energy drawn
    (``energy_in``), the mechanical work delivered (``energy_mech``) and the losses by
    kind (kind -> variable); the ``baseline`` variant for comparisons; units for display
    (variable -> unit); the variables whose extremes are reported (``peaks``).

    ``regenerated``: the cumulated energy [J] sent back to the supply (None: the drive
    cannot send any back, such as a valve fed by a pump). ``power_in``: the power [W]
    drawn, whose peak an architecture comparison reports: the case's
    ``[report] power_in``, else ``der(energy_in)`` where ``energy_in`` is a state of the
    model (its integrand, exactly), else None.
    """

    energy_in: str
    energy_mech: str | None
    losses: Mapping[str, str]
    baseline: str
    display_units: Mapping[str, str]
    peaks: tuple[str, ...]
    regenerated: str | None = None
    power_in: str | None = None


@dataclass(frozen=True)
class FrictionSweep:
    """A friction curve: ``force`` over ``velocity``, swept over ``[-v_max, v_max]``
    [m/s] in ``duration`` [s] by a backward simulation of the model itself."""

    force: str
    velocity: str
    v_max: float
    duration: float = 1.0
    points: int = 801


@dataclass(frozen=True)
class FigureSpec:
    """Variables for the figures; each entry of ``energies`` is a sum of variables.

    A variant's figure stacks, in this order, the ``valve`` opening and the
    ``pressures`` (a hydraulic drive's panels), each of the ``inputs`` (by default the
    freed inputs), each of the ``limited`` variables with its bounds (by default those
    of the case's ``[limits]`` and those the model declares a min/max on) and the
    ``energies``. A case that names a valve or pressures gets no default inputs and
    limited variables: those panels take their place.
    """

    duty_cycle: tuple[str, ...] = ()
    valve: str | None = None
    pressures: tuple[str, ...] = ()
    energies: tuple[tuple[str, ...], ...] = ()
    friction: FrictionSweep | None = None
    inputs: tuple[str, ...] = ()
    limited: tuple[str, ...] = ()

    @property
    def hydraulic(self) -> bool:
        """Whether the case names a valve or pressures (the figure of a servo valve)."""
        return self.valve is not None or bool(self.pressures)


@dataclass(frozen=True)
class SimulationSpec:
    """Interval ``[t_start, t_end]`` [s], output step [s], tolerances, initialization."""

    t_end: float
    t_start: float = 0.0
    output_step: float = 1e-3
    rtol: float = 1e-6
    atol: float = 1e-8
    init: str = "steady"


# -- the case --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Case:
    """A study read from a case file (see :func:`~backsim.studies.case.load_case`)."""

    path: Path
    title: str
    description: str
    model: ModelInfo
    free: tuple[str, ...]
    parameters: Mapping[str, float]
    variants: tuple[Variant, ...]
    duty_cycle: tuple[DutyCycleSignal, ...]
    phases: tuple[Phase, ...]
    limits: tuple[Limit, ...]
    report: ReportSpec
    figures: FigureSpec
    simulation: SimulationSpec
    #: The ``[study.NAME]`` tables as read from the file (TOML values), by NAME; read
    #: once here, checked by the study type named NAME (see :mod:`backsim.studies.study`).
    studies: Mapping[str, Mapping[str, Any]] = field(default_factory=lambda: MappingProxyType({}))
    #: The ``[control]`` table (:mod:`backsim.studies.case.control`): how ``backsim
    #: track`` drives the freed input in a closed-loop forward run; None if there is none.
    control: ControlSpec | None = None

    def variant(self, name: str) -> Variant:
        """The variant called ``name``, or a CaseError listing the variants."""
        for v in self.variants:
            if v.name == name:
                return v
        names = [v.name for v in self.variants]
        raise CaseError(
            self.path,
            "variants",
            f"there is no variant {name!r}{did_you_mean(name, names)}",
            f"one of {', '.join(names)}",
        )

    @property
    def baseline(self) -> Variant:
        """The variant the others are compared with (``report.baseline``)."""
        return self.variant(self.report.baseline)

    def build_model(self) -> Model:
        """A fresh model with every duty-cycle signal prescribed (free inputs left free)."""
        model = Model(self.model.factory())
        for sig in self.duty_cycle:
            model = model.prescribe(sig.variable, sig.signal())
        return model

    def unit(self, variable: str) -> str:
        """The model's unit of ``variable``."""
        return self.model.variables[variable].unit

    def display_unit(self, variable: str) -> str:
        """The unit ``variable`` is shown in (``report.display_units``, else the model's)."""
        return self.report.display_units.get(variable, self.unit(variable))

    def presentation(self) -> dict[str, object]:
        """What a reader of the results needs to show them as the case does, as plain
        data for the JSON files: display units (variable -> unit) and the limits
        (variable, lower, upper: numbers in the model's unit or parameter names)."""
        return {
            "display_units": dict(self.report.display_units),
            "limits": [
                {
                    "variable": lim.variable,
                    "lower": lim.lower,
                    "upper": lim.upper,
                    "label": lim.label,
                }
                for lim in self.limits
            ],
        }
