"""Case files: a backward-simulation study written once, in TOML.

A case file names the model, gives every parameter with its unit, lists the design
variants to compare, the duty cycle (which variable each reference signal prescribes),
the inputs the inverse model computes, named phases, limits, what to report and the
simulation settings. :func:`load_case` reads one into a frozen :class:`Case`, checked
against the model itself: every name must exist, every quantity must have the dimension
of the unit the model declares. Each mistake raises a :class:`CaseError` whose message
names the file, the key (a dotted path such as ``variants.table2.A_p``) and what is
expected. The format is described in ``docs/case-files.md``.

Units: a bare TOML number is in the unit the model declares for that quantity (SI in the
bundled models); a string is a quantity with its own unit, read by pint (``"200 bar"``,
``"7.6 cm^2"``, ``"-1 %"``) and converted. Times are in seconds, cut-off frequencies in Hz.
"""

from __future__ import annotations

import difflib
import functools
import importlib
import json
import math
import re
import tomllib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from backsim.errors import BacksimError
from backsim.io import name_problem
from backsim.library.filters import KINDS, canonical_kind
from backsim.library.signals import Constant, Filter, PiecewiseLinear, Step, Sum, Table
from backsim.model.component import Component, ModelError
from backsim.model.model import Model
from backsim.model.signal import Signal
from backsim.model.variables import Domain, domain_problem
from backsim.simulate.grid import MAX_OUTPUT_POINTS
from backsim.units import (
    UnitError,
    convert,
    dimension,
    parse_quantity,
    parse_unit,
    same_dimension,
    to_si,
)

__all__ = [
    "MODELS",
    "Reader",
    "Case",
    "CaseError",
    "DutyCycleSignal",
    "FigureSpec",
    "FilterSpec",
    "FrictionSweep",
    "Limit",
    "ModelInfo",
    "ModelParameter",
    "ModelVariable",
    "Phase",
    "ReportSpec",
    "SimulationSpec",
    "Variant",
    "describe_model",
    "convert",
    "load_case",
    "same_dimension",
]

#: Registered model names and the ``"module:Class"`` each stands for.
MODELS: Mapping[str, str] = MappingProxyType(
    {
        "servo-flat": "backsim.library.servo:FlatServoDrive",
        "servo": "backsim.library.servo_composed:ServoDrive",
    }
)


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
            text += f"; expected {expected}"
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


def describe_model(name: str, file: str | Path | None = None) -> ModelInfo:
    """Describe the model ``name``: a registered name (:data:`MODELS`), or, with
    ``file``, the :class:`~backsim.model.component.Component` class ``name`` defined in
    that Python file.

    Nothing else is imported or called: the registered names stand for classes of
    backsim's own libraries, and a model file is executed only because the case names
    it (see docs/security.md). Raises :class:`ModelLookupError` with a readable message
    when the name does not lead to a Component class that builds.
    """
    from backsim.compiler.flatten import flatten

    if file is None:
        if name not in MODELS:
            raise ModelLookupError(f"unknown model {name!r}{_did_you_mean(name, MODELS)}")
        target = MODELS[name]
        module_name, _, attr = target.partition(":")
        factory = getattr(importlib.import_module(module_name), attr)
    else:
        target = f"{file}:{name}"
        factory = _class_from_file(Path(file), name)
    try:
        system = factory()
    except ModelError:
        raise
    except Exception as exc:  # the user's model class failed to build
        raise ModelLookupError(
            f"{name}() failed: {type(exc).__name__}: {' '.join(str(exc).split())}"
        ) from None
    if not isinstance(system, Component):
        raise ModelLookupError(f"{name}() returned {type(system).__name__}, not a Component")
    flat = flatten(Model(system))
    variables = {
        info.name: ModelVariable(
            name=info.name,
            unit=info.unit or "1",
            causality=info.causality,
            is_state=len(syms) > 1,
            min=info.min,
            max=info.max,
            description=info.description,
        )
        for info, syms in zip(flat.variables, flat.symbols, strict=True)
    }
    parameters = {
        p.name: ModelParameter(
            p.name, p.unit or "1", float(p.value), p.description, p.component, p.domain
        )
        for p in flat.parameters
    }
    return ModelInfo(
        name=name,
        target=target,
        factory=factory,
        variables=MappingProxyType(variables),
        parameters=MappingProxyType(parameters),
    )


class ModelLookupError(BacksimError, LookupError):
    """A model name or model file that does not lead to a Component class; ``key`` is
    the case file's key at fault (``model.name`` or ``model.file``)."""

    def __init__(self, message: str, key: str = "model.name") -> None:
        self.key = key
        super().__init__(message)


#: The largest model file read (a guard against reading a wrong file).
MAX_MODEL_FILE = 4 * 1024 * 1024


def _class_from_file(path: Path, name: str) -> Callable[[], Component]:
    """The Component class ``name`` of the Python file ``path`` (executed once, in a
    module of its own that is not put on ``sys.path`` nor into ``sys.modules``)."""
    import hashlib
    import importlib.util

    file_error = functools.partial(ModelLookupError, key="model.file")
    if path.suffix != ".py":
        raise file_error(f"{path} is not a Python file (.py)")
    if path.stat().st_size > MAX_MODEL_FILE:
        raise file_error(f"{path} is larger than {MAX_MODEL_FILE // 2**20} MiB")
    try:
        source = path.read_bytes()
    except OSError as exc:
        raise file_error(f"cannot read {path}: {exc.strerror or exc}") from None
    digest = hashlib.sha256(str(path.resolve()).encode() + source).hexdigest()[:16]
    cached = _FILE_MODULES.get(digest)
    if cached is None:
        spec = importlib.util.spec_from_file_location(f"backsim_model_{digest}", path)
        if spec is None or spec.loader is None:
            raise ModelLookupError(f"{path} cannot be loaded as a Python module")
        module = importlib.util.module_from_spec(spec)
        try:
            exec(compile(source, str(path), "exec"), module.__dict__)
        except SystemExit:
            raise file_error(f"{path} called exit() while being loaded") from None
        except ModuleNotFoundError as exc:
            raise file_error(
                f"{path} failed to load: {exc}. A model file is loaded on its own, not "
                "from a package: it may import backsim and installed packages, not files "
                "beside it; put the classes it needs into the one file"
            ) from None
        except Exception as exc:  # any error in the user's file: reported, not raised
            raise file_error(
                f"{path} failed to load: {type(exc).__name__}: {' '.join(str(exc).split())}"
            ) from None
        cached = _FILE_MODULES[digest] = vars(module)
    cls = cached.get(name)
    if cls is None:
        found = sorted(
            k for k, v in cached.items() if isinstance(v, type) and issubclass(v, Component)
        )
        found = [k for k in found if k != "Component"]
        raise ModelLookupError(
            f"{path} defines no {name!r}{_did_you_mean(name, found)}"
            + (f"; its Component classes: {', '.join(found)}" if found else "")
        )
    if not (isinstance(cls, type) and issubclass(cls, Component)):
        raise ModelLookupError(
            f"{name} in {path} is {type(cls).__name__}, not a Component class "
            "(class NAME(Component) with a constructor that takes no arguments)"
        )
    return cls


#: Namespaces of the model files loaded (by path and content), each executed once.
_FILE_MODULES: dict[str, dict[str, Any]] = {}


# -- what a case holds -----------------------------------------------------------------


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
            steps, level = [], self.initial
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


@dataclass(frozen=True)
class ReportSpec:
    """What to report: the cumulated energy variables [J] of the energy drawn
    (``energy_in``), the mechanical work delivered (``energy_mech``) and the losses by
    kind (kind -> variable); the ``baseline`` variant for comparisons; units for display
    (variable -> unit); the variables whose extremes are reported (``peaks``)."""

    energy_in: str
    energy_mech: str | None
    losses: Mapping[str, str]
    baseline: str
    display_units: Mapping[str, str]
    peaks: tuple[str, ...]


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
    """Variables for the figures; each entry of ``energies`` is a sum of variables."""

    duty_cycle: tuple[str, ...] = ()
    valve: str | None = None
    pressures: tuple[str, ...] = ()
    energies: tuple[tuple[str, ...], ...] = ()
    friction: FrictionSweep | None = None


@dataclass(frozen=True)
class SimulationSpec:
    """Interval ``[t_start, t_end]`` [s], output step [s], tolerances, initialization."""

    t_end: float
    t_start: float = 0.0
    output_step: float = 1e-3
    rtol: float = 1e-6
    atol: float = 1e-8
    init: str = "steady"


@dataclass(frozen=True, eq=False)
class Case:
    """A study read from a case file (see :func:`load_case`)."""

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

    def variant(self, name: str) -> Variant:
        """The variant called ``name``, or a CaseError listing the variants."""
        for v in self.variants:
            if v.name == name:
                return v
        names = [v.name for v in self.variants]
        raise CaseError(
            self.path,
            "variants",
            f"there is no variant {name!r}{_did_you_mean(name, names)}",
            f"one of {', '.join(names)}",
        )

    @property
    def baseline(self) -> Variant:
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


# -- units -----------------------------------------------------------------------------


def _unit(text: str) -> Any:
    return parse_unit(text)


def _dimension(unit: Any) -> str:
    return dimension(unit)


def _angular_mismatch(given: Any, target: Any) -> bool:
    """True for Hz given where rad/s is meant or the reverse (pint takes 1 Hz = 1 rad/s)."""
    g, t = str(given), str(target)
    if given.dimensionality != _unit("1/s").dimensionality:
        return False
    return ("hertz" in g and "radian" in t) or ("radian" in g and "hertz" in t)


# -- reading ---------------------------------------------------------------------------

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _join(prefix: str, *parts: str) -> str:
    """The dotted key path ``prefix.part...``; ``prefix`` is a path already, new parts
    that are not bare TOML keys (``cylinder.x_p``) are quoted."""
    out = [prefix] if prefix else []
    for p in parts:
        if _BARE_KEY.match(p):
            out.append(p)
        elif p.isprintable():
            out.append(f'"{p}"')
        else:  # control characters (NUL, newlines) are shown escaped, never raw
            out.append(json.dumps(p))
    return ".".join(out)


def _did_you_mean(name: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(choices), n=3, cutoff=0.6)
    return f"; did you mean {' or '.join(close)}?" if close else ""


def _kind(value: object) -> str:
    names = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}
    names.update({list: "an array", dict: "a table"})
    return names.get(type(value), type(value).__name__)


@dataclass(frozen=True)
class Reader:
    """Typed access to the parsed TOML, raising CaseErrors that name file and key."""

    path: Path

    def error(self, key: str, problem: str, expected: str = "") -> CaseError:
        return CaseError(self.path, key, problem, expected)

    def table(
        self,
        data: object,
        key: str,
        allowed: Iterable[str] | None,
        required: Iterable[str] = (),
        what: str = "a table",
    ) -> dict[str, Any]:
        """``data`` as a dict with only ``allowed`` keys (None: any) and all ``required``."""
        if not isinstance(data, dict):
            raise self.error(key, f"got {_kind(data)}", what)
        if allowed is not None:
            allowed = list(allowed)
            for k in data:
                if k not in allowed:
                    raise self.error(
                        _join(key, k) if key else k,
                        f"unknown key {k!r}{_did_you_mean(k, allowed)}",
                        f"one of {', '.join(allowed)}",
                    )
        for k in required:
            if k not in data:
                raise self.error(_join(key, k) if key else k, "missing", f"a value for {k}")
        return data

    def text(self, value: object, key: str, expected: str = "a string") -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.error(key, f"got {_kind(value)} {value!r}", expected)
        return value.strip()

    def flag(self, value: object, key: str) -> bool:
        if not isinstance(value, bool):
            raise self.error(key, f"got {_kind(value)} {value!r}", "true or false")
        return value

    def integer(self, value: object, key: str, minimum: int, maximum: int | None = None) -> int:
        expected = f"an integer >= {minimum}" + (
            f" and <= {maximum:,}" if maximum is not None else ""
        )
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"got {_kind(value)} {value!r}", expected)
        if value < minimum or (maximum is not None and value > maximum):
            raise self.error(key, f"got {value:,}", expected)
        return value

    def number(self, value: object, key: str, *, positive: bool = False) -> float:
        expected = "a positive number" if positive else "a number"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"got {_kind(value)} {value!r}", expected)
        v = float(value)
        if not math.isfinite(v) or (positive and v <= 0.0):
            raise self.error(key, f"got {v!r}", expected)
        return v

    def quantity(
        self,
        value: object,
        key: str,
        unit: str,
        *,
        number_unit: str | None = None,
        what: str = "",
        positive: bool = False,
    ) -> float:
        """A quantity in ``unit``: a bare number (in ``number_unit``, default ``unit``) or
        a string with a unit of the same dimension, converted."""
        target = _unit(unit)
        example = f'"1.5 {unit}"' if unit not in ("1", "") else '"2.5 %"'
        expected = (
            f"a number in {unit} or a string with a unit of dimension {_dimension(target)}"
            f" such as {example}"
        )
        if what:
            expected = f"{what}: {expected}"
        if isinstance(value, bool):
            raise self.error(key, f"got a boolean {value!r}", expected)
        if isinstance(value, (int, float)):
            v = float(value)
            if not math.isfinite(v):
                raise self.error(key, f"got {v!r}", expected)
            if number_unit is not None and number_unit != unit:
                v = convert(v, number_unit, unit)
        elif isinstance(value, str):
            try:
                number, given = parse_quantity(value)
            except UnitError as err:
                raise self.error(key, str(err), expected) from None
            if given.dimensionality != target.dimensionality:
                raise self.error(
                    key,
                    f"{value!r} has dimension {_dimension(given)}, but {unit} "
                    f"({_dimension(target)}) is needed",
                    expected,
                )
            if _angular_mismatch(given, target):
                raise self.error(
                    key,
                    f"{value!r}: Hz and rad/s differ by 2*pi",
                    f"a value in {unit} (an angular frequency is in rad/s, a frequency in Hz)",
                )
            try:
                v = convert(number, given, target)
            except UnitError as err:
                raise self.error(key, str(err), expected) from None
        else:
            raise self.error(key, f"got {_kind(value)}", expected)
        if positive and v <= 0.0:
            raise self.error(key, f"got {value!r}, not positive", f"a positive {expected}")
        return v

    def time(self, value: object, key: str, *, positive: bool = False) -> float:
        return self.quantity(value, key, "s", what="a time", positive=positive)

    def unit(self, value: object, key: str, like: str) -> str:
        """A unit string with the dimension of ``like``."""
        text = self.text(value, key, f"a unit string with the dimension of {like}")
        try:
            u = _unit(text)
        except UnitError as err:
            raise self.error(key, str(err), f"a unit such as {like!r}") from None
        if u.dimensionality != _unit(like).dimensionality:
            raise self.error(
                key,
                f"{text!r} has dimension {_dimension(u)}",
                f"a unit of dimension {_dimension(_unit(like))} (like {like})",
            )
        return text

    def variable(self, value: object, key: str, model: ModelInfo) -> str:
        name = self.text(value, key, "the name of a model variable")
        return self.known_variable(name, key, model)

    def known_variable(self, name: str, key: str, model: ModelInfo) -> str:
        if name not in model.variables:
            raise self.error(
                key,
                f"the model {model.name!r} has no variable {name!r}"
                f"{_did_you_mean(name, model.variables)}",
                "the name of a model variable",
            )
        return name

    def variables(self, value: object, key: str, model: ModelInfo) -> tuple[str, ...]:
        if not isinstance(value, list):
            raise self.error(key, f"got {_kind(value)}", "an array of variable names")
        return tuple(self.variable(v, f"{key}[{i}]", model) for i, v in enumerate(value))


# -- loading ---------------------------------------------------------------------------

_TOP = (
    "title",
    "description",
    "model",
    "parameters",
    "variants",
    "duty_cycle",
    "phases",
    "limits",
    "report",
    "figures",
    "simulation",
    "study",  # [study.*] tables: read by the study modules (sweep, ...), ignored here
)
_TOP_REQUIRED = ("model", "parameters", "duty_cycle", "report", "simulation")


#: The highest filter order a case may ask for (each order adds a state and a derivative;
#: far beyond what a duty cycle needs, far below what would make a build crawl).
MAX_FILTER_ORDER = 20
#: Most points of a swept figure such as the friction curve (each is a simulation point).
MAX_FIGURE_POINTS = 100_000
#: A key of 64 dotted parts or more (``a.b.c...``): refused before TOML parsing.
_LONG_DOTTED_KEY = re.compile(r"(?:[A-Za-z0-9_-]+[ \t]*\.[ \t]*){64}")
#: The longest case file read [bytes] (cases are kilobytes; tables go into CSV files).
MAX_CASE_BYTES = 16 * 1024 * 1024


def load_case(path: str | Path) -> Case:
    """Read and check the case file at ``path``; raises :class:`CaseError`."""
    path = Path(path)
    r = Reader(path)
    if path.exists() and not path.is_file():
        # A folder, a FIFO or a device (/dev/zero) would block or never end.
        raise r.error("", "is not a regular file", "the path of a case file (TOML)")
    try:
        size = path.stat().st_size
    except OSError:
        size = 0
    if size > MAX_CASE_BYTES:
        raise r.error(
            "",
            f"is {size:,} bytes long (over {MAX_CASE_BYTES:,})",
            "a case file (TOML); measured duty cycles go into CSV files that the case names",
        )
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise r.error("", "no such file", "the path of a case file (TOML)") from None
    except OSError as exc:
        raise r.error("", f"cannot be read ({exc.strerror or exc})", "a readable file") from None
    text = raw.decode("utf-8", errors="replace")
    if _LONG_DOTTED_KEY.search(text):
        # TOML readers take time quadratic in a key's parts; no case needs 64 levels.
        raise r.error(
            "",
            "has a dotted key of more than 64 parts",
            "a case file (TOML) as described in docs/case-files.md",
        )
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise r.error("", f"is not UTF-8 text ({exc})", "a TOML file in UTF-8") from None
    except tomllib.TOMLDecodeError as exc:
        raise r.error(
            "", f"is not valid TOML: {exc}", "TOML syntax (see docs/case-files.md)"
        ) from None
    except RecursionError:
        raise r.error(
            "", "nests arrays or tables too deeply to be read", "a case file (TOML)"
        ) from None
    r.table(data, "", _TOP, _TOP_REQUIRED)

    model, free = _model(r, data["model"])
    sim = _simulation(r, data["simulation"])
    base = _parameters(r, data["parameters"], model)
    variants = _variants(r, data.get("variants"), base, model)
    duty = _duty_cycle(r, data["duty_cycle"], model)
    _check_free(r, free, duty, model)
    phases = _phases(r, data.get("phases", {}), sim)
    limits = _limits(r, data.get("limits", {}), model, variants)
    report = _report(r, data["report"], model, variants, free)
    figures = _figures(r, data.get("figures"), model, duty, report)
    studies = r.table(data.get("study", {}), "study", None)
    for name, table in studies.items():
        r.table(table, _join("study", name), None)
    return Case(
        path=path,
        title=r.text(data["title"], "title") if "title" in data else path.stem,
        description=r.text(data["description"], "description") if "description" in data else "",
        model=model,
        free=free,
        parameters=MappingProxyType(base),
        variants=variants,
        duty_cycle=duty,
        phases=phases,
        limits=limits,
        report=report,
        figures=figures,
        simulation=sim,
        studies=MappingProxyType({k: MappingProxyType(dict(v)) for k, v in studies.items()}),
    )


def _model(r: Reader, data: object) -> tuple[ModelInfo, tuple[str, ...]]:
    t = r.table(data, "model", ("name", "file", "free"), ("name",))
    expected = (
        f"a registered model ({', '.join(MODELS)}), or the name of a Component class in "
        "the Python file given by model.file"
    )
    name = r.text(t["name"], "model.name", expected)
    file: Path | None = None
    if "file" in t:
        file = _model_file(r, t["file"])
        expected = f"a Component class defined in {file}"
    elif ":" in name:
        raise r.error(
            "model.name",
            f"{name!r}: a case file does not import modules",
            'a registered model, or model.file = "my_model.py" (a file next to the '
            "case file) with model.name = the class in it (see docs/security.md)",
        )
    try:
        info = describe_model(name, file)
    except ModelLookupError as exc:
        raise r.error(exc.key, str(exc), expected) from None
    free: tuple[str, ...] = ()
    if "free" in t:
        free = r.variables(t["free"], "model.free", info)
    return info, free


def _model_file(r: Reader, value: object) -> Path:
    """``model.file``: a ``.py`` file given relative to the case file, inside its folder."""
    expected = 'a Python file relative to the case file, such as "drive.py" or "models/drive.py"'
    text = r.text(value, "model.file", expected)
    rel = Path(text)
    if rel.is_absolute() or ".." in rel.parts:
        raise r.error(
            "model.file", f"{text!r} is not a path inside the case file's folder", expected
        )
    base = r.path.resolve().parent
    path = (base / rel).resolve()
    if path != base and base not in path.parents:
        raise r.error("model.file", f"{text!r} leads outside the case file's folder", expected)
    if path.is_dir():
        raise r.error("model.file", f"{text!r} is a folder", expected)
    if path.exists() and not path.is_file():
        raise r.error("model.file", f"{text!r} is not a regular file", expected)
    if not path.is_file():
        raise r.error("model.file", f"no such file: {path}", expected)
    return path


def _simulation(r: Reader, data: object) -> SimulationSpec:
    allowed = ("t_start", "t_end", "output_step", "rtol", "atol", "init")
    t = r.table(data, "simulation", allowed, ("t_end",))
    t_start = r.time(t.get("t_start", 0.0), "simulation.t_start")
    t_end = r.time(t["t_end"], "simulation.t_end")
    if not t_end > t_start:
        raise r.error(
            "simulation.t_end",
            f"{t_end:g} s is not after t_start = {t_start:g} s",
            "t_end > t_start",
        )
    default_step = (t_end - t_start) / 1000.0
    step = r.time(t.get("output_step", default_step), "simulation.output_step", positive=True)
    if step > t_end - t_start:
        raise r.error(
            "simulation.output_step",
            f"{step:g} s is longer than the interval ({t_end - t_start:g} s)",
            "a step shorter than the simulated interval",
        )
    points = (t_end - t_start) / step + 1.0
    if points > MAX_OUTPUT_POINTS:
        # Checked before anything is built or allocated: the grid's arrays alone would
        # take 8 bytes per point and variable.
        raise r.error(
            "simulation.output_step",
            f"{step:g} s gives {points:.3g} output points (over {MAX_OUTPUT_POINTS:,})",
            f"a step of at least {(t_end - t_start) / (MAX_OUTPUT_POINTS - 1):.3g} s; limits "
            "and extremes are found between output points, whatever the step",
        )
    rtol = r.number(t.get("rtol", 1e-6), "simulation.rtol", positive=True)
    atol = r.number(t.get("atol", 1e-8), "simulation.atol", positive=True)
    if rtol >= 1.0:
        raise r.error("simulation.rtol", f"got {rtol:g}", "a relative tolerance below 1")
    init = t.get("init", "steady")
    if init not in ("steady", "start"):
        raise r.error(
            "simulation.init",
            f"got {init!r}",
            '"steady" (all derivatives zero) or "start" (states at their start values)',
        )
    return SimulationSpec(t_end, t_start, step, rtol, atol, init)


def _parameter_value(r: Reader, value: object, key: str, par: ModelParameter) -> float:
    return r.quantity(value, key, par.unit, what=f"parameter {par.name} [{par.unit}]")


def _parameters(r: Reader, data: object, model: ModelInfo) -> dict[str, float]:
    t = r.table(data, "parameters", None)
    values = {}
    for name, value in t.items():
        key = _join("parameters", name)
        if name not in model.parameters:
            raise r.error(
                key,
                f"the model {model.name!r} has no parameter {name!r}"
                f"{_did_you_mean(name, model.parameters)}",
                "a parameter of the model",
            )
        values[name] = _parameter_value(r, value, key, model.parameters[name])
    return values


_VARIANT_META = ("label", "description")


def _variants(
    r: Reader, data: object, base: dict[str, float], model: ModelInfo
) -> tuple[Variant, ...]:
    if data is None:
        data = {"default": {}}
    t = r.table(data, "variants", None, what="a table of variants")
    if not t:
        raise r.error("variants", "no variant is defined", "at least one [variants.NAME] table")
    variants = []
    for name, body in t.items():
        key = _join("variants", name)
        problem = name_problem(name)
        if problem is not None:
            # The name becomes the folder of the variant's files under --out.
            raise r.error(
                key,
                f"the variant name {name!r} cannot name an output folder: {problem}",
                "a name of letters, digits, '_', '-' and inner dots (at most 64), "
                "such as table1 or design-2.5",
            )
        b = r.table(body, key, None, what="a table of parameter values")
        params = dict(base)
        overrides = []
        for pname, value in b.items():
            if pname in _VARIANT_META:
                continue
            pkey = _join(key, pname)
            if pname not in model.parameters:
                raise r.error(
                    pkey,
                    f"the model {model.name!r} has no parameter {pname!r}"
                    f"{_did_you_mean(pname, [*model.parameters, *_VARIANT_META])}",
                    f"a parameter of the model, or one of {', '.join(_VARIANT_META)}",
                )
            params[pname] = _parameter_value(r, value, pkey, model.parameters[pname])
            overrides.append(pname)
        variants.append(
            Variant(
                name=name,
                label=r.text(b["label"], _join(key, "label")) if "label" in b else name,
                parameters=MappingProxyType(params),
                overrides=tuple(overrides),
                description=(
                    r.text(b["description"], _join(key, "description"))
                    if "description" in b
                    else ""
                ),
            )
        )
    for pname, par in model.parameters.items():
        missing = [v.name for v in variants if pname not in v.parameters]
        if missing:
            raise r.error(
                _join("parameters", pname),
                f"the model parameter {pname} [{par.unit}] has no value"
                + (f" (variant {', '.join(missing)})" if len(missing) < len(variants) else ""),
                "a value in [parameters] or in every variant",
            )
    _check_domains(r, variants, model)
    return tuple(variants)


def _check_domains(r: Reader, variants: list[Variant], model: ModelInfo) -> None:
    """Every variant's values inside the domains the model declares, checked before any
    simulation; the error names the key the value came from (the variant's entry, or
    [parameters] where the variant keeps the common value)."""
    for v in variants:
        for pname, value in v.parameters.items():
            par = model.parameters[pname]
            problem = domain_problem(
                pname,
                value,
                par.domain,
                unit=par.unit,
                component=par.component,
                description=par.description,
            )
            if not problem:
                continue
            if pname in v.overrides:
                where = _join("variants", v.name)
                raise r.error(
                    _join(where, pname), f"{problem}. Change it in the case file's [{where}]"
                )
            also = f" (or override it in [{_join('variants', v.name)}], which uses it)"
            raise r.error(
                _join("parameters", pname),
                f"{problem}. Change it in the case file's [parameters]"
                + (also if len(variants) > 1 else ""),
            )


_SOURCES = ("points", "steps", "csv", "value")
_SIGNAL_KEYS = (
    *_SOURCES,
    *("initial", "unit", "filter", "label", "time_column", "value_column", "sampled"),
)


def _duty_cycle(r: Reader, data: object, model: ModelInfo) -> tuple[DutyCycleSignal, ...]:
    t = r.table(data, "duty_cycle", None, what="a table of reference signals")
    if not t:
        raise r.error(
            "duty_cycle", "no reference signal is given", "one [duty_cycle.VARIABLE] table"
        )
    return tuple(_signal(r, var, body, model) for var, body in t.items())


def _signal(r: Reader, var: str, body: object, model: ModelInfo) -> DutyCycleSignal:
    key = _join("duty_cycle", var)
    r.known_variable(var, key, model)
    b = r.table(body, key, _SIGNAL_KEYS)
    given = [s for s in _SOURCES if s in b]
    if len(given) != 1:
        problem = "no source is given" if not given else f"several sources ({', '.join(given)})"
        raise r.error(key, problem, f"exactly one of {', '.join(_SOURCES)}")
    source = given[0]
    model_unit = model.variables[var].unit
    unit = r.unit(b["unit"], _join(key, "unit"), model_unit) if "unit" in b else model_unit

    def value(v: object, k: str) -> float:
        return r.quantity(v, k, model_unit, number_unit=unit, what=f"a value of {var}")

    if source != "csv":
        for extra in ("time_column", "value_column", "sampled"):
            if extra in b:
                raise r.error(_join(key, extra), "only used with csv", f"no {extra} without csv")
    if "initial" in b and source != "steps":
        raise r.error(_join(key, "initial"), "only used with steps", "no initial without steps")
    times: tuple[float, ...] = ()
    values: tuple[float, ...] = ()
    csv_path: Path | None = None
    column = ""
    sampled = r.flag(b["sampled"], _join(key, "sampled")) if "sampled" in b else None
    if source == "value":
        values = (value(b["value"], _join(key, "value")),)
        source = "constant"
    elif source in ("points", "steps"):
        times, values = _pairs(r, b[source], _join(key, source), value, source)
    else:
        csv_path, column, times, values = _csv(r, b, key, model_unit, unit, sampled)
    initial = value(b["initial"], _join(key, "initial")) if "initial" in b else 0.0
    flt = _filter(r, b["filter"], _join(key, "filter")) if "filter" in b else None
    label = r.text(b["label"], _join(key, "label")) if "label" in b else var
    return DutyCycleSignal(
        variable=var,
        source=source,
        times=times,
        values=values,
        unit=model_unit,
        initial=initial,
        filter=flt,
        csv=csv_path,
        column=column,
        label=label,
        sampled=sampled,
    )


def _pairs(
    r: Reader, data: object, key: str, value: Callable[[object, str], float], source: str
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    shape = "an array of [time, value] pairs, times strictly increasing"
    if not isinstance(data, list) or not data:
        raise r.error(key, f"got {_kind(data)}" if data != [] else "empty", shape)
    times: list[float] = []
    values: list[float] = []
    for i, pair in enumerate(data):
        k = f"{key}[{i}]"
        if not isinstance(pair, list) or len(pair) != 2:
            raise r.error(k, f"got {pair!r}", f"a pair [time, value] ({shape})")
        t = r.time(pair[0], f"{k}[0]")
        if times and t <= times[-1]:
            raise r.error(
                f"{k}[0]",
                f"time {t:g} s does not follow {times[-1]:g} s",
                f"times strictly increasing in {source}",
            )
        times.append(t)
        values.append(value(pair[1], f"{k}[1]"))
    return tuple(times), tuple(values)


def _csv(
    r: Reader, b: dict[str, Any], key: str, model_unit: str, unit: str, sampled: bool | None
) -> tuple[Path, str, tuple[float, ...], tuple[float, ...]]:
    from backsim.library.signals import TableError, TableTooLarge

    ref = r.text(b["csv"], _join(key, "csv"), "a path to a CSV file, relative to the case file")
    path = (r.path.parent / ref).resolve()
    for k in ("time_column", "value_column"):
        if k not in b:
            raise r.error(_join(key, k), "missing", f"the header of the CSV column ({k} with csv)")
    time_column = r.text(b["time_column"], _join(key, "time_column"))
    value_column = r.text(b["value_column"], _join(key, "value_column"))
    try:
        table = Table.from_csv(path, time_column, value_column, unit, sampled=sampled)
    except TableTooLarge as exc:  # checked before the rows are parsed: nothing allocated
        raise r.error(
            _join(key, "csv"),
            str(exc),
            f"a table of at most {exc.limit:,} points (this machine's memory)",
        ) from None
    except (TableError, ValueError) as exc:
        raise r.error(
            _join(key, "csv"), str(exc), "a CSV file with a header row naming both columns"
        ) from None
    if len(table.times) < 2:
        raise r.error(
            _join(key, "csv"),
            f"{path}: one data row (t = {table.times[0]:g} s); a truncated file?",
            "a CSV file with at least two rows, or value = ... for a constant reference",
        )
    # Table.from_csv gives SI base units; express them in the model's unit.
    scale = 1.0 / to_si(1.0, model_unit)
    values = table.values if scale == 1.0 else tuple([v * scale for v in table.values])
    return path, table.column, table.times, values


def _filter(r: Reader, data: object, key: str) -> FilterSpec:
    t = r.table(data, key, ("kind", "order", "f_cut", "normalized"), ("order", "f_cut"))
    kind = t.get("kind", "CriticalDamping")
    try:
        kind = canonical_kind(kind)
    except ValueError:
        raise r.error(
            _join(key, "kind"),
            f"got {kind!r}{_did_you_mean(str(kind), KINDS)}",
            f"one of {', '.join(KINDS)}",
        ) from None
    order = r.integer(t["order"], _join(key, "order"), 1, MAX_FILTER_ORDER)
    f_cut = r.quantity(
        t["f_cut"], _join(key, "f_cut"), "Hz", what="a cut-off frequency", positive=True
    )
    normalized = r.flag(t.get("normalized", True), _join(key, "normalized"))
    return FilterSpec(kind, order, f_cut, normalized)


def _check_free(
    r: Reader, free: tuple[str, ...], duty: tuple[DutyCycleSignal, ...], model: ModelInfo
) -> None:
    prescribed = {s.variable for s in duty}
    for i, name in enumerate(free):
        key = f"model.free[{i}]"
        if model.variables[name].causality != "input":
            inputs = ", ".join(model.inputs) or "none"
            raise r.error(
                key, f"{name} is not an input of the model", f"an input (the inputs: {inputs})"
            )
        if name in prescribed:
            raise r.error(
                key,
                f"{name} is also prescribed by [duty_cycle.{name}]",
                "an input either prescribed or freed, not both",
            )
        if name in free[:i]:
            raise r.error(key, f"{name} is listed twice", "each input once")
    for name in model.inputs:
        if name not in prescribed and name not in free:
            raise r.error(
                "model.free",
                f"the input {name} is neither prescribed in [duty_cycle] nor freed",
                f"{name} in model.free (computed by the inverse) or a [duty_cycle.{name}] table",
            )


def _phases(r: Reader, data: object, sim: SimulationSpec) -> tuple[Phase, ...]:
    t = r.table(data, "phases", None, what="a table of phases")
    phases = []
    shape = "[start, end] or {start = ..., end = ..., label = ...} (times in s)"
    for name, body in t.items():
        key = _join("phases", name)
        if isinstance(body, list):
            if len(body) != 2:
                raise r.error(key, f"got {len(body)} entries", shape)
            start = r.time(body[0], f"{key}[0]")
            end = r.time(body[1], f"{key}[1]")
            label, kstart, kend = name, f"{key}[0]", f"{key}[1]"
        else:
            b = r.table(body, key, ("start", "end", "label"), ("start", "end"), what=shape)
            kstart, kend = _join(key, "start"), _join(key, "end")
            start, end = r.time(b["start"], kstart), r.time(b["end"], kend)
            label = r.text(b["label"], _join(key, "label")) if "label" in b else name
        interval = f"[{sim.t_start:g}, {sim.t_end:g}] s"
        eps = 1e-12 * max(1.0, abs(sim.t_end))
        if start < sim.t_start - eps:
            raise r.error(
                kstart,
                f"{start:g} s is before the simulated interval {interval}",
                f"a start within {interval}",
            )
        if end > sim.t_end + eps:
            raise r.error(
                kend,
                f"{end:g} s is after the simulated interval {interval}",
                f"an end within {interval}",
            )
        if not end > start:
            raise r.error(kend, f"{end:g} s is not after the start ({start:g} s)", "end > start")
        phases.append(Phase(name, start, end, label))
    return tuple(phases)


def _bound(r: Reader, value: object, key: str, var: ModelVariable, model: ModelInfo) -> float | str:
    if isinstance(value, str) and value.strip() in model.parameters:
        par = model.parameters[value.strip()]
        if _unit(par.unit).dimensionality != _unit(var.unit).dimensionality:
            raise r.error(
                key,
                f"parameter {par.name} is in {par.unit}, but {var.name} is in {var.unit}",
                f"a parameter with the dimension of {var.unit}",
            )
        return par.name
    return r.quantity(
        value, key, var.unit, what=f"a bound of {var.name} [{var.unit}] or a parameter name"
    )


def _limits(
    r: Reader, data: object, model: ModelInfo, variants: tuple[Variant, ...]
) -> tuple[Limit, ...]:
    t = r.table(data, "limits", None, what="a table of limits")
    limits = []
    for name, body in t.items():
        key = _join("limits", name)
        r.known_variable(name, key, model)
        var = model.variables[name]
        b = r.table(body, key, ("lower", "upper", "label"), what="a table {lower, upper, label}")
        if "lower" not in b and "upper" not in b:
            raise r.error(key, "neither lower nor upper is given", "lower, upper or both")
        lower = _bound(r, b["lower"], _join(key, "lower"), var, model) if "lower" in b else None
        upper = _bound(r, b["upper"], _join(key, "upper"), var, model) if "upper" in b else None
        for v in variants:
            lo = v.parameters[lower] if isinstance(lower, str) else lower
            hi = v.parameters[upper] if isinstance(upper, str) else upper
            if lo is not None and hi is not None and lo > hi:
                where = (
                    f" in variant {v.name}"
                    if isinstance(lower, str) or isinstance(upper, str)
                    else ""
                )
                raise r.error(
                    _join(key, "upper"),
                    f"upper {hi:g} is below lower {lo:g}{where}",
                    "lower <= upper",
                )
        label = r.text(b["label"], _join(key, "label")) if "label" in b else ""
        limits.append(Limit(name, lower, upper, label))
    return tuple(limits)


def _energy_variable(r: Reader, value: object, key: str, model: ModelInfo) -> str:
    name = r.variable(value, key, model)
    unit = model.variables[name].unit
    if _unit(unit).dimensionality != _unit("J").dimensionality:
        raise r.error(
            key, f"{name} is in {unit}, not an energy", "a cumulated energy variable (in J)"
        )
    return name


def _report(
    r: Reader,
    data: object,
    model: ModelInfo,
    variants: tuple[Variant, ...],
    free: tuple[str, ...],
) -> ReportSpec:
    allowed = ("energy_in", "energy_mech", "losses", "baseline", "display_units", "peaks")
    t = r.table(data, "report", allowed, ("energy_in",))
    energy_in = _energy_variable(r, t["energy_in"], "report.energy_in", model)
    mech = (
        _energy_variable(r, t["energy_mech"], "report.energy_mech", model)
        if "energy_mech" in t
        else None
    )
    losses = {}
    for kind, var in r.table(t.get("losses", {}), "report.losses", None).items():
        losses[kind] = _energy_variable(r, var, _join("report.losses", kind), model)
    names = [v.name for v in variants]
    baseline = names[0]
    if "baseline" in t:
        baseline = r.text(t["baseline"], "report.baseline")
        if baseline not in names:
            raise r.error(
                "report.baseline",
                f"there is no variant {baseline!r}{_did_you_mean(baseline, names)}",
                f"one of {', '.join(names)}",
            )
    display = {}
    for var, unit in r.table(t.get("display_units", {}), "report.display_units", None).items():
        key = _join("report.display_units", var)
        r.known_variable(var, key, model)
        display[var] = r.unit(unit, key, model.variables[var].unit)
    if "peaks" in t:
        peaks = r.variables(t["peaks"], "report.peaks", model)
    else:
        peaks = tuple(dict.fromkeys([*model.states, *free]))
    return ReportSpec(
        energy_in=energy_in,
        energy_mech=mech,
        losses=MappingProxyType(losses),
        baseline=baseline,
        display_units=MappingProxyType(display),
        peaks=peaks,
    )


def _figures(
    r: Reader,
    data: object,
    model: ModelInfo,
    duty: tuple[DutyCycleSignal, ...],
    report: ReportSpec,
) -> FigureSpec:
    default_energies: list[tuple[str, ...]] = [(report.energy_in,)]
    if report.energy_mech is not None:
        default_energies.append((report.energy_mech,))
    if data is None:
        return FigureSpec(
            duty_cycle=tuple(s.variable for s in duty), energies=tuple(default_energies)
        )
    allowed = ("duty_cycle", "valve", "pressures", "energies", "friction")
    t = r.table(data, "figures", allowed)
    duty_vars = (
        r.variables(t["duty_cycle"], "figures.duty_cycle", model)
        if "duty_cycle" in t
        else tuple(s.variable for s in duty)
    )
    valve = r.variable(t["valve"], "figures.valve", model) if "valve" in t else None
    pressures = r.variables(t["pressures"], "figures.pressures", model) if "pressures" in t else ()
    energies = tuple(default_energies)
    if "energies" in t:
        if not isinstance(t["energies"], list):
            raise r.error(
                "figures.energies", f"got {_kind(t['energies'])}", 'an array such as ["E_in"]'
            )
        curves = []
        for i, item in enumerate(t["energies"]):
            k = f"figures.energies[{i}]"
            text = r.text(item, k, 'a variable or a sum such as "E_mech + E_friction"')
            curves.append(tuple(_energy_variable(r, p.strip(), k, model) for p in text.split("+")))
        energies = tuple(curves)
    friction = None
    if "friction" in t:
        key = "figures.friction"
        f = r.table(
            t["friction"],
            key,
            ("force", "velocity", "v_max", "duration", "points"),
            ("force", "velocity", "v_max"),
        )
        velocity = r.variable(f["velocity"], _join(key, "velocity"), model)
        friction = FrictionSweep(
            force=r.variable(f["force"], _join(key, "force"), model),
            velocity=velocity,
            v_max=r.quantity(
                f["v_max"], _join(key, "v_max"), model.variables[velocity].unit, positive=True
            ),
            duration=r.time(f.get("duration", 1.0), _join(key, "duration"), positive=True),
            points=r.integer(f.get("points", 801), _join(key, "points"), 11, MAX_FIGURE_POINTS),
        )
    return FigureSpec(duty_vars, valve, pressures, energies, friction)
