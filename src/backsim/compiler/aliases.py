"""Pass 2: alias elimination.

Equations of the form ``a == b`` or ``a == -b`` between two variables (connections make
many of them) are removed and one variable of each alias class is kept. A class that
contains a known (prescribed) variable keeps that one, so the known signal passes to all
its aliases: this is how an ``InverseBlockConstraints`` block turns a plant output into a
prescribed one. Eliminated variables stay available by name in the results.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import replace

import casadi as ca

from backsim.compiler.errors import StructuralError
from backsim.compiler.ir import Alias, EquationInfo, FlatModel, KnownSignal, VariableInfo
from backsim.compiler.symbols import SymbolTable

__all__ = ["eliminate_aliases"]


def eliminate_aliases(flat: FlatModel) -> FlatModel:
    """Remove alias equations and substitute the kept variable for each alias."""
    table = SymbolTable(flat)
    n = len(flat.variables)
    parent = list(range(n))
    sign = [1.0] * n  # value(v) = sign[v] * value(parent[v])

    def find(v: int) -> tuple[int, float]:
        s = 1.0
        while parent[v] != v:
            s *= sign[v]
            v = parent[v]
        return v, s

    known = flat.known_index
    kept_equations: list[EquationInfo] = []
    for eq in flat.equations:
        pair = _alias_pair(eq.residual, table)
        if pair is None:
            kept_equations.append(eq)
            continue
        a, b, s = pair  # a = s * b
        ra, sa = find(a)
        rb, sb = find(b)
        if ra == rb:
            if abs(sa - s * sb) < 1e-12:
                raise StructuralError(
                    "redundant equation: "
                    f"{eq.description} repeats what other equations already say "
                    f"({flat.variables[a].name} and {flat.variables[b].name} are already "
                    "equal); remove it or the duplicate connection",
                    equations=(eq.description,),
                )
            kept_equations.append(eq)  # a == -a: not an alias, keep it
            continue
        if ra in known and rb in known:
            raise StructuralError(
                f"{flat.variables[ra].name} ({known[ra].origin}) and "
                f"{flat.variables[rb].name} ({known[rb].origin}) are both known signals, "
                f"but {eq.description} makes them equal: the model is over-determined; "
                "prescribe only one of them",
                equations=(eq.description,),
            )
        # value(ra) = sa*a = sa*s*b = sa*s*sb*value(rb)
        rel = sa * s * sb
        if _keep_first(rb, ra, flat, known):
            parent[ra], sign[ra] = rb, rel
        else:
            parent[rb], sign[rb] = ra, 1.0 / rel

    roots = [v for v in range(n) if find(v)[0] == v]
    new_index = {v: i for i, v in enumerate(roots)}

    # Substitution old symbol -> sign * kept symbol, for every derivative order.
    orders = {v: len(flat.symbols[v]) - 1 for v in range(n)}
    for v in range(n):
        r, _ = find(v)
        orders[r] = max(orders[r], orders[v])
    kept_symbols = [table.extend(r, orders[r]) for r in roots]

    old: list[ca.SX] = []
    new: list[ca.SX] = []
    aliases: list[Alias] = list(_reindex_aliases(flat.aliases, find, new_index))
    infos = {r: flat.variables[r] for r in roots}
    for v in range(n):
        r, s = find(v)
        if r == v:
            continue
        for k, sym in enumerate(flat.symbols[v]):
            old.append(sym)
            new.append(s * kept_symbols[new_index[r]][k])
        aliases.append(Alias(flat.variables[v].name, new_index[r], s, flat.variables[v]))
        infos[r] = _merge(infos[r], flat.variables[v], s)

    equations: list[EquationInfo] = []
    for eq in kept_equations:
        res = ca.substitute([eq.residual], old, new)[0] if old else eq.residual
        res = ca.simplify(res)
        if res.is_zero():
            raise StructuralError(
                f"redundant equation: {eq.description} is identically zero once aliases are "
                "substituted; remove it",
                equations=(eq.description,),
            )
        equations.append(replace(eq, residual=res, base=len(equations)))

    known_new = tuple(KnownSignal(new_index[k.variable], k.signal, k.origin) for k in flat.known)
    return replace(
        flat,
        variables=tuple(infos[r] for r in roots),
        symbols=tuple(kept_symbols),
        equations=tuple(equations),
        known=known_new,
        aliases=tuple(aliases),
    )


def _alias_pair(res: ca.SX, table: SymbolTable) -> tuple[int, int, float] | None:
    """``(a, b, s)`` if ``res == 0`` says ``a = s*b`` for two variables, else None."""
    syms = ca.symvar(res)
    if len(syms) != 2:
        return None
    nodes = [table.node(s) for s in syms]
    if any(node is None or node[1] != 0 for node in nodes):
        return None
    x = ca.vertcat(*syms)
    jac = ca.jacobian(res, x)
    if ca.depends_on(jac, x):
        return None
    zero = ca.substitute(res, x, ca.DM.zeros(2))
    if not zero.is_zero():
        return None
    ca_, cb = float(ca.evalf(jac[0])), float(ca.evalf(jac[1]))
    if abs(abs(ca_) - abs(cb)) > 1e-14 * max(abs(ca_), 1.0) or ca_ == 0:
        return None
    (a, _), (b, _) = nodes  # type: ignore[misc]
    return a, b, -cb / ca_


def _keep_first(v: int, w: int, flat: FlatModel, known: dict[int, KnownSignal]) -> bool:
    """Whether ``v`` rather than ``w`` should represent their alias class."""

    def rank(u: int) -> tuple[int, int, int, int, str]:
        info = flat.variables[u]
        return (
            0 if u in known else 1,
            -(len(flat.symbols[u]) - 1),  # keep variables whose derivatives appear
            0 if info.fixed else 1,
            info.name.count("."),
            info.name,
        )

    return rank(v) <= rank(w)


def _merge(kept: VariableInfo, alias: VariableInfo, s: float) -> VariableInfo:
    """Carry what the user said about an alias over to the kept variable (``kept = alias/s``):
    a fixed or non-zero start value, a state preference, the larger nominal value.
    Limits stay with each name (they are checked on every name in the results)."""
    merged = replace(kept, nominal=max(kept.nominal, alias.nominal))
    if alias.state_select != "default" and kept.state_select == "default":
        merged = replace(merged, state_select=alias.state_select)
    start = alias.start / s
    if alias.fixed and kept.fixed and abs(start - kept.start) > 1e-12 * max(1.0, abs(start)):
        raise StructuralError(
            f"{kept.name} and {alias.name} are the same variable (connected or equated), but "
            f"both are fixed at different start values ({kept.start:g} and {start:g}); "
            "fix only one of them",
            variables=(kept.name, alias.name),
        )
    if alias.fixed and not kept.fixed:
        return replace(merged, fixed=True, start=start)
    if kept.start == 0.0 and alias.start != 0.0 and not kept.fixed:
        return replace(merged, start=start)
    return merged


def _reindex_aliases(
    aliases: Iterable[Alias],
    find: Callable[[int], tuple[int, float]],
    new_index: Mapping[int, int],
) -> Iterator[Alias]:
    """The aliases of the kept variables, by their new indices (signs composed)."""
    for al in aliases:
        r, s = find(al.variable)
        yield Alias(al.name, new_index[r], al.sign * s, al.info)
