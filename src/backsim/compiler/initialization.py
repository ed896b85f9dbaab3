"""Initial conditions of the index-1 model (the equations added at t0).

A model with n states needs n initial conditions. They are taken in this order, each
kept only if it still determines something new (an augmenting path exists in the
bipartite graph of the initial problem):

1. every variable declared ``fixed=True`` starts at its start value;
2. for each state not fixed: ``der(state) == 0`` (``init="steady"``) or
   ``state == start`` (``init="start"``).

A fixed variable that the other equations already determine is an error.
"""

from __future__ import annotations

import casadi as ca

from backsim.compiler.errors import BuildError
from backsim.compiler.ir import EquationInfo, IndexOneModel, Node
from backsim.compiler.matching import augment, unmarked
from backsim.compiler.symbols import SymbolTable

__all__ = ["initial_conditions"]


def initial_conditions(
    model: IndexOneModel,
    table: SymbolTable,
    mode: str,
    x_start: ca.SX,
    fixed_states: bool = False,
) -> list[EquationInfo]:
    """The initial equations; ``x_start[i]`` is the start value of ``model.states[i]``.

    Fixed variables that are not states read their start value from the equation label
    only at build time (they become constants of the initial problem).
    """
    flat = model.flat
    states = list(model.states)
    nodes = sorted(set(states) | set(model.unknowns))
    col = {n: j for j, n in enumerate(nodes)}
    adj: list[set[int]] = []
    match_var: dict[int, int] = {}  # node column -> equation row

    def add_row(nodes_of_row: set[Node]) -> bool:
        """Keep the row if it can be matched (an augmenting path exists)."""
        adj.append({col[n] for n in nodes_of_row if n in col})
        if augment(len(adj) - 1, unmarked(adj, set()), match_var):
            return True
        adj.pop()
        return False

    for eq in model.equations:
        if not add_row(table.nodes_in(eq.residual)):
            raise BuildError(f"internal error: equation without unknown: {eq.description}")

    conditions: list[EquationInfo] = []
    if fixed_states:  # re-initialization: every state holds its value
        for i, node in enumerate(states):
            conditions.append(
                EquationInfo(table.symbol(node) - x_start[i], "state held", "re-initialization")
            )
        return conditions
    state_pos = {n: i for i, n in enumerate(states)}
    fixed = [v for v in sorted(model.reduced.highest) if flat.variables[v].fixed]
    for v in fixed:
        node = (v, 0)
        name = flat.variables[v].name
        if not add_row({node}):
            raise BuildError(
                f"{name} has fixed=True, but the other initial conditions and equations "
                f"already determine it (states: {', '.join(map(flat.node_name, states))}); "
                "set fixed=False on it or on one of the others"
            )
        start = x_start[state_pos[node]] if node in state_pos else flat.variables[v].start
        res = table.symbol(node) - start
        conditions.append(EquationInfo(res, f"{name} == start", "initial condition"))
    for i, (v, k) in enumerate(states):
        if len(conditions) >= len(states):
            break
        if k == 0 and flat.variables[v].fixed:
            continue
        name = flat.node_name((v, k))
        if mode == "start":
            node_set = {(v, k)}
            res = table.symbol((v, k)) - x_start[i]
            label = f"{name} == start"
        else:
            node_set = {(v, k + 1)}
            res = table.symbol((v, k + 1))
            label = f"der({name}) == 0 (steady state)"
        if add_row(node_set):
            conditions.append(EquationInfo(res, label, "initial condition"))
    if len(conditions) != len(states):
        raise BuildError(
            f"the initial conditions ({mode}) do not fix the {len(states)} states "
            f"{', '.join(map(flat.node_name, states))}: only {len(conditions)} found. "
            "Set fixed=True on the start value of a variable that the steady state "
            "leaves free (for example a position), or use init='start'."
        )
    return conditions
