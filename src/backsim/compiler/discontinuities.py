"""Pass 2b: lock the non-smooth functions into modes (discontinuity locking).

``max``, ``min``, ``abs``, ``sign`` and the relations inside ``if_else`` switch between
smooth branches. Each is replaced by ``if_else(mode, branch_1, branch_2)`` with a *mode*
symbol that is constant during continuous integration; its *switching function* ``g``
(``a - b`` for ``max(a, b)``) says which branch is valid (``mode = 1`` where ``g >= 0``).
The simulator stops at every sign change of a switching function, flips the mode and
restarts: an event, as a Modelica tool handles relations. Index reduction then
differentiates each branch exactly (modes have zero time derivative), and the inverse
stays smooth between events.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace

import casadi as ca

from backsim.compiler.ir import FlatModel

__all__ = ["Mode", "lock_modes", "mode_values"]


@dataclass(frozen=True, eq=False)
class Mode:
    """One locked switch: ``symbol`` is 1 where ``switching >= 0``, else 0."""

    symbol: ca.SX
    switching: ca.SX
    kind: str  # "max", "min", "abs", "sign", "relation"
    text: str  # the original expression, for messages
    equation: str  # description of the (first) equation it appears in


def lock_modes(flat: FlatModel) -> FlatModel:
    """Replace every non-smooth operation of the equations by a mode-locked branch."""
    modes: list[Mode] = []
    by_key: dict[str, ca.SX] = {}
    memo: dict[int, ca.SX] = {}

    def mode_for(g: ca.SX, kind: str, text: str, where: str) -> ca.SX:
        text = _readable(text)
        key = f"{kind}:{g}"
        if key not in by_key:
            sym = ca.SX.sym(f"__mode{len(modes)}")  # '__' names are reserved
            modes.append(Mode(sym, g, kind, text, where))
            by_key[key] = sym
        return by_key[key]

    def rebuild(e: ca.SX, where: str) -> ca.SX:
        h = e.element_hash()
        if h in memo:
            return memo[h]
        if e.is_symbolic() or e.is_constant() or e.op() == ca.OP_CALL:
            out = e  # leaves, and calls of interpolants (tables select pieces by t_seg)
        else:
            op = e.op()
            deps = [rebuild(e.dep(i), where) for i in range(e.n_dep())]
            if op == ca.OP_FMAX:
                a, b = deps
                m = mode_for(a - b, "max", str(e), where)
                out = ca.if_else(m, a, b)
            elif op == ca.OP_FMIN:
                a, b = deps
                m = mode_for(b - a, "min", str(e), where)
                out = ca.if_else(m, a, b)
            elif op == ca.OP_FABS:
                (a,) = deps
                m = mode_for(a, "abs", str(e), where)
                out = ca.if_else(m, a, -a)
            elif op == ca.OP_SIGN:
                (a,) = deps
                m = mode_for(a, "sign", str(e), where)
                out = ca.if_else(m, ca.SX(1), ca.SX(-1))
            elif op in (ca.OP_LT, ca.OP_LE):
                a, b = deps
                out = mode_for(b - a, "relation", str(e), where)
            elif len(deps) == 1:
                out = ca.SX.unary(op, deps[0])
            elif len(deps) == 2:
                out = ca.SX.binary(op, deps[0], deps[1])
            else:  # pragma: no cover - SX scalar ops have at most two arguments
                out = e
        memo[h] = out
        return out

    equations = []
    for eq in flat.equations:
        equations.append(replace(eq, residual=rebuild(eq.residual, eq.description)))
    if not modes:
        return flat
    return replace(flat, equations=tuple(equations), modes=tuple(modes))


def _readable(text: str) -> str:
    """CasADi's printout in the user's function names (fmax -> max)."""
    for old, new in (("fmax", "max"), ("fmin", "min"), ("fabs", "abs")):
        text = text.replace(old, new)
    return text


def mode_values(modes: tuple[Mode, ...], switching_values: Iterable[float]) -> list[float]:
    """Mode values (1.0 or 0.0) for given switching-function values."""
    return [1.0 if float(g) >= 0 else 0.0 for g in switching_values]
