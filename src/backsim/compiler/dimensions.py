"""Check after flattening: every unit read, every equation dimensionally consistent.

Runs on the flat model (after ``flatten``, before ``aliases``, so that each equation is
the one the user wrote). Each variable's and parameter's unit string is read with
:func:`backsim.units.parse_unit` (Modelica spellings: ``"Ohm"``, ``"N.m"``, ``"rad/s"``,
``"V.s/rad"``, ``"kg.m^2"``); ``""`` means *not declared* and is not checked (a wildcard,
as in Modelica), so a model without units still builds. Then the residual ``lhs - rhs`` of
each equation is walked bottom up through its CasADi graph, each shared node once, with
the dimensions (:class:`~backsim.compiler.physical_dimension.Dimension`):

=================================  ====================================================
``x``, ``der(x, k)``               the unit of ``x``, per s^k (a known signal: the unit
                                   of the variable it drives)
a parameter                        its unit
``time``                           s
a number                           none as a factor; any in a sum or comparison
                                   (``x == 0``, ``v - 1e-3``)
``+ - min max hypot fmod``         operands of one dimension, kept
``< <= == !=``, ``atan2``          operands of one dimension; none
``* /``, ``1/x``, ``sq``           multiplied, divided, squared
``sqrt``, ``x**c`` (c a number)    powers halved, scaled by c (exact fractions)
``exp log sin cos tan atan         an argument without dimension; none
tanh ...``
``abs floor ceil if_else``         kept (``if_else``: of its branches)
``sign``, logic                    none
=================================  ====================================================

Two readings keep empirical laws and models without units building. Inside the argument
of ``exp``, ``log``, ``sin``, ... (and in a symbolic exponent) a numeric coefficient is
read as carrying the unit that makes the argument a pure number, as Modelica tools infer
the unit of a literal: ``exp(-0.4 - 2e-7*p)`` of paper eq. 21 (2e-7 in 1/Pa) and
``sin(2*pi*50*time)`` pass, ``exp(x)`` with x in m and ``sin(w*time)`` with w in 1/m do
not. And a term of time and numbers alone (no declared unit in it) stands as such an
argument and never clashes with another such term: ``cos(time)`` and ``der(x) == -3*time
- time**2`` with x undeclared build, as they did before units were checked; ``x == time``
with x in m does not. An operation not listed,
a power of a quantity with dimension to a symbolic exponent, and anything with an
undeclared unit are *unknown*, which never causes an error.

A mismatch is a :class:`~backsim.compiler.errors.DimensionError` naming the equation,
both dimensions (in SI units, ``kg*m/s^2 (N)``), the term at fault inside a sum and the
declared units of the equation's quantities; a unit that cannot be read is a
:class:`~backsim.compiler.errors.UnitDeclarationError`. ``compile_model(...,
check_units=False)`` skips this check for a legacy model.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from enum import Enum
from fractions import Fraction
from typing import Any

import casadi as ca

from backsim.compiler.errors import DimensionError, UnitDeclarationError
from backsim.compiler.ir import EquationInfo, FlatModel
from backsim.compiler.physical_dimension import NO_DIMENSION, SECOND, Dimension, as_fraction
from backsim.errors import did_you_mean
from backsim.units import UnitError, parse_unit, si_factor

__all__ = ["check_dimensions"]

#: Unit spellings a misspelled unit is compared with, beside the model's own units.
_SPELLINGS = (
    "1", "s", "m", "mm", "kg", "N", "Pa", "bar", "J", "W", "V", "A", "Ohm", "H", "F", "Hz",
    "rad", "rad/s", "rad/s^2", "m/s", "m/s^2", "m^2", "m^3", "m^3/s", "N.m", "N.m/A",
    "N.m/rad", "N.m.s/rad", "N/m", "N.s/m", "kg.m^2", "V.s/rad", "newton", "pascal",
    "joule", "watt", "volt", "ampere", "ohm", "henry", "farad", "radian", "second", "meter",
    "kilogram",
)  # fmt: skip
#: How many mismatched equations a message lists, and quantities per equation.
_SHOWN_EQUATIONS = 5
_SHOWN_QUANTITIES = 8
#: The longest expression quoted in a message.
_SHOWN_TEXT = 80
#: How close a float exponent must be to the fraction it is read as.
_EXPONENT_TOLERANCE = 1e-9

_SKIP = (
    "for a legacy model built in Python, check_units=False (backsim.build, compile_model) "
    "skips the units check (a case file's model must pass it)"
)


class _Free(Enum):
    """A node without one dimension: a number (none as a factor, any in a sum) or
    unknown (an undeclared unit, an operation not known here): never an error."""

    NUMBER = "a number"
    UNKNOWN = "unknown"


@dataclass(frozen=True)
class _Known:
    """A node of one dimension. ``coefficient``: a numeric factor in it could carry a
    unit; ``undeclared``: no declared unit is in it (only time, numbers and functions'
    results). Either lets it stand as the argument of exp, log, sin, ...; two undeclared
    terms never clash (see the module docstring)."""

    dimension: Dimension
    coefficient: bool = False
    undeclared: bool = False

    @property
    def loose(self) -> bool:
        """Whether it may stand where a pure number is needed."""
        return self.dimension.dimensionless or self.coefficient or self.undeclared


#: What the walk knows of a node.
_Value = _Known | _Free
_PURE = _Known(NO_DIMENSION, undeclared=True)


@dataclass(frozen=True)
class _Clash:
    """A mismatch found at one node, in the user's names."""

    text: str


@dataclass(frozen=True)
class _Quantity:
    """A variable or parameter as messages show it (``kind`` empty: time)."""

    name: str
    unit: str
    kind: str = ""
    component: str = ""

    @property
    def where(self) -> str:
        return f"component {self.component}" if self.component else "the system"


def check_dimensions(flat: FlatModel) -> FlatModel:
    """Return ``flat`` unchanged if every declared unit can be read and every equation is
    dimensionally consistent (the rules: the module docstring).

    Raises
    ------
    UnitDeclarationError
        Variables or parameters declare units backsim cannot read; the message names
        each, its component, the unit string and the closest spelling.
    DimensionError
        Equations whose terms have different dimensions; the message names each
        equation, the two dimensions, the term at fault and the declared units.
    """
    quantities, leaves = _leaves(flat)
    walk = _Walk(leaves, quantities)
    clashes = []
    for eq in flat.equations:
        found = walk.value(eq.residual)
        if isinstance(found, _Clash):
            clashes.append((eq, found))
    if clashes:
        raise _mismatch_error(clashes, quantities)
    return flat


def _leaves(flat: FlatModel) -> tuple[dict[str, _Quantity], dict[str, _Value]]:
    """Each symbol's quantity and value by symbol name (``der(x,k)``: the unit of ``x``
    per s^k). Raises :class:`UnitDeclarationError` for every unit that cannot be read."""
    declared = [
        (_Quantity(v.name, v.unit, "variable", v.component), syms)
        for v, syms in zip(flat.variables, flat.symbols, strict=True)
    ] + [
        (_Quantity(p.name, p.unit, "parameter", p.component), (sym,))
        for p, sym in zip(flat.parameters, flat.parameter_symbols, strict=True)
    ]
    quantities = {flat.time.name(): _Quantity("time", "s")}
    leaves: dict[str, _Value] = {flat.time.name(): _Known(SECOND, undeclared=True)}
    unread: list[tuple[_Quantity, UnitError]] = []
    for quantity, symbols in declared:
        dim: Dimension | None = None
        if quantity.unit.strip():
            try:
                dim = Dimension.of(quantity.unit)
                _require_si(quantity.unit)
            except UnitError as err:
                unread.append((quantity, err))
        for k, sym in enumerate(symbols):
            quantities[sym.name()] = quantity
            leaves[sym.name()] = (
                _Free.UNKNOWN if dim is None else _Known(dim / SECOND ** Fraction(k))
            )
    if unread:
        readable = {q.unit.strip() for q, _ in declared} - {q.unit.strip() for q, _ in unread}
        raise _unread_error(unread, readable)
    return quantities, leaves


class _NotSI(UnitError):
    """A readable unit that is not coherent SI (no spelling hint: the unit is known)."""


def _require_si(unit: str) -> None:
    """Refuse a unit that is not coherent SI (``mm``, ``bar``, ``%``, ``rpm``, ``degC``):
    a model's values are in SI, so such a unit would only label an SI number wrongly
    (0.01 m shown as "0.01 mm"). Raises :class:`~backsim.units.UnitError`."""
    factor = si_factor(parse_unit(unit))
    if factor is not None and abs(factor - 1.0) <= 1e-12:
        return
    scale = "an offset" if factor is None else f"the factor {factor:.6g}"
    raise _NotSI(
        unit,
        f"{unit!r} is not a coherent SI unit ({scale} from SI): a model's values are in SI, "
        "so declare the SI unit (m, Pa, 1, rad/s, K) and show another with display_units "
        "(a case's [report]) or result.unit(...)",
    )


def _unread_error(
    unread: list[tuple[_Quantity, UnitError]], readable: Iterable[str]
) -> UnitDeclarationError:
    """The error for the units that cannot be read, each with its closest spelling."""
    spellings = sorted((set(_SPELLINGS) | set(readable)) - {""})
    lines = [f"The model declares {len(unread)} unit(s) that backsim cannot read:"]
    for q, err in unread:
        problem = err.problem.partition("; did you mean")[0]  # closer spellings follow
        hint = "" if isinstance(err, _NotSI) else did_you_mean(q.unit.strip(), spellings)
        lines.append(f"  - {q.kind} {q.name} of {q.where}: unit={q.unit!r}: {problem}{hint}")
    lines.append(
        "  Write a unit as pint spells it, factors joined by '.', '*' or a space and "
        "powers by '^' (N.m, rad/s, V.s/rad, kg.m^2, Ohm, m^3/s; 1 for a pure number), or "
        f'declare none with unit="" (then it is not checked); {_SKIP}.'
    )
    return UnitDeclarationError("\n".join(lines), variables=tuple(q.name for q, _ in unread))


def _mismatch_error(
    clashes: list[tuple[EquationInfo, _Clash]], quantities: Mapping[str, _Quantity]
) -> DimensionError:
    """The error for the equations whose dimensions do not match."""
    lines = [f"Units do not match in {len(clashes)} equation(s):"]
    involved: dict[str, None] = {}
    for eq, clash in clashes[:_SHOWN_EQUATIONS]:
        lines += [f"  - [{eq.description}]", f"    {clash.text}"]
        named = _declared(eq, quantities)
        involved.update(dict.fromkeys(q.name for q in named))
        if named:
            more = ", ..." if len(named) > _SHOWN_QUANTITIES else ""
            shown = ", ".join(
                f"{q.name} [{q.unit.strip() or 'none declared'}]" for q in named[:_SHOWN_QUANTITIES]
            )
            lines.append(f"    declared: {shown}{more}")
    if len(clashes) > _SHOWN_EQUATIONS:
        lines.append(f"  ... and {len(clashes) - _SHOWN_EQUATIONS} more")
    lines.append(
        "  Correct the equation (a derivative or a factor missing?) or the units declared; "
        f'unit="" leaves a quantity unchecked, and {_SKIP}.'
    )
    return DimensionError(
        "\n".join(lines),
        equations=tuple(eq.description for eq, _ in clashes),
        variables=tuple(involved),
    )


def _declared(eq: EquationInfo, quantities: Mapping[str, _Quantity]) -> list[_Quantity]:
    """The variables and parameters of ``eq`` (not time), by name, each once."""
    found = {quantities[s.name()] for s in ca.symvar(eq.residual) if s.name() in quantities}
    return sorted((q for q in found if q.kind), key=lambda q: q.name)


def _text(node: Any) -> str:
    """``node`` as CasADi writes it, outer parentheses dropped, shortened."""
    text = str(node)
    if text.startswith("(") and text.endswith(")") and _balanced(text[1:-1]):
        text = text[1:-1]
    return text if len(text) <= _SHOWN_TEXT else text[: _SHOWN_TEXT - 3] + "..."


def _balanced(text: str) -> bool:
    """Whether the parentheses of ``text`` pair up from left to right."""
    depth = 0
    for c in text:
        depth += {"(": 1, ")": -1}.get(c, 0)
        if depth < 0:
            return False
    return depth == 0


# -- the rules, by CasADi op code of a scalar SX node ----------------------------------
_KEEP = (ca.OP_NEG, ca.OP_FABS, ca.OP_FLOOR, ca.OP_CEIL, ca.OP_LIFT, ca.OP_COPYSIGN)
_MATCH = (ca.OP_ADD, ca.OP_SUB, ca.OP_FMIN, ca.OP_FMAX, ca.OP_HYPOT, ca.OP_FMOD)
_RELATIONS = frozenset({ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE, ca.OP_ATAN2})
_PURE_RESULT = (ca.OP_SIGN, ca.OP_NOT, ca.OP_AND, ca.OP_OR)
#: Functions of a pure number, by op code, with their names for messages.
_OF_NUMBER = {
    ca.OP_EXP: "exp", ca.OP_LOG: "log", ca.OP_EXPM1: "expm1", ca.OP_LOG1P: "log1p",
    ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan", ca.OP_ASIN: "asin",
    ca.OP_ACOS: "acos", ca.OP_ATAN: "atan", ca.OP_SINH: "sinh", ca.OP_COSH: "cosh",
    ca.OP_TANH: "tanh", ca.OP_ASINH: "asinh", ca.OP_ACOSH: "acosh", ca.OP_ATANH: "atanh",
    ca.OP_ERF: "erf", ca.OP_ERFINV: "erfinv",
}  # fmt: skip

#: A rule: the node, its operands and their values -> the node's value, or a clash.
_Rule = Callable[[Any, list[Any], list[_Value]], _Value | _Clash]


def _scaled(value: _Value, power: Fraction) -> _Value:
    """``value`` to the ``power``; a number or unknown stays what it is."""
    if isinstance(value, _Known):
        return dataclasses.replace(value, dimension=value.dimension**power)
    return value


def _with_coefficient(value: _Value) -> _Value:
    """``value`` times a number: the number might carry a unit."""
    if isinstance(value, _Known):
        return dataclasses.replace(value, coefficient=True)
    return value


def _product(a: _Value, b: _Value) -> _Value:
    """The value of ``a*b``."""
    if isinstance(a, _Known) and isinstance(b, _Known):
        return _Known(
            a.dimension * b.dimension,
            coefficient=a.coefficient or b.coefficient,
            undeclared=a.undeclared and b.undeclared,
        )
    if _Free.NUMBER in (a, b):
        return _with_coefficient(b if a is _Free.NUMBER else a)
    return _Free.UNKNOWN


class _Walk:
    """The values of expressions over one flat model, each node computed once."""

    def __init__(self, leaves: Mapping[str, _Value], quantities: Mapping[str, _Quantity]):
        self.leaves = leaves
        self.quantities = quantities
        self.memo: dict[int, _Value] = {}
        self.root = 0
        rules: dict[int, _Rule] = {
            ca.OP_MUL: lambda n, d, v: _product(v[0], v[1]),
            ca.OP_DIV: lambda n, d, v: _product(v[0], _scaled(v[1], Fraction(-1))),
            ca.OP_TWICE: lambda n, d, v: _with_coefficient(v[0]),
            ca.OP_INV: lambda n, d, v: _scaled(v[0], Fraction(-1)),
            ca.OP_SQ: lambda n, d, v: _scaled(v[0], Fraction(2)),
            ca.OP_SQRT: lambda n, d, v: _scaled(v[0], Fraction(1, 2)),
            ca.OP_CONSTPOW: self._power,
            ca.OP_POW: self._power,
            ca.OP_IF_ELSE_ZERO: lambda n, d, v: v[1],
        }
        rules.update({op: lambda n, d, v: v[0] for op in _KEEP})
        rules.update({op: self._match for op in (*_MATCH, *_RELATIONS)})
        rules.update({op: lambda n, d, v: _PURE for op in _PURE_RESULT})
        rules.update({op: self._of_number for op in _OF_NUMBER})
        self.rules = rules

    def value(self, expr: Any) -> _Value | _Clash:
        """The value of the scalar expression ``expr``, or the first clash in it (bottom
        up, without recursion: a deep expression needs no deep stack)."""
        self.root = expr.element_hash()
        memo = self.memo
        stack = [expr]
        while stack:
            node = stack[-1]
            key = node.element_hash()
            if key in memo:
                stack.pop()
            elif node.is_constant():
                memo[key] = _Free.NUMBER
                stack.pop()
            elif node.is_symbolic():
                memo[key] = self.leaves.get(node.name(), _Free.UNKNOWN)
                stack.pop()
            else:
                deps = [node.dep(i) for i in range(node.n_dep())]
                missing = [d for d in deps if d.element_hash() not in memo]
                if missing:
                    stack.extend(missing)
                    continue
                stack.pop()
                rule = self.rules.get(node.op())
                values = [memo[d.element_hash()] for d in deps]
                found = _Free.UNKNOWN if rule is None else rule(node, deps, values)
                if isinstance(found, _Clash):
                    return found
                memo[key] = found
        return memo[self.root]

    # -- the rules that can clash -------------------------------------------------------
    def _match(self, node: Any, deps: list[Any], values: list[_Value]) -> _Value | _Clash:
        """Operands of one dimension (a number or unknown adopts the other's)."""
        a, b = values
        if isinstance(a, _Known) and isinstance(b, _Known):
            if a.dimension != b.dimension and a.undeclared and b.undeclared:
                # Time and numbers alone (a model without units): nothing was declared.
                return _PURE if node.op() in _RELATIONS else _Free.UNKNOWN
            if a.dimension != b.dimension:
                return _Clash(
                    f"{self._where(node)}{_text(deps[0])} is {self._shown(deps[0])}, while "
                    f"{_text(deps[1])} is {self._shown(deps[1])}"
                )
            a = _Known(
                a.dimension,
                coefficient=a.loose and b.loose,
                undeclared=a.undeclared and b.undeclared,
            )
        if node.op() in _RELATIONS:
            return _PURE
        if isinstance(a, _Known) or isinstance(b, _Known):
            return a if isinstance(a, _Known) else b
        return _Free.UNKNOWN if _Free.UNKNOWN in (a, b) else _Free.NUMBER

    def _of_number(self, node: Any, deps: list[Any], values: list[_Value]) -> _Value | _Clash:
        """A function of a pure number (exp, log, sin, ...)."""
        (arg,) = values
        if isinstance(arg, _Known) and not arg.loose:
            return _Clash(
                f"{self._where(node)}{_OF_NUMBER[node.op()]}() needs an argument without "
                f"dimension, but {_text(deps[0])} is {self._shown(deps[0])}"
            )
        return _Free.NUMBER if arg is _Free.NUMBER else _PURE

    def _power(self, node: Any, deps: list[Any], values: list[_Value]) -> _Value | _Clash:
        """``base**exponent``: scaled by a numeric exponent; else both pure numbers."""
        base, exponent = values
        if deps[1].is_constant():
            power = float(deps[1])
            exact = as_fraction(power) if math.isfinite(power) else None
            if exact is not None and abs(float(exact) - power) <= _EXPONENT_TOLERANCE * max(
                1.0, abs(power)
            ):
                return _scaled(base, exact)
        elif isinstance(exponent, _Known) and not exponent.loose:
            return _Clash(
                f"{self._where(node)}the exponent {_text(deps[1])} must have no dimension, "
                f"but is {self._shown(deps[1])}"
            )
        # A symbolic (or irrational) exponent: only a pure number has a known result.
        if base is _Free.NUMBER or (isinstance(base, _Known) and base.dimension.dimensionless):
            return _PURE
        return _Free.UNKNOWN

    # -- what messages show -------------------------------------------------------------
    def _where(self, node: Any) -> str:
        """``in a + b: `` before a clash inside the equation; nothing at its root."""
        return "" if node.element_hash() == self.root else f"in {_text(node)}: "

    def _shown(self, node: Any) -> str:
        """A term's dimension, ``kg*m/s^2 (N)``; a product with its factors' units,
        ``N/m * m/s = kg*m/s^3``."""
        value = self.memo[node.element_hash()]
        assert isinstance(value, _Known)
        if node.op() in (ca.OP_MUL, ca.OP_DIV):
            a, b = (self.memo.get(node.dep(i).element_hash()) for i in range(2))
            if isinstance(a, _Known) and isinstance(b, _Known):
                sign = "*" if node.op() == ca.OP_MUL else "/"
                return (
                    f"{self._unit(node.dep(0), a)} {sign} {self._unit(node.dep(1), b)} "
                    f"= {value.dimension}"
                )
        return str(value.dimension)

    def _unit(self, node: Any, value: _Known) -> str:
        """A factor's unit as declared (``N/m``), else in SI units."""
        q = self.quantities.get(node.name()) if node.is_symbolic() else None
        if q is not None and q.kind and q.name == node.name() and q.unit.strip():
            return q.unit.strip()
        return value.dimension.si
