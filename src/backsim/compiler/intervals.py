"""Interval bounds of CasADi expressions: can a tearing pivot vanish?

A coefficient such as ``E_max*(1 - exp(-0.4 - 2e-7*p_A))`` depends on a variable, but with
``p_A`` inside its declared range it cannot be zero; ``sin(phi2)`` can. Natural interval
extension (Moore 1966) over the expression graph: each operation maps the intervals of
its arguments to an interval containing every value it can take. The bounds are
conservative (dependency between repeated symbols is ignored), so a proof of "nonzero"
is safe, and a failure to prove only means the pivot is not trusted.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping

import casadi as ca

__all__ = [
    "Interval",
    "Ranges",
    "bounds",
    "excludes_zero",
    "divisions_safe",
    "intersect",
    "EVERYTHING",
]

Interval = tuple[float, float]
EVERYTHING: Interval = (-math.inf, math.inf)
#: Expressions deeper than this are not analysed (the pivot is then not trusted).
MAX_DEPTH = 200


def excludes_zero(expr: ca.SX, known: Mapping[str, Interval]) -> bool:
    """True if ``expr`` cannot be zero when each symbol lies in its interval in ``known``
    (symbols not in ``known`` may take any value)."""
    lo, hi = bounds(expr, known)
    return lo > 0.0 or hi < 0.0


class Ranges(Mapping[str, Interval]):
    """Intervals of symbols: given ones, and defined ones (an unknown solved explicitly,
    ``x = expr``) whose interval is computed from ``expr`` only when first asked for."""

    def __init__(self, given: Mapping[str, Interval]):
        self._given = dict(given)
        self._defined: dict[str, ca.SX] = {}
        self._busy: set[str] = set()

    def define(self, name: str, expr: ca.SX) -> None:
        self._defined[name] = expr

    def __getitem__(self, name: str) -> Interval:
        if name in self._defined:
            self._resolve(name)
        return self._given.get(name, EVERYTHING)

    def _resolve(self, root: str) -> None:
        # Dependencies first, with an explicit stack (chains of hundreds of explicit
        # solves must not hit Python's recursion limit).
        stack = [root]
        while stack:
            name = stack[-1]
            expr = self._defined.get(name)
            if expr is None:
                stack.pop()
                continue
            if name not in self._busy:
                self._busy.add(name)
                deps = [s.name() for s in ca.symvar(expr) if s.name() in self._defined]
                deps = [d for d in deps if d not in self._busy]
                if deps:
                    stack.extend(deps)
                    continue
            stack.pop()
            del self._defined[name]
            own = bounds(expr, self)
            self._given[name] = intersect(self._given.get(name, EVERYTHING), own)
            self._busy.discard(name)

    def __contains__(self, name: object) -> bool:
        return name in self._given or name in self._defined

    def get(self, name: str, default: Interval | None = None) -> Interval | None:  # type: ignore[override]
        return self[name] if name in self else default

    def __iter__(self) -> Iterator[str]:
        return iter({*self._given, *self._defined})

    def __len__(self) -> int:
        return len({*self._given, *self._defined})


def intersect(a: Interval, b: Interval) -> Interval:
    """The common part of two intervals (``b`` alone if they do not meet: the bounds of
    an expression win over a declared range the model breaks)."""
    lo, hi = max(a[0], b[0]), min(a[1], b[1])
    return (lo, hi) if lo <= hi else b


def divisions_safe(expr: ca.SX, known: Mapping[str, Interval]) -> bool:
    """True if no division in ``expr`` can divide by zero when each symbol lies in its
    interval (the expression itself may still be unbounded)."""
    stack, seen = [expr], set()
    while stack:
        e = stack.pop()
        key = e.element_hash()
        if key in seen or e.is_constant() or e.is_symbolic():
            continue
        seen.add(key)
        if e.op() == ca.OP_DIV and not excludes_zero(e.dep(1), known):
            return False
        if e.op() == ca.OP_INV and not excludes_zero(e.dep(0), known):
            return False
        stack.extend(e.dep(i) for i in range(e.n_dep()))
    return True


def bounds(expr: ca.SX, known: Mapping[str, Interval]) -> Interval:
    """An interval that contains every value of the scalar ``expr``."""
    try:
        return _walk(expr, known, 0, {})
    except (RecursionError, ValueError, OverflowError, ZeroDivisionError):
        return EVERYTHING


def _walk(e: ca.SX, known: Mapping[str, Interval], depth: int, memo: dict) -> Interval:
    if depth > MAX_DEPTH:
        return EVERYTHING
    key = e.element_hash()  # shared subexpressions are bounded once
    hit = memo.get(key)
    if hit is not None:
        return hit
    memo[key] = out = _node(e, known, depth, memo)
    return out


def _node(e: ca.SX, known: Mapping[str, Interval], depth: int, memo: dict) -> Interval:
    if e.is_constant():
        v = float(e)
        return (v, v)
    if e.is_symbolic():
        return known.get(e.name(), EVERYTHING)
    op = e.op()
    args = [_walk(e.dep(i), known, depth + 1, memo) for i in range(e.n_dep())]
    rule = _RULES.get(op)
    if rule is None:
        return EVERYTHING
    lo, hi = rule(*args)
    if math.isnan(lo) or math.isnan(hi):
        return EVERYTHING
    return (lo, hi)


def _mul(a: Interval, b: Interval) -> Interval:
    products = [_times(x, y) for x in a for y in b]
    return (min(products), max(products))


def _times(x: float, y: float) -> float:
    if x == 0.0 or y == 0.0:
        return 0.0  # 0 * inf: the bound of a product with a zero end is 0
    return x * y


def _div(a: Interval, b: Interval) -> Interval:
    if b[0] <= 0.0 <= b[1]:
        return EVERYTHING
    return _mul(a, (1.0 / b[1], 1.0 / b[0]))


def _monotone(f: Callable[[float], float]) -> Callable[[Interval], Interval]:
    def rule(a: Interval) -> Interval:
        return (f(a[0]), f(a[1]))

    return rule


def _exp(x: float) -> float:
    return math.inf if x > 700 else (0.0 if x == -math.inf else math.exp(x))


def _sq(a: Interval) -> Interval:
    lo, hi = a
    if lo >= 0:
        return (lo * lo, hi * hi)
    if hi <= 0:
        return (hi * hi, lo * lo)
    return (0.0, max(lo * lo, hi * hi))


def _abs(a: Interval) -> Interval:
    lo, hi = a
    if lo >= 0:
        return a
    if hi <= 0:
        return (-hi, -lo)
    return (0.0, max(-lo, hi))


def _sqrt(a: Interval) -> Interval:
    if a[1] < 0:
        return EVERYTHING
    return (math.sqrt(max(a[0], 0.0)), math.sqrt(a[1]))


def _log(a: Interval) -> Interval:
    if a[0] <= 0:
        return (-math.inf, math.log(a[1]) if a[1] > 0 else -math.inf)
    return (math.log(a[0]), math.log(a[1]))


def _trig(f: Callable[[float], float], a: Interval) -> Interval:
    lo, hi = a
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo >= 2 * math.pi:
        return (-1.0, 1.0)
    if max(math.ulp(lo), math.ulp(hi)) > 1e-3:
        return (-1.0, 1.0)  # angles so large that their phase is lost in round-off
    # Extremes at the ends or at the critical points k*pi/2 inside.
    values = [f(lo), f(hi)]
    k = math.ceil(lo / (math.pi / 2))
    while k * math.pi / 2 <= hi:
        values.append(f(k * math.pi / 2))
        k += 1
    return (min(values), max(values))


def _pow(a: Interval, b: Interval) -> Interval:
    if b[0] == b[1] and float(b[0]).is_integer():
        n = int(b[0])
        if n == 2:
            return _sq(a)
        if n >= 0 and n % 2 == 1:
            return (
                a[0] ** n if math.isfinite(a[0]) else -math.inf,
                a[1] ** n if math.isfinite(a[1]) else math.inf,
            )
    if a[0] > 0:
        return _monotone(_exp)(_mul(b, _log(a)))
    return EVERYTHING


#: Interval rule of each CasADi operation (its arguments' intervals -> its own).
_RULES: dict[int, Callable[..., Interval]] = {
    ca.OP_ADD: lambda a, b: (a[0] + b[0], a[1] + b[1]),
    ca.OP_SUB: lambda a, b: (a[0] - b[1], a[1] - b[0]),
    ca.OP_MUL: _mul,
    ca.OP_DIV: _div,
    ca.OP_NEG: lambda a: (-a[1], -a[0]),
    ca.OP_SQ: _sq,
    ca.OP_FABS: _abs,
    ca.OP_SQRT: _sqrt,
    ca.OP_EXP: _monotone(_exp),
    ca.OP_LOG: _log,
    ca.OP_TANH: _monotone(math.tanh),
    ca.OP_ATAN: _monotone(math.atan),
    ca.OP_SIN: lambda a: _trig(math.sin, a),
    ca.OP_COS: lambda a: _trig(math.cos, a),
    ca.OP_FMAX: lambda a, b: (max(a[0], b[0]), max(a[1], b[1])),
    ca.OP_FMIN: lambda a, b: (min(a[0], b[0]), min(a[1], b[1])),
    ca.OP_CONSTPOW: _pow,
    ca.OP_POW: _pow,
    ca.OP_TWICE: lambda a: (2 * a[0], 2 * a[1]),
}
