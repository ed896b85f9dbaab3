"""Symbolic expressions and equations of the modeling language.

An :class:`Expr` wraps a scalar CasADi ``SX`` expression and overloads Python's operators,
so that a component writes its equations as ``lhs == rhs``: comparing two expressions with
``==`` gives an :class:`Equation`, not a boolean. ``<``, ``<=``, ``>`` and ``>=`` give
conditions for :func:`backsim.model.functions.if_else`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Union

import casadi as ca

from backsim.model.errors import ModelTypeError

if TYPE_CHECKING:
    from backsim.model.variables import Variable

__all__ = ["Expr", "Equation", "as_sx", "time", "ExprLike"]

ExprLike = Union["Expr", float, int]


def as_sx(value: ExprLike) -> ca.SX:
    """The SX expression of an :class:`Expr` or a number."""
    if isinstance(value, Expr):
        return value.sx
    if isinstance(value, (int, float)):
        return ca.SX(float(value))
    if isinstance(value, ca.SX):
        return value
    raise ModelTypeError(
        f"cannot use {value!r} of type {type(value).__name__} in an equation; "
        "expected a variable, parameter, expression or number"
    )


class Expr:
    """A scalar symbolic expression (a thin wrapper around ``casadi.SX``)."""

    __slots__ = ("origin", "sx")
    __hash__ = None  # type: ignore[assignment]  # == builds an Equation

    def __init__(self, sx: ca.SX, origin: tuple[Variable, int] | None = None):
        self.sx = sx
        #: For the k-th derivative of a variable: ``(variable, k)``; else ``None``.
        self.origin = origin

    # arithmetic ------------------------------------------------------------------------
    def __add__(self, o: ExprLike) -> Expr:
        return Expr(self.sx + as_sx(o))

    def __radd__(self, o: ExprLike) -> Expr:
        return Expr(as_sx(o) + self.sx)

    def __sub__(self, o: ExprLike) -> Expr:
        return Expr(self.sx - as_sx(o))

    def __rsub__(self, o: ExprLike) -> Expr:
        return Expr(as_sx(o) - self.sx)

    def __mul__(self, o: ExprLike) -> Expr:
        return Expr(self.sx * as_sx(o))

    def __rmul__(self, o: ExprLike) -> Expr:
        return Expr(as_sx(o) * self.sx)

    def __truediv__(self, o: ExprLike) -> Expr:
        return Expr(self.sx / as_sx(o))

    def __rtruediv__(self, o: ExprLike) -> Expr:
        return Expr(as_sx(o) / self.sx)

    def __pow__(self, o: ExprLike) -> Expr:
        return Expr(self.sx ** as_sx(o))

    def __rpow__(self, o: ExprLike) -> Expr:
        return Expr(as_sx(o) ** self.sx)

    def __neg__(self) -> Expr:
        return Expr(-self.sx)

    def __pos__(self) -> Expr:
        return self

    def __abs__(self) -> Expr:
        return Expr(ca.fabs(self.sx))

    # relations -------------------------------------------------------------------------
    def __eq__(self, o: object) -> Equation:  # type: ignore[override]
        return Equation(self.sx, as_sx(o))  # type: ignore[arg-type]

    def __ne__(self, o: object) -> bool:  # pragma: no cover - guard
        raise ModelTypeError("'!=' is not an equation; write lhs == rhs")

    def __lt__(self, o: ExprLike) -> Expr:
        return Expr(self.sx < as_sx(o))

    def __le__(self, o: ExprLike) -> Expr:
        return Expr(self.sx <= as_sx(o))

    def __gt__(self, o: ExprLike) -> Expr:
        return Expr(self.sx > as_sx(o))

    def __ge__(self, o: ExprLike) -> Expr:
        return Expr(self.sx >= as_sx(o))

    def __bool__(self) -> bool:
        raise ModelTypeError(
            "a symbolic expression has no truth value; use backsim.if_else(cond, a, b) "
            "instead of Python's if/and/or"
        )

    def __repr__(self) -> str:
        return f"Expr({self.sx})"


@dataclass(frozen=True, eq=False)
class Equation:
    """An equation ``lhs == rhs``; its residual is ``lhs - rhs``."""

    lhs: ca.SX
    rhs: ca.SX
    label: str = ""

    @property
    def residual(self) -> ca.SX:
        return self.lhs - self.rhs

    def named(self, label: str) -> Equation:
        """The same equation with a label that messages use ("force balance")."""
        return Equation(self.lhs, self.rhs, label)

    def __bool__(self) -> bool:
        raise ModelTypeError(
            "an equation has no truth value; pass it to Component.equations(...) "
            "(did you compare two variables with == in Python code?)"
        )

    def __str__(self) -> str:
        return f"{self.lhs} == {self.rhs}"


#: Simulation time [s].
time = Expr(ca.SX.sym("time"))
