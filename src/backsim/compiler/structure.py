"""Pass 3: structural check (counts and a perfect matching, Dulmage-Mendelsohn style).

Before index reduction, each equation must be matchable to a distinct unknown variable,
counting any derivative of a variable as that variable. If no perfect matching exists,
the Dulmage-Mendelsohn decomposition names the over-determined part (equations reachable
from an unmatched equation along alternating paths, with the variables they involve) and
the under-determined part (variables reachable from an unmatched variable).
"""

from __future__ import annotations

from backsim.compiler.errors import StructuralError
from backsim.compiler.ir import FlatModel
from backsim.compiler.matching import maximum_matching
from backsim.compiler.symbols import SymbolTable

__all__ = ["check_structure"]


def check_structure(flat: FlatModel) -> FlatModel:
    """Return ``flat`` unchanged if it is structurally regular, else raise.

    Raises :class:`StructuralError` naming the equations and variables of the over- and
    under-determined parts, and what to do.
    """
    table = SymbolTable(flat)
    unknowns = flat.unknown_variables()
    col = {v: j for j, v in enumerate(unknowns)}
    incidence = [
        {col[v] for v, _ in table.nodes_in(eq.residual) if v in col} for eq in flat.equations
    ]
    e2v, v2e = maximum_matching(incidence, len(unknowns))
    n_eq, n_var = len(flat.equations), len(unknowns)
    if len(e2v) == n_eq == n_var:
        return flat

    var_eqs: list[set[int]] = [set() for _ in unknowns]
    for i, vs in enumerate(incidence):
        for j in vs:
            var_eqs[j].add(i)

    # Over-determined: from unmatched equations, eq -(any)-> var -(matched)-> eq.
    over_e, over_v = set(), set()
    stack = [i for i in range(n_eq) if i not in e2v]
    while stack:
        i = stack.pop()
        if i in over_e:
            continue
        over_e.add(i)
        for j in incidence[i]:
            over_v.add(j)
            if j in v2e:
                stack.append(v2e[j])
    # Under-determined: from unmatched variables, var -(any)-> eq -(matched)-> var.
    under_e, under_v = set(), set()
    stack = [j for j in range(n_var) if j not in v2e]
    while stack:
        j = stack.pop()
        if j in under_v:
            continue
        under_v.add(j)
        for i in var_eqs[j]:
            under_e.add(i)
            if i in e2v:
                stack.append(e2v[i])

    names = [flat.variables[v].name for v in unknowns]
    lines = [
        f"The model is structurally singular: {n_eq} equations for {n_var} unknowns "
        f"({len(e2v)} can be matched)."
    ]
    known = ", ".join(flat.variables[k.variable].name for k in flat.known) or "none"
    if over_e:
        eqs = sorted(over_e)
        lines.append(
            f"Over-determined: these {len(eqs)} equations constrain only "
            f"{len(over_v)} unknowns ({', '.join(sorted(names[j] for j in over_v)) or 'none'}):"
        )
        lines += [f"  - {flat.equations[i].description}" for i in eqs]
        reached = sorted(
            {
                flat.variables[v].name
                for i in eqs
                for v, _ in table.nodes_in(flat.equations[i].residual)
                if v in flat.known_index and flat.known_index[v].origin == "prescribed"
            }
        )
        if reached:
            lines.append(
                f"  The prescribed {', '.join(reached)} cannot be influenced by any unknown "
                "here: no freed input acts on it. Free an input that drives it."
            )
        lines.append(
            "  Remove an equation, or free a prescribed variable among them "
            f"(known signals: {known}), or prescribe one output less."
        )
    if under_v:
        under = sorted(under_v)
        lines.append(
            f"Under-determined: these {len(under)} unknowns are fixed by only "
            f"{len(under_e)} equations: {', '.join(names[j] for j in under)}"
        )
        lines += [f"  - {flat.equations[i].description}" for i in sorted(under_e)]
        lines.append(
            "  Add an equation or connection for one of them, or prescribe one of them "
            "as a known signal (an unconnected input needs a source)."
        )
    raise StructuralError(
        "\n".join(lines),
        equations=tuple(flat.equations[i].description for i in sorted(over_e | under_e)),
        variables=tuple(names[j] for j in sorted(over_v | under_v)),
    )
