"""Mathematical functions for equations.

All take and return :class:`~backsim.model.expr.Expr` (numbers are accepted). Functions
that are not differentiable everywhere (``abs``, ``sign``, ``min``, ``max``, ``if_else``)
are allowed, but index reduction may have to differentiate them; the compiler then warns
and names the smooth replacement (:func:`reg_root`, :func:`smooth_sign`).
"""

from __future__ import annotations

import math

import casadi as ca

from backsim.model.expr import Expr, ExprLike, as_sx

__all__ = [
    "exp",
    "log",
    "sqrt",
    "sin",
    "cos",
    "tan",
    "atan",
    "atan2",
    "tanh",
    "sinh",
    "cosh",
    "abs",
    "sign",
    "min",
    "max",
    "if_else",
    "reg_root",
    "smooth_sign",
]


def _unary(fn):  # type: ignore[no-untyped-def]
    def wrapped(x: ExprLike) -> Expr:
        return Expr(fn(as_sx(x)))

    return wrapped


exp = _unary(ca.exp)
exp.__doc__ = "Exponential function."
log = _unary(ca.log)
log.__doc__ = "Natural logarithm."
sqrt = _unary(ca.sqrt)
sqrt.__doc__ = "Square root (not differentiable at 0; see reg_root for signed roots)."
sin = _unary(ca.sin)
cos = _unary(ca.cos)
tan = _unary(ca.tan)
atan = _unary(ca.atan)
atan.__doc__ = "Arc tangent [rad]."
tanh = _unary(ca.tanh)
sinh = _unary(ca.sinh)
cosh = _unary(ca.cosh)
abs = _unary(ca.fabs)
abs.__doc__ = "Absolute value (kink at 0)."
sign = _unary(ca.sign)
sign.__doc__ = "Sign function (jump at 0; use smooth_sign on a differentiated path)."


def atan2(y: ExprLike, x: ExprLike) -> Expr:
    """Four-quadrant arc tangent of y/x [rad]."""
    return Expr(ca.atan2(as_sx(y), as_sx(x)))


def min(a: ExprLike, b: ExprLike) -> Expr:
    """Smaller of two values (kink where they are equal)."""
    return Expr(ca.fmin(as_sx(a), as_sx(b)))


def max(a: ExprLike, b: ExprLike) -> Expr:
    """Larger of two values (kink where they are equal)."""
    return Expr(ca.fmax(as_sx(a), as_sx(b)))


def if_else(condition: ExprLike, then: ExprLike, otherwise: ExprLike) -> Expr:
    """``then`` where ``condition`` holds, else ``otherwise``.

    Both branches are evaluated; guard square roots and logarithms in the branch that is
    not taken (for example with :func:`max`).
    """
    return Expr(ca.if_else(as_sx(condition), as_sx(then), as_sx(otherwise)))


def reg_root(x: ExprLike, delta: ExprLike) -> Expr:
    """Regularized signed square root ``x / (x**2 + delta**2)**(1/4)``.

    Equals ``sign(x)*sqrt(|x|)`` for ``|x| >> delta`` and is smooth with a finite slope
    ``1/sqrt(delta)`` at 0 (Modelica's ``regRoot``; paper eq. 2). Units of ``delta``: those
    of ``x``.
    """
    xs = as_sx(x)
    return Expr(xs / (xs**2 + as_sx(delta) ** 2) ** 0.25)


def smooth_sign(x: ExprLike, gamma: ExprLike) -> Expr:
    """Smooth sign ``(2/pi)*atan(gamma*x)`` (paper eq. 23); ``gamma`` in 1/(unit of x)."""
    return Expr(2.0 / math.pi * ca.atan(as_sx(gamma) * as_sx(x)))
