"""Variables and parameters of a component.

A :class:`Variable` is an unknown function of time with a start value, a unit, a nominal
value and optional physical limits. Its k-th time derivative is written ``der(x, k)``.
A :class:`Parameter` is a constant whose value can change between simulation runs without
rebuilding the model. It may declare its :class:`Domain`, the values for which the model
is physics (a mass > 0, an area ratio in (0, 1]); a run with a value outside is refused
before it starts, naming the parameter and its component.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, TypedDict

import casadi as ca

from backsim.model.errors import ModelError, ModelTypeError
from backsim.model.expr import Expr

__all__ = [
    "Variable",
    "Parameter",
    "ParameterAttributes",
    "Domain",
    "POSITIVE",
    "NON_NEGATIVE",
    "FRACTION",
    "domain_problem",
    "der",
    "Causality",
    "StateSelect",
    "VARIABLE_KINDS",
]

Causality = Literal["internal", "input", "output"]
StateSelect = Literal["default", "prefer", "avoid"]
#: Connector roles: an ordinary variable, a potential (across) or a flow (through) variable.
VARIABLE_KINDS = ("plain", "potential", "flow")


class ParameterAttributes(TypedDict, total=False):
    """What a parameter may declare beside its name and value (:class:`Parameter`)."""

    unit: str
    description: str
    domain: Domain | None


class Variable(Expr):
    """An unknown of the model (a function of time).

    Parameters
    ----------
    name:
        Local name inside its component (the hierarchical name is built by the model).
    start:
        Start value: the initial value if ``fixed`` and the first guess otherwise.
    unit:
        Unit string in SI (``"Pa"``, ``"m3/s"``); metadata for tables and checks.
    nominal:
        Typical magnitude, used to scale Newton steps and the state selection.
    min, max:
        Physical limits, a number or a :class:`Parameter` (the limit then follows the
        parameter's run-time value). They are not enforced; every violation is reported.
    fixed:
        Whether ``start`` is an initial condition (else steady state or solved).
    state_select:
        ``"prefer"`` or ``"avoid"`` to steer the dummy-derivative state selection.
    causality:
        ``"input"`` or ``"output"`` for signal connectors; ``"internal"`` otherwise.
    kind:
        ``"potential"`` or ``"flow"`` inside a physical connector, ``"plain"`` otherwise.
    """

    __slots__ = (
        "_ders",
        "causality",
        "description",
        "fixed",
        "kind",
        "max",
        "min",
        "name",
        "nominal",
        "owner",
        "start",
        "state_select",
        "unit",
    )

    def __init__(
        self,
        name: str,
        *,
        start: float = 0.0,
        unit: str = "",
        nominal: float | None = None,
        min: float | Parameter | None = None,
        max: float | Parameter | None = None,
        fixed: bool = False,
        state_select: StateSelect = "default",
        causality: Causality = "internal",
        kind: str = "plain",
        description: str = "",
    ):
        _check_quantity_name(name)
        if kind not in VARIABLE_KINDS:
            raise ModelError(f"variable {name!r}: kind must be one of {VARIABLE_KINDS}")
        if state_select not in ("default", "prefer", "avoid"):
            raise ModelError(f"variable {name!r}: state_select must be default/prefer/avoid")
        for label, value in (("start", start), ("nominal", nominal), ("min", min), ("max", max)):
            if isinstance(value, Parameter):
                continue
            if value is not None and not math.isfinite(float(value)):
                raise ModelError(f"variable {name!r}: {label} must be a finite number")
        lo = min.value if isinstance(min, Parameter) else min
        hi = max.value if isinstance(max, Parameter) else max
        if lo is not None and hi is not None and lo > hi:
            raise ModelError(f"variable {name!r}: min {lo} is above max {hi}")
        if nominal is not None and nominal <= 0:
            raise ModelError(f"variable {name!r}: nominal must be positive")
        super().__init__(ca.SX.sym(name), None)
        self.origin = (self, 0)
        self.name = name
        self.start = float(start)
        self.unit = unit
        self.nominal = float(nominal) if nominal is not None else _default_nominal(start)
        self.min = min if min is None or isinstance(min, Parameter) else float(min)
        self.max = max if max is None or isinstance(max, Parameter) else float(max)
        self.fixed = bool(fixed)
        self.state_select = state_select
        self.causality = causality
        self.kind = kind
        self.description = description
        #: Component that declared the variable (set by Component).
        self.owner: object | None = None
        self._ders: list[ca.SX] = [self.sx]

    def derivative_symbol(self, order: int) -> ca.SX:
        """The symbol of the ``order``-th time derivative (created on first use)."""
        while len(self._ders) <= order:
            k = len(self._ders)
            self._ders.append(ca.SX.sym(f"der({self.name},{k})" if k > 1 else f"der({self.name})"))
        return self._ders[order]

    @property
    def max_order(self) -> int:
        """Highest derivative order written so far."""
        return len(self._ders) - 1

    def __repr__(self) -> str:
        return f"Variable({self.name!r})"


@dataclass(frozen=True)
class Domain:
    """The admissible values of a parameter: an interval whose ends may be open or closed.

    ``min`` and ``max`` are in the parameter's unit (SI); None leaves that side unbounded.
    ``min_open`` / ``max_open`` exclude the end itself: ``Domain(0, min_open=True)`` is
    ``> 0``, ``Domain(0)`` is ``>= 0``, ``Domain(0, 1, min_open=True)`` is ``(0, 1]``.
    See :data:`POSITIVE`, :data:`NON_NEGATIVE` and :data:`FRACTION` for the usual ones.
    """

    min: float | None = None
    max: float | None = None
    min_open: bool = False
    max_open: bool = False

    def __post_init__(self) -> None:
        for label, end in (("min", self.min), ("max", self.max)):
            if end is not None:
                if isinstance(end, bool) or not isinstance(end, (int, float)):
                    raise ModelError(f"domain: {label} must be a number or None, got {end!r}")
                if not math.isfinite(end):
                    raise ModelError(f"domain: {label} must be finite (None: unbounded)")
                object.__setattr__(self, label, float(end))
        if (self.min is None and self.min_open) or (self.max is None and self.max_open):
            raise ModelError("domain: an open end needs its bound (min_open with min, ...)")
        lo, hi = self.min, self.max
        if lo is not None and hi is not None:
            if lo > hi or (lo == hi and (self.min_open or self.max_open)):
                raise ModelError(f"domain: {self.describe()} holds no value")

    def contains(self, value: float) -> bool:
        """Whether ``value`` [the parameter's unit] is admissible (NaN never is)."""
        if math.isnan(value):
            return False
        if self.min is not None:
            if value < self.min or (self.min_open and value == self.min):
                return False
        if self.max is not None:
            if value > self.max or (self.max_open and value == self.max):
                return False
        return True

    def intersect(self, other: Domain) -> Domain:
        """The values admissible in both (raises ValueError if there are none)."""
        lo, lo_open = _tighter(self.min, self.min_open, other.min, other.min_open, lower=True)
        hi, hi_open = _tighter(self.max, self.max_open, other.max, other.max_open, lower=False)
        return Domain(lo, hi, lo_open, hi_open)

    def describe(self, unit: str = "") -> str:
        """``"> 0 kg"``, ``">= 0 N"``, ``"in (0, 1]"``, ``"in [0, 0.8] m"``: what a value
        must be, for messages (``unit``: the parameter's, left out if dimensionless)."""
        u = f" {unit}" if unit and unit != "1" else ""
        if self.min is not None and self.max is not None:
            left, right = "(" if self.min_open else "[", ")" if self.max_open else "]"
            return f"in {left}{self.min:g}, {self.max:g}{right}{u}"
        if self.min is not None:
            return f"{'>' if self.min_open else '>='} {self.min:g}{u}"
        if self.max is not None:
            return f"{'<' if self.max_open else '<='} {self.max:g}{u}"
        return "any number"


#: Strictly positive: masses, areas, volumes, bulk moduli, stiffnesses, lengths.
POSITIVE = Domain(0.0, min_open=True)
#: Zero or positive: friction and damping coefficients, leakage, absolute pressures.
NON_NEGATIVE = Domain(0.0)
#: A ratio in (0, 1]: a fraction that must not vanish (an area ratio).
FRACTION = Domain(0.0, 1.0, min_open=True)


def _tighter(
    a: float | None, a_open: bool, b: float | None, b_open: bool, lower: bool
) -> tuple[float | None, bool]:
    """The tighter of two bounds on one side (``lower``: the larger minimum, else the
    smaller maximum); at equal bounds an open end wins."""
    if a is None:
        return b, b_open
    if b is None:
        return a, a_open
    if a == b:
        return a, a_open or b_open
    return (a, a_open) if (a > b) == lower else (b, b_open)


def domain_problem(
    name: str,
    value: float,
    domain: Domain | None,
    *,
    unit: str = "",
    component: str = "",
    description: str = "",
) -> str:
    """Empty if ``value`` lies in ``domain`` (None: anything goes), else the sentence
    ``"parameter 'm' of component 'mass' (moving mass) is -50 kg; it must be > 0 kg"``.

    ``name`` is the parameter's local or hierarchical name, ``value`` in ``unit`` (the
    parameter's, SI), ``component`` the path of the component that declares it (empty:
    the model itself).
    """
    if domain is None or domain.contains(value):
        return ""
    local = name[len(component) + 1 :] if component and name.startswith(component + ".") else name
    owner = f"of component {component!r}" if component else "of the model"
    what = f" ({description})" if description else ""
    return (
        f"parameter {local!r} {owner}{what} is {_amount(value, unit)}; "
        f"it must be {domain.describe(unit)}"
    )


def _amount(value: float, unit: str) -> str:
    """``"-50 kg"``; a dimensionless value without its unit ``"1"``."""
    return f"{value:g} {unit}" if unit and unit != "1" else f"{value:g}"


class Parameter(Expr):
    """A constant of the model, changeable at run time without rebuilding.

    ``value`` is in SI units (the unit string is metadata for tables and messages).
    ``domain``: the admissible values (:class:`Domain`, None: any finite number); the
    value itself must lie in it, and a run with a value outside it is refused.
    """

    __slots__ = ("description", "domain", "name", "owner", "unit", "value")

    def __init__(
        self,
        name: str,
        value: float,
        *,
        unit: str = "",
        description: str = "",
        domain: Domain | None = None,
    ):
        _check_quantity_name(name)
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ModelError(f"parameter {name!r}: value {value!r} is not a number") from None
        if not math.isfinite(value):
            raise ModelError(f"parameter {name!r}: value must be finite, got {value}")
        if domain is not None and not isinstance(domain, Domain):
            raise ModelTypeError(f"parameter {name!r}: domain must be a Domain, got {domain!r}")
        super().__init__(ca.SX.sym(name), None)
        self.name = name
        self.value = value
        self.unit = unit
        self.description = description
        self.domain: Domain | None = None
        self.owner: object | None = None
        if domain is not None:
            self.restrict(domain)

    def restrict(self, domain: Domain) -> None:
        """Admit only the values also in ``domain`` (a component that uses a parameter
        of an enclosing one adds its own requirement: a mass must be > 0).

        Raises ValueError if the value is outside, or if no value is left.
        """
        before = self.domain
        try:
            joint = domain if before is None else before.intersect(domain)
        except ValueError:
            assert before is not None
            raise ModelError(
                f"parameter {self.name!r}: no value is both {before.describe(self.unit)} "
                f"and {domain.describe(self.unit)}"
            ) from None
        if not joint.contains(self.value):
            raise ModelError(
                f"parameter {self.name!r}: its value {_amount(self.value, self.unit)} is "
                f"outside its domain; it must be {joint.describe(self.unit)}"
            )
        self.domain = joint

    def __repr__(self) -> str:
        return f"Parameter({self.name!r}, {self.value})"


def der(x: Expr, order: int = 1) -> Expr:
    """The ``order``-th time derivative of a variable (or of a derivative of one).

    ``der(x)`` is dx/dt; ``der(x, 2)`` and ``der(der(x))`` are d2x/dt2.
    """
    if not isinstance(order, int) or order < 1:
        raise ModelError(f"der(): order must be a positive integer, got {order!r}")
    origin = x.origin if isinstance(x, Expr) else None
    if origin is None:
        raise ModelTypeError(
            f"der() takes a variable or a derivative of one, not the expression {x}; "
            "introduce a variable v with the equation v == (expression) and write der(v)"
        )
    var, k = origin
    return Expr(var.derivative_symbol(k + order), (var, k + order))


def _default_nominal(start: float) -> float:
    return abs(start) if start != 0 else 1.0


def check_name(name: str) -> None:
    if not isinstance(name, str) or not name.isidentifier():
        raise ModelError(f"{name!r} is not a valid name: use letters, digits and underscores")
    if name.startswith("__"):
        raise ModelError(f"{name!r}: names starting with '__' are reserved for the compiler")


def _check_quantity_name(name: str) -> None:
    check_name(name)
    if name == "time":
        raise ModelError("'time' is reserved for simulation time (backsim.time): rename it")
