"""Pass 5: state selection by dummy derivatives (Mattsson and Söderlind 1993).

After index reduction the system has more equations than its derivatives leave room for.
Level by level, from the highest differentiated form down: take the differentiated
equations at that level and the candidate derivatives (at the top level the highest
derivatives present; below, the anti-derivatives of the dummies chosen one level up);
pick as many candidates as there are equations such that the Jacobian of those equations
with respect to them is non-singular, and declare them *dummy derivatives* (plain
algebraic unknowns). The states are the remaining nodes whose derivative is present and
not a dummy. All equations, original and differentiated, are kept.

The choice uses the Jacobian at a point (column-pivoted QR, columns scaled by the
variables' nominal values): at the build, the start values. It is valid only where that
submatrix stays non-singular, so the simulator watches it against its alternatives (the
sets that differ by one candidate, :mod:`backsim.compiler.codegen`) and, where one of
them becomes much better conditioned, chooses again at the values of the run
(dynamic state selection, :func:`select_states` with ``point``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.linalg

from backsim.compiler.errors import StateSelectionError
from backsim.compiler.ir import IndexOneModel, Node, ReducedModel, SelectionLevel
from backsim.compiler.sampling import start_point
from backsim.compiler.symbols import SymbolTable

__all__ = ["select_states"]

_PREFERENCE = {"prefer": 1e-3, "default": 1.0, "avoid": 1e3}


def select_states(
    reduced: ReducedModel,
    t0: float = 0.0,
    point: dict[str, float] | None = None,
    preferences: bool = True,
) -> IndexOneModel:
    """Choose dummy derivatives and states; returns the index-1 model.

    ``point``: symbol name -> value where the choice is made (default: the start values
    at ``t0``); during a run, the values where the previous choice became ill-conditioned.
    ``preferences``: honour ``state_select="prefer"/"avoid"``; without, the choice is
    by conditioning alone (a preferred state that has become singular must yield).
    """
    flat = reduced.flat
    table = SymbolTable(flat)
    eqs = reduced.equations
    n_orig = len(reduced.differentiations)
    chains: list[list[int]] = []
    for i in range(n_orig):
        chain = [i]
        while reduced.derivative_of[chain[-1]] >= 0:
            chain.append(reduced.derivative_of[chain[-1]])
        chains.append(chain)

    if point is None:
        point = start_point(reduced, t0)
    dummies: set[Node] = set()
    levels: list[SelectionLevel] = []
    depth = 1
    group = [c[-1] for c in chains if len(c) > 1]
    cands: list[Node] = sorted(
        {
            n
            for e in group
            for n in table.nodes_in(eqs[e].residual)
            if n[0] in reduced.highest and n[1] == reduced.highest[n[0]] and n[1] >= 1
        }
    )
    while group:
        chosen = _choose(group, cands, reduced, table, point, preferences)
        dummies.update(chosen)
        levels.append(SelectionLevel(tuple(group), tuple(cands), tuple(chosen)))
        depth += 1
        group = [c[len(c) - depth] for c in chains if len(c) > depth]
        cands = sorted((v, k - 1) for v, k in chosen if k - 1 >= 1)

    states: list[Node] = []
    unknowns: list[Node] = []
    for v, h in sorted(reduced.highest.items()):
        for k in range(h + 1):
            node = (v, k)
            if k < h and (v, k + 1) not in dummies:
                states.append(node)
            else:
                unknowns.append(node)
    if len(unknowns) != len(eqs):
        raise StateSelectionError(
            f"internal error in state selection: {len(eqs)} equations for "
            f"{len(unknowns)} unknowns after choosing dummy derivatives"
        )
    return IndexOneModel(
        reduced=reduced,
        states=tuple(states),
        unknowns=tuple(unknowns),
        dummies=frozenset(dummies),
        levels=tuple(levels),
    )


def _choose(
    group: list[int],
    cands: list[Node],
    reduced: ReducedModel,
    table: SymbolTable,
    point: dict[str, float],
    preferences: bool = True,
) -> list[Node]:
    """Pick ``len(group)`` candidates with a well-conditioned Jacobian submatrix."""
    flat = reduced.flat
    m = len(group)
    if len(cands) < m:
        raise StateSelectionError(
            f"state selection failed: {m} differentiated equations but only {len(cands)} "
            "candidate derivatives",
            equations=tuple(reduced.equations[e].description for e in group),
        )
    jac = _numeric_jacobian(group, cands, reduced, table, point)
    weights = np.array(
        [
            flat.variables[v].nominal
            * (_PREFERENCE[flat.variables[v].state_select] if preferences else 1.0)
            for v, _ in cands
        ]
    )
    chosen = _pivot_columns(jac * weights, m)
    if chosen is None:
        # Singular at the start values: fall back to a generic (random) point, i.e. a
        # structural choice, and let the run-time check catch a bad one.
        rng = np.random.default_rng(12345)
        flat = reduced.flat
        modes = {m.symbol.name() for m in flat.modes}
        nominal = {
            sym.name(): flat.variables[v].nominal
            for v, syms in enumerate(flat.symbols)
            for sym in syms
        }
        generic = {}  # every switch on, every variable moved by its nominal size
        for k, v in point.items():
            if k in modes:
                generic[k] = 1.0
            elif k in nominal:
                generic[k] = v + 0.3 * nominal[k] * rng.standard_normal()
            else:
                generic[k] = v  # parameters and time stay exact
        jac = _numeric_jacobian(group, cands, reduced, table, generic)
        chosen = _pivot_columns(jac * weights, m)
    if chosen is None:
        raise StateSelectionError(
            "state selection failed: these differentiated equations are singular with "
            "respect to every choice of derivatives:\n"
            + "\n".join(f"  - {reduced.equations[e].description}" for e in group),
            equations=tuple(reduced.equations[e].description for e in group),
        )
    return [cands[j] for j in chosen]


def _numeric_jacobian(
    group: list[int],
    cands: list[Node],
    reduced: ReducedModel,
    table: SymbolTable,
    point: dict[str, float],
) -> np.ndarray:
    """The Jacobian of the equations ``group`` by the nodes ``cands`` at ``point``."""
    res = ca.vertcat(*[reduced.equations[e].residual for e in group])
    x = ca.vertcat(*[table.symbol(n) for n in cands])
    jac = ca.jacobian(res, x)
    syms = ca.symvar(jac)
    f = ca.Function("selection_jacobian", [ca.vertcat(*syms)] if syms else [ca.SX(0, 1)], [jac])
    vals = [point.get(s.name(), 0.0) for s in syms]
    return np.array(f(vals))


def _pivot_columns(jac: np.ndarray, m: int) -> list[int] | None:
    rows = np.max(np.abs(jac), axis=1)
    if np.any(rows == 0) or not np.all(np.isfinite(jac)):
        return None
    scaled = jac / rows[:, None]
    _, r, piv = scipy.linalg.qr(scaled, pivoting=True, mode="economic")
    diag = np.abs(np.diag(r))
    if len(diag) < m or diag[m - 1] <= 1e-10 * max(diag[0], 1e-300):
        return None
    return sorted(int(j) for j in piv[:m])
