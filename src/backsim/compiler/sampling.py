"""Points at which the passes evaluate Jacobians: the start values and random points.

Structure alone cannot tell a Jacobian that is singular everywhere (a cancellation) from
one that is singular only at some values (a point where the inverse ceases to exist).
Both questions are answered numerically: at the *start point* (variables at their start
values, derivatives 0, known signals from their sources) and at a few *random points*
(every variable and derivative moved by its nominal size, parameters and switch modes
kept). A matrix singular at every random point is singular identically (with
probability one for analytic entries); one singular at the start point only is singular
there.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

from backsim.compiler.errors import NonFiniteMatrixError
from backsim.compiler.ir import Node, ReducedModel
from backsim.compiler.symbols import SymbolTable
from backsim.compiler.tearing import solve_linear

__all__ = ["start_point", "random_points", "evaluate", "numerical_rank", "node_scale", "RANK_TOL"]

#: Relative size of the smallest singular value (rows and columns scaled) below which a
#: matrix counts as singular.
RANK_TOL = 1e-9
#: Rounds of row and column equilibration before the rank is read.
RUIZ_ROUNDS = 8


def start_point(reduced: ReducedModel, t0: float = 0.0) -> dict[str, float]:
    """Symbol name -> value at the start values: variables at ``start``, derivatives 0,
    parameters at their values, known signals from their sources at ``t0``, switch modes
    as their switching functions give there."""
    flat = reduced.flat
    values: dict[str, float] = {flat.time.name(): t0}
    for p, sym in zip(flat.parameters, flat.parameter_symbols):
        values[sym.name()] = p.value
    known = flat.known_index
    t, ts = ca.SX.sym("t"), ca.SX.sym("ts")
    for v, syms in enumerate(flat.symbols):
        for k, sym in enumerate(syms):
            values[sym.name()] = flat.variables[v].start if k == 0 else 0.0
        if v in known:
            sig = known[v].signal
            xs = ca.SX.sym("xs", sig.n_states)
            x0 = sig.initial_state(t0)
            for k in range(min(len(syms), int(min(sig.supplies, len(syms) - 1)) + 1)):
                f = ca.Function("s", [t, ts, xs], [sig.derivative(k, t, ts, xs)])
                values[syms[k].name()] = float(f(t0, t0 + 1e-9, x0))
    _pin(reduced, values)
    for mode in flat.modes:
        args = ca.symvar(mode.switching)
        g = ca.Function("switching", [ca.vertcat(*args)], [mode.switching]) if args else None
        value = float(g([values.get(s.name(), 0.0) for s in args])) if g else 0.0
        values[mode.symbol.name()] = 1.0 if value >= 0 else 0.0
    return values


def _pin(reduced: ReducedModel, values: dict[str, float]) -> None:
    """Replace start values of variables that an equation fixes by parameters alone.

    ``port.p == p_S`` pins a pressure: its start value is a guess, the equation is not.
    """
    flat = reduced.flat
    table = SymbolTable(flat)
    known = flat.known_index
    pinned: set[int] = set()
    for _ in range(5):
        changed = False
        for eq in flat.equations:
            nodes = [n for n in table.nodes_in(eq.residual) if n[0] not in known]
            free = [n for n in nodes if n[0] not in pinned]
            if len(free) != 1 or free[0][1] != 0 or any(n[1] != 0 for n in nodes):
                continue
            (v, _), sym = free[0], table.symbol(free[0])
            got = solve_linear(eq.residual, sym)
            if got is None:
                continue
            expr = got[0]
            syms = ca.symvar(expr)
            f = ca.Function("pin", [ca.vertcat(*syms)] if syms else [ca.SX(0, 1)], [expr])
            value = float(f([values.get(x.name(), 0.0) for x in syms]))
            if np.isfinite(value):
                values[sym.name()] = value
                pinned.add(v)
                changed = True
        if not changed:
            break


def random_points(
    reduced: ReducedModel, base: dict[str, float], n: int = 3, seed: int = 20170655
) -> list[dict[str, float]]:
    """``n`` points around ``base``: each variable node and known-signal node moved by
    ``nominal * U(-1, 1)``, time by ``U(0, 1)`` s, parameters as in ``base``; the switch
    modes all on at the first point and drawn at random at the others (a valve closed at
    the start must not make its Jacobian look singular everywhere).

    Variables with a declared ``min``/``max`` are drawn inside it. The seed is fixed: a
    build is reproducible.
    """
    flat = reduced.flat
    rng = np.random.default_rng(seed)
    nominal = {
        sym.name(): flat.variables[v].nominal for v, syms in enumerate(flat.symbols) for sym in syms
    }
    time_name = flat.time.name()
    modes = [m.symbol.name() for m in flat.modes]
    points = []
    ranges = _declared(reduced)
    for k in range(n):
        point = dict(base)
        for name, scale in nominal.items():
            lo, hi = ranges.get(name, (-np.inf, np.inf))
            centre = min(max(base.get(name, 0.0), lo), hi)
            a, b = max(centre - scale, lo), min(centre + scale, hi)
            point[name] = rng.uniform(a, b) if a < b else centre
        point[time_name] = base.get(time_name, 0.0) + rng.uniform(0.0, 1.0)
        for name in modes:
            point[name] = 1.0 if k == 0 else float(rng.integers(0, 2))
        points.append(point)
    return points


def _declared(reduced: ReducedModel) -> dict[str, tuple[float, float]]:
    """Declared min/max of the variables (order 0), bounds named by parameters resolved:
    samples stay inside the domain the model is written for (sqrt of a level >= 0)."""
    flat = reduced.flat
    values = {p.name: p.value for p in flat.parameters}
    out = {}
    for info, syms in zip(flat.variables, flat.symbols):
        lo = values.get(info.min) if isinstance(info.min, str) else info.min
        hi = values.get(info.max) if isinstance(info.max, str) else info.max
        if syms and (lo is not None or hi is not None):
            out[syms[0].name()] = (
                -np.inf if lo is None else float(lo),
                np.inf if hi is None else float(hi),
            )
    return out


def evaluate(
    matrix: ca.SX, points: Sequence[dict[str, float]], name: str = "jacobian"
) -> list[np.ndarray]:
    """Values of a symbolic matrix at each point (missing symbols count as 0)."""
    syms = ca.symvar(matrix)
    f = ca.Function(name, [ca.vertcat(*syms)] if syms else [ca.SX(0, 1)], [ca.densify(matrix)])
    names = [s.name() for s in syms]
    return [np.array(f([p.get(s, 0.0) for s in names]), dtype=float) for p in points]


def numerical_rank(
    matrix: np.ndarray,
    column_scale: np.ndarray | None = None,
    tol: float = RANK_TOL,
    row_scale: np.ndarray | None = None,
) -> tuple[int, np.ndarray, np.ndarray]:
    """Rank of a square matrix with rows and columns equilibrated.

    Columns are multiplied by ``column_scale`` (the nominal sizes of the unknowns) and
    rows divided by ``row_scale`` (default: their largest entry; pass the sizes at a
    reference point to see a row shrink), then the singular values are compared with
    ``tol`` times the largest. Returns ``(rank, left, right)``: a basis of the left null
    space (columns of ``left``, in the unscaled rows: ``left.T @ matrix == 0``) and of the
    right null space (columns of ``right``, in the unscaled columns).
    """
    m = np.asarray(matrix, dtype=float)
    cs = np.ones(m.shape[1]) if column_scale is None else np.asarray(column_scale, dtype=float)
    with np.errstate(all="ignore"):
        scaled = m * cs
        if row_scale is None:
            # Equilibrate rows and columns (Ruiz): a coefficient of 1e300 in one entry
            # must not make the others look like zeros.
            rows = np.ones(m.shape[0])
            for _ in range(RUIZ_ROUNDS):
                r = np.sqrt(np.max(np.abs(scaled), axis=1)) if m.size else np.zeros(0)
                r[~(r > 0)] = 1.0
                scaled = scaled / r[:, None]
                rows = rows * r
                c = np.sqrt(np.max(np.abs(scaled), axis=0)) if m.size else np.zeros(0)
                c[~(c > 0)] = 1.0
                scaled = scaled / c
                cs = cs / c
        else:
            rows = np.array(row_scale, dtype=float)
            rows[~(rows > 0)] = 1.0
            scaled = scaled / rows[:, None]
    if not (np.all(np.isfinite(scaled)) and np.all(np.isfinite(rows)) and np.all(np.isfinite(cs))):
        raise NonFiniteMatrixError("matrix with non-finite entries")
    u, s, vt = np.linalg.svd(scaled)
    top = s[0] if s.size else 0.0
    # With reference row sizes, the rows were of size 1 there: a row that has shrunk
    # counts against that size, not against the largest singular value now.
    ref = max(top, 1.0) if row_scale is not None else top
    rank = int(np.sum(s > tol * max(ref, 1e-300))) if top > 0 else 0
    left = u[:, rank:] / rows[:, None]
    right = vt[rank:].T * cs[:, None]
    return rank, left, right


def node_scale(reduced: ReducedModel, nodes: Sequence[Node]) -> np.ndarray:
    """Nominal sizes of ``nodes`` (a derivative takes its variable's nominal)."""
    flat = reduced.flat
    return np.array([flat.variables[v].nominal for v, _ in nodes], dtype=float)
