"""Pass 4: Pantelides index reduction (Pantelides 1988).

On the bipartite graph of equations and variable nodes, where only the highest derivative
of each variable present is a candidate, every equation in turn looks for an augmenting
path. If none exists, the equations and variables visited by the failed search form a
structurally singular subset: each visited equation is differentiated, each visited
variable promoted to its next derivative, the assignments moved up, and the search
repeated with the differentiated equation. Known signals are not unknowns; the orders of
their derivatives that appear are what their sources must supply.

The graph algorithm (:func:`pantelides`) is kept apart from the symbolic work
(:func:`reduce_index` forms each derivative it asks for), as ModelingToolkit's
``structural_transformation`` keeps ``pantelides!`` apart from the rebuild of the
equations.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, replace

import casadi as ca

from backsim.compiler.errors import DerivativeError, StructuralError
from backsim.compiler.ir import EquationInfo, FlatModel, Node, ReducedModel
from backsim.compiler.matching import augment
from backsim.compiler.symbols import SymbolTable

__all__ = ["reduce_index", "check_derivative_counts", "pantelides", "Differentiations"]

#: Safety limit on differentiations per original equation (index far above any physics).
MAX_DIFFERENTIATIONS = 50
#: Limit on the size of one differentiated equation (operations in its expression graph).
MAX_EXPRESSION_NODES = 200_000
#: Searches for one equation after which each derivative is sized (sizing costs time).
_SIZED_AFTER = 6


@dataclass(frozen=True, eq=False)
class Differentiations:
    """What Pantelides' algorithm decided on the graph (equations as indices, variables
    as nodes ``(variable, order)``)."""

    #: ``derivative_of[e]``: the index of equation ``e``'s derivative, or -1.
    derivative_of: tuple[int, ...]
    #: Variable -> the highest order of it that appears.
    highest: dict[int, int]
    #: Highest derivative -> the equation matched to it.
    assignment: dict[Node, int]


def pantelides(
    incidence: Sequence[set[Node]],
    variables: Iterable[int],
    differentiate: Callable[[int, int], set[Node]],
    describe: Callable[[int], str],
    max_differentiations: int = MAX_DIFFERENTIATIONS,
) -> Differentiations:
    """Pantelides' algorithm on the bipartite graph of equations and variable nodes.

    Each original equation in turn looks for an augmenting path
    (:func:`backsim.compiler.matching.augment`) to a highest derivative. Where none
    exists, the equations and nodes the failed search reached are structurally
    singular: each reached equation is differentiated, each reached node promoted to
    its next derivative (its assignment moves up to the derivatives), and the search
    repeats from the derivative of the equation.

    Parameters
    ----------
    incidence:
        The unknown nodes of each original equation.
    variables:
        The unknown variables (a variable that appears in no equation has order 0).
    differentiate:
        ``differentiate(e, attempt)`` -> the unknown nodes of the derivative of equation
        ``e``, which becomes equation ``len(incidence)`` and so on, in the order of the
        calls (the symbolic side appends it to its equations); ``attempt`` counts the
        failed searches for the present original equation.
    describe:
        The description of an original equation, for the error.
    max_differentiations:
        Failed searches allowed per original equation.

    Raises
    ------
    StructuralError
        An equation was differentiated ``max_differentiations`` times.
    """
    incidence = list(incidence)
    n_original = len(incidence)
    highest = {v: 0 for v in variables}
    for nodes in incidence:
        for v, k in nodes:
            highest[v] = max(highest[v], k)
    derivative_of = [-1] * n_original
    assign: dict[Node, int] = {}

    for start in range(n_original):
        i = start
        attempt = 0
        while True:
            reached = _singular_subset(i, incidence, highest, assign)
            if reached is None:
                break
            rows, nodes = reached
            attempt += 1
            if attempt > max_differentiations:
                raise StructuralError(
                    f"index reduction did not terminate: {describe(start)} was "
                    f"differentiated {max_differentiations} times. The model is "
                    "structurally singular in its derivatives; check which variables "
                    "this equation can determine.",
                    equations=(describe(start),),
                )
            for v, k in nodes:
                highest[v] = max(highest[v], k + 1)
            for e in sorted(rows):
                derived = differentiate(e, attempt)
                derivative_of[e] = len(incidence)
                incidence.append(derived)
                derivative_of.append(-1)
                for v, k in derived:  # (already raised for the reached variables)
                    highest[v] = max(highest[v], k)
            for v, k in nodes:
                assign[(v, k + 1)] = derivative_of[assign[(v, k)]]
            i = derivative_of[i]

    # Keep only assignments of current highest derivatives (lower ones were moved up).
    final = {n: e for n, e in assign.items() if n[1] == highest[n[0]]}
    return Differentiations(tuple(derivative_of), highest, final)


def _singular_subset(
    row: int,
    incidence: Sequence[set[Node]],
    highest: dict[int, int],
    assign: dict[Node, int],
) -> tuple[set[int], set[Node]] | None:
    """Match equation ``row`` to a highest derivative; None if that succeeded, else the
    equations and nodes the failed search reached."""
    rows: set[int] = set()
    nodes: set[Node] = set()

    def candidates(i: int) -> Iterator[Node]:
        rows.add(i)
        cands = [n for n in incidence[i] if n[1] == highest[n[0]]]
        # A free highest derivative first: the cheap assignment, as Pantelides does.
        for node in cands:
            if node not in assign:
                yield node
                return
        for node in cands:
            if node not in nodes:
                nodes.add(node)
                yield node

    return None if augment(row, candidates, assign) else (rows, nodes)


def reduce_index(flat: FlatModel) -> ReducedModel:
    """Differentiate equations until every equation matches a highest derivative.

    The graph algorithm is :func:`pantelides`; this function supplies the symbolic side:
    each derivative it asks for is formed (``d/dt`` along the known signals' and the
    variables' derivatives) and kept in the equation list.
    """
    table = SymbolTable(flat)
    known = flat.known_index
    equations: list[EquationInfo] = list(flat.equations)

    def unknown_nodes(expr: ca.SX) -> set[Node]:
        return {n for n in table.nodes_in(expr) if n[0] not in known}

    def differentiate(e: int, attempt: int) -> set[Node]:
        src = equations[e]
        res = table.time_derivative(src.residual, flat.time)
        # (sized only in long searches: building the function costs time)
        if attempt > _SIZED_AFTER and _size(res) > MAX_EXPRESSION_NODES:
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
        equations.append(EquationInfo(res, src.label, src.component, src.base, src.order + 1))
        return unknown_nodes(res)

    graph = pantelides(
        [unknown_nodes(eq.residual) for eq in equations],
        (v for v in range(len(flat.variables)) if v not in known),
        differentiate,
        lambda i: flat.equations[i].description,
    )
    n_original = len(flat.equations)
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
        derivative_of=graph.derivative_of,
        highest=graph.highest,
        known_orders=known_orders,
        assignment=graph.assignment,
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
