"""Pass 6: block-lower-triangular (BLT) sorting with tearing.

Equations are matched to unknowns, the dependency graph "equation j needs the unknown
that equation i solves" is split into strongly connected components (Tarjan's algorithm,
as implemented by networkx), and the components are ordered topologically. Each block is
then torn (:mod:`backsim.compiler.tearing`) so that its Newton system is small.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import casadi as ca
import networkx as nx

from backsim.compiler.errors import GraphError, StructuralError
from backsim.compiler.intervals import Interval, Ranges, excludes_zero
from backsim.compiler.ir import Block, EquationInfo, FlatModel, IndexOneModel, Node, SortedModel
from backsim.compiler.matching import maximum_matching
from backsim.compiler.symbols import SymbolTable
from backsim.compiler.tearing import tear

__all__ = [
    "sort_blocks",
    "block_triangular",
    "sort_equations",
    "declared_ranges",
    "pivot_proofs",
    "failed_proofs",
    "PivotProofs",
]


def block_triangular(incidence: list[set[int]], n_vars: int) -> list[tuple[list[int], list[int]]]:
    """BLT decomposition of a square structurally regular system.

    ``incidence[i]`` holds the unknown indices of equation ``i``. Returns the blocks
    ``(equations, unknowns)`` in an order in which each block only needs unknowns of
    earlier blocks. Raises :class:`GraphError` (a ``ValueError``) if no perfect matching exists.
    """
    e2v, v2e = maximum_matching(incidence, n_vars)
    if len(e2v) != len(incidence) or len(incidence) != n_vars:
        raise GraphError("no perfect matching")
    g = nx.DiGraph()
    g.add_nodes_from(range(len(incidence)))
    for i, vs in enumerate(incidence):
        for j in vs:
            src = v2e[j]
            if src != i:
                g.add_edge(src, i)  # i needs the unknown solved by src
    cond = nx.condensation(g)
    blocks = []
    for c in nx.lexicographical_topological_sort(cond):
        members = sorted(cond.nodes[c]["members"])
        blocks.append((members, [e2v[i] for i in members]))
    return blocks


def sort_equations(
    equations: list[EquationInfo],
    unknowns: list[Node],
    table: SymbolTable,
    describe: Callable[[Node], str],
    declared: Mapping[str, Interval],
) -> tuple[Block, ...]:
    """BLT-sort and tear ``equations`` for ``unknowns``; returns the torn blocks.

    ``declared``: symbol name -> interval it stays in (:func:`declared_ranges`), the
    ground of the tearing pivots' proofs.
    """
    col = {n: j for j, n in enumerate(unknowns)}
    incidence = [{col[n] for n in table.nodes_in(eq.residual) if n in col} for eq in equations]
    try:
        parts = block_triangular(incidence, len(unknowns))
    except ValueError:
        e2v, _ = maximum_matching(incidence, len(unknowns))
        lonely_e = [equations[i].description for i in range(len(equations)) if i not in e2v]
        matched = set(e2v.values())
        lonely_v = [describe(unknowns[j]) for j in range(len(unknowns)) if j not in matched]
        raise StructuralError(
            "the index-reduced system is structurally singular (the state selection left "
            "equations without unknowns):\n"
            + "\n".join(f"  - {d}" for d in lonely_e)
            + ("\n  unknowns not determined: " + ", ".join(lonely_v) if lonely_v else ""),
            equations=tuple(lonely_e),
            variables=tuple(lonely_v),
        ) from None
    safe = frozenset(table.parameters)
    risky = table.risky_names()
    ranges = Ranges(declared)
    blocks = []
    for eq_idx, var_idx in parts:
        nodes = [unknowns[j] for j in var_idx]
        residuals = [equations[i].residual for i in eq_idx]
        syms = [table.symbol(n) for n in nodes]
        solved, tears, res_idx = tear(residuals, syms, safe, risky, ranges)
        for _, j, expr in solved:  # ranges of later pivots, computed when asked for
            ranges.define(syms[j].name(), expr)
        blocks.append(
            Block(
                equations=tuple(eq_idx),
                unknowns=tuple(nodes),
                solved=tuple((eq_idx[i], nodes[j], expr) for i, j, expr in solved),
                tears=tuple(nodes[j] for j in tears),
                residuals=tuple(eq_idx[i] for i in res_idx),
            )
        )
    return tuple(blocks)


def declared_ranges(
    flat: FlatModel, t0: float = 0.0, parameters: Mapping[str, float] | None = None
) -> dict[str, Interval]:
    """Intervals the symbols stay in: parameters at their values (``parameters``
    overrides the declared ones, by name), variables (order 0) within their declared
    ``min``/``max`` (a bound may name a parameter), switch modes in [0, 1], time from
    ``t0`` on. Derivatives are unbounded."""
    values = {p.name: p.value for p in flat.parameters}
    values.update(parameters or {})
    out: dict[str, Interval] = {}
    for sym, p in zip(flat.parameter_symbols, flat.parameters):
        out[sym.name()] = (values[p.name], values[p.name])

    def limit(bound: float | str | None, default: float) -> float:
        if bound is None:
            return default
        value = values.get(bound) if isinstance(bound, str) else float(bound)
        return default if value is None else float(value)

    for info, syms in zip(flat.variables, flat.symbols):
        if syms:
            out[syms[0].name()] = (limit(info.min, -math.inf), limit(info.max, math.inf))
    for m in flat.modes:
        out[m.symbol.name()] = (0.0, 1.0)
    out[flat.time.name()] = (t0, math.inf)
    return out


def sort_blocks(model: IndexOneModel, t0: float = 0.0) -> SortedModel:
    """BLT-sort the index-1 model for its unknowns (states are inputs); ``t0`` is the
    start time (time-dependent pivots are proven for t >= t0)."""
    table = SymbolTable(model.flat)
    blocks = sort_equations(
        list(model.equations),
        list(model.unknowns),
        table,
        model.flat.node_name,
        declared_ranges(model.flat, t0),
    )
    return SortedModel(model=model, blocks=blocks, t0=t0)


@dataclass(frozen=True, eq=False)
class PivotProofs:
    """What the tearing of a sorted model relied on: in BLT order, each explicit solve
    (``name = expr``) and, for each divisor made of variables, the coefficient that the
    declared ranges proved non-zero (with the parameter values of the build)."""

    steps: tuple[tuple[str, str, ca.SX], ...]  # ("define", name, expr) | ("prove", label, coef)


def pivot_proofs(sorted_model: SortedModel) -> PivotProofs:
    """The proofs behind ``sorted_model``'s explicit solves (:func:`failed_proofs`)."""
    model = sorted_model.model
    flat = model.flat
    table = SymbolTable(flat)
    safe = set(table.parameters)
    steps: list[tuple[str, str, ca.SX]] = []
    for b in sorted_model.blocks:
        for i, node, expr in b.solved:
            coef = ca.jacobian(model.equations[i].residual, table.symbol(node))
            if any(s.name() not in safe for s in ca.symvar(coef)):
                label = f"{flat.node_name(node)} from [{model.equations[i].description}]"
                steps.append(("prove", label, coef))
            steps.append(("define", table.symbol(node).name(), expr))
    return PivotProofs(tuple(steps))


def failed_proofs(
    proofs: PivotProofs, sorted_model: SortedModel, parameters: Mapping[str, float]
) -> list[str]:
    """The explicit solves whose divisor is no longer proven non-zero with other
    parameter values (the tearing was decided with the build's values)."""
    ranges = Ranges(declared_ranges(sorted_model.model.flat, sorted_model.t0, parameters))
    failed = []
    for kind, name, expr in proofs.steps:
        if kind == "define":
            ranges.define(name, expr)
        elif not excludes_zero(expr, ranges):
            failed.append(name)
    return failed
