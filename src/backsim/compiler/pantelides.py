"""Pass 4: Pantelides index reduction (Pantelides 1988).

On the bipartite graph of equations and variable nodes, where only the highest derivative
of each variable present is a candidate, every equation in turn looks for an augmenting
path. If none exists, the equations and variables visited by the failed search form a
structurally singular subset: each visited equation is differentiated, each visited
variable promoted to its next derivative, the assignments moved up, and the search
repeated with the differentiated equation. Known signals are not unknowns; the orders of
their derivatives that appear are what their sources must supply.
"""

from __future__ import annotations

import sys
from dataclasses import replace

import casadi as ca

from backsim.compiler.errors import DerivativeError, StructuralError
from backsim.compiler.ir import EquationInfo, FlatModel, Node, ReducedModel
from backsim.compiler.symbols import SymbolTable

__all__ = ["reduce_index", "check_derivative_counts"]

#: Safety limit on differentiations per original equation (index far above any physics).
MAX_DIFFERENTIATIONS = 50
#: Limit on the size of one differentiated equation (operations in its expression graph).
MAX_EXPRESSION_NODES = 200_000


def reduce_index(flat: FlatModel) -> ReducedModel:
    """Differentiate equations until every equation matches a highest derivative."""
    table = SymbolTable(flat)
    known = flat.known_index
    equations: list[EquationInfo] = list(flat.equations)
    derivative_of: list[int] = [-1] * len(equations)
    incidence: list[set[Node]] = [_unknown_nodes(table, eq.residual, known) for eq in equations]
    highest: dict[int, int] = {v: 0 for v in range(len(flat.variables)) if v not in known}
    for nodes in incidence:
        for v, k in nodes:
            highest[v] = max(highest[v], k)
    assign: dict[Node, int] = {}
    n_original = len(equations)

    def augment(i: int, col_e: set[int], col_v: set[Node]) -> bool:
        col_e.add(i)
        cands = [n for n in incidence[i] if n[1] == highest[n[0]]]
        for node in cands:
            if node not in assign:
                assign[node] = i
                return True
        for node in cands:
            if node not in col_v:
                col_v.add(node)
                if augment(assign[node], col_e, col_v):
                    assign[node] = i
                    return True
        return False

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10_000))
    try:
        for start in range(n_original):
            i = start
            count = 0
            while True:
                col_e: set[int] = set()
                col_v: set[Node] = set()
                if augment(i, col_e, col_v):
                    break
                count += 1
                if count > MAX_DIFFERENTIATIONS:
                    eq = flat.equations[start]
                    raise StructuralError(
                        f"index reduction did not terminate: {eq.description} was "
                        f"differentiated {MAX_DIFFERENTIATIONS} times. The model is "
                        "structurally singular in its derivatives; check which variables "
                        "this equation can determine.",
                        equations=(eq.description,),
                    )
                for v, k in col_v:
                    highest[v] = max(highest[v], k + 1)
                for e in sorted(col_e):
                    src = equations[e]
                    res = table.time_derivative(src.residual, flat.time)
                    # (sized only in long searches: building the function costs time)
                    if count > 6 and _size(res) > MAX_EXPRESSION_NODES:
                        raise StructuralError(
                            "index reduction differentiated "
                            f"{flat.equations[src.base].description} "
                            f"{src.order + 1} times, and its expression grew beyond "
                            f"{MAX_EXPRESSION_NODES} operations: the model is most likely "
                            "structurally singular in its derivatives (an equation that "
                            "cannot determine what it is assigned to). Check which "
                            "variables this equation can determine "
                            "(reduce_index's MAX_EXPRESSION_NODES bounds this).",
                            equations=(flat.equations[src.base].description,),
                        )
                    derivative_of[e] = len(equations)
                    equations.append(
                        EquationInfo(res, src.label, src.component, src.base, src.order + 1)
                    )
                    derivative_of.append(-1)
                    nodes = _unknown_nodes(table, res, known)
                    incidence.append(nodes)
                    for v, k in nodes:  # (already raised for the visited variables)
                        highest[v] = max(highest[v], k)
                for v, k in col_v:
                    assign[(v, k + 1)] = derivative_of[assign[(v, k)]]
                i = derivative_of[i]
    finally:
        sys.setrecursionlimit(limit)

    # Keep only assignments of current highest derivatives (lower ones were moved up).
    final = {n: e for n, e in assign.items() if n[1] == highest[n[0]]}
    differentiations = [0] * n_original
    for eq in equations:
        differentiations[eq.base] = max(differentiations[eq.base], eq.order)

    known_orders = {k: 0 for k in known}
    for eq in equations:
        for s_name in (s.name() for s in ca.symvar(eq.residual)):
            node = table.node_by_name(s_name)
            if node is not None and node[0] in known:
                known_orders[node[0]] = max(known_orders[node[0]], node[1])
    # Derivative symbols must exist for every order the simulation evaluates.
    for v, k in known_orders.items():
        table.extend(v, k)
    return ReducedModel(
        flat=replace(flat, symbols=table.frozen()),
        equations=tuple(equations),
        differentiations=tuple(differentiations),
        derivative_of=tuple(derivative_of),
        highest=highest,
        known_orders=known_orders,
        assignment=final,
    )


def check_derivative_counts(reduced: ReducedModel) -> None:
    """Fail when a known signal must be differentiated more often than it can be.

    The message names the variable, the count and what to do, e.g. "cylinder.x_p is
    differentiated 5 times, but its source supplies 2: use a filter of order >= 5".
    """
    flat = reduced.flat
    problems = []
    for ks in flat.known:
        needed = reduced.known_orders.get(ks.variable, 0)
        supplied = ks.signal.supplies
        if needed > supplied:
            name = flat.variables[ks.variable].name
            problems.append(
                f"{name} is differentiated {needed} times, but its source "
                f"({ks.signal.describe()}, {ks.origin}) supplies {int(supplied)}: "
                f"{ks.signal.advice(needed)}"
            )
    if problems:
        raise DerivativeError(
            "\n".join(problems),
            variables=tuple(
                flat.variables[ks.variable].name
                for ks in flat.known
                if reduced.known_orders.get(ks.variable, 0) > ks.signal.supplies
            ),
        )


def _size(expr: ca.SX) -> int:
    """Operations in the expression graph of ``expr``."""
    syms = ca.symvar(expr)
    return ca.Function("size", [ca.vertcat(*syms)] if syms else [ca.SX(0, 1)], [expr]).n_nodes()


def _unknown_nodes(table: SymbolTable, expr, known) -> set[Node]:  # type: ignore[no-untyped-def]
    return {n for n in table.nodes_in(expr) if n[0] not in known}
