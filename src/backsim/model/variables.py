"""Variables and parameters of a component.

A :class:`Variable` is an unknown function of time with a start value, a unit, a nominal
value and optional physical limits. Its k-th time derivative is written ``der(x, k)``.
A :class:`Parameter` is a constant whose value can change between simulation runs without
rebuilding the model.
"""

from __future__ import annotations

import math
from typing import Literal

import casadi as ca

from backsim.model.expr import Expr

__all__ = ["Variable", "Parameter", "der", "Causality", "StateSelect", "VARIABLE_KINDS"]

Causality = Literal["internal", "input", "output"]
StateSelect = Literal["default", "prefer", "avoid"]
#: Connector roles: an ordinary variable, a potential (across) or a flow (through) variable.
VARIABLE_KINDS = ("plain", "potential", "flow")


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
            raise ValueError(f"variable {name!r}: kind must be one of {VARIABLE_KINDS}")
        if state_select not in ("default", "prefer", "avoid"):
            raise ValueError(f"variable {name!r}: state_select must be default/prefer/avoid")
        for label, value in (("start", start), ("nominal", nominal), ("min", min), ("max", max)):
            if isinstance(value, Parameter):
                continue
            if value is not None and not math.isfinite(float(value)):
                raise ValueError(f"variable {name!r}: {label} must be a finite number")
        lo = min.value if isinstance(min, Parameter) else min
        hi = max.value if isinstance(max, Parameter) else max
        if lo is not None and hi is not None and lo > hi:
            raise ValueError(f"variable {name!r}: min {lo} is above max {hi}")
        if nominal is not None and nominal <= 0:
            raise ValueError(f"variable {name!r}: nominal must be positive")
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


class Parameter(Expr):
    """A constant of the model, changeable at run time without rebuilding.

    ``value`` is in SI units (the unit string is metadata for tables and messages).
    """

    __slots__ = ("description", "name", "owner", "unit", "value")

    def __init__(self, name: str, value: float, *, unit: str = "", description: str = ""):
        _check_quantity_name(name)
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"parameter {name!r}: value {value!r} is not a number") from None
        if not math.isfinite(value):
            raise ValueError(f"parameter {name!r}: value must be finite, got {value}")
        super().__init__(ca.SX.sym(name), None)
        self.name = name
        self.value = value
        self.unit = unit
        self.description = description
        self.owner: object | None = None

    def __repr__(self) -> str:
        return f"Parameter({self.name!r}, {self.value})"


def der(x: Expr, order: int = 1) -> Expr:
    """The ``order``-th time derivative of a variable (or of a derivative of one).

    ``der(x)`` is dx/dt; ``der(x, 2)`` and ``der(der(x))`` are d2x/dt2.
    """
    if not isinstance(order, int) or order < 1:
        raise ValueError(f"der(): order must be a positive integer, got {order!r}")
    origin = x.origin if isinstance(x, Expr) else None
    if origin is None:
        raise TypeError(
            f"der() takes a variable or a derivative of one, not the expression {x}; "
            "introduce a variable v with the equation v == (expression) and write der(v)"
        )
    var, k = origin
    return Expr(var.derivative_symbol(k + order), (var, k + order))


def _default_nominal(start: float) -> float:
    return abs(start) if start != 0 else 1.0


def _check_name(name: str) -> None:
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"{name!r} is not a valid name: use letters, digits and underscores")
    if name.startswith("__"):
        raise ValueError(f"{name!r}: names starting with '__' are reserved for the compiler")


def _check_quantity_name(name: str) -> None:
    _check_name(name)
    if name == "time":
        raise ValueError("'time' is reserved for simulation time (backsim.time): rename it")
