"""Pass 7: code generation into CasADi functions (parameters as run-time arguments).

Known signals are replaced by their sources' exact derivatives, explicitly solved
unknowns are substituted along the BLT order, and what is left is a semi-explicit
index-1 DAE for SUNDIALS::

    d(x)/dt = f(t, x, z, p),    0 = g(t, x, z, p)

where ``x`` holds the selected states and the signal states and ``z`` the tearing
variables. States and tears are scaled by their nominal values inside the solver.
``p`` is the vector of parameters followed by ``t_seg``, a time inside the current
segment between source discontinuities (see :mod:`backsim.model.signal`), and the mode
values of the locked switches (see :mod:`backsim.compiler.discontinuities`).

The initialization problem is generated the same way: all nodes are unknown, and the
initial conditions (fixed start values or steady state) are added; it is BLT-sorted
and torn, and each block is compiled into a function returning its residuals and
Jacobian for a block-by-block Newton solve at run time.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from backsim.compiler.blt import declared_ranges, sort_equations
from backsim.compiler.conversion import system_jacobian
from backsim.compiler.errors import BuildError
from backsim.compiler.initialization import initial_conditions
from backsim.compiler.ir import (
    Block,
    EquationInfo,
    FlatModel,
    IndexOneModel,
    Node,
    ParameterInfo,
    SortedModel,
)
from backsim.compiler.symbols import SymbolTable

__all__ = ["CompiledModel", "InitBlock", "generate", "INIT_MODES"]

INIT_MODES = ("steady", "start")
#: Torn loops up to this size have their Jacobian determinant watched during a run.
MAX_WATCHED_LOOP = 3
#: An alternative dummy-derivative set is taken where its scaled determinant is this
#: many times larger than the chosen one's (the hysteresis keeps the choice stable).
SWITCH_RATIO = 0.25
#: At most this many alternatives are watched per model.
MAX_STATE_WATCHES = 16


@dataclass(frozen=True, eq=False)
class InitBlock:
    """One step of the initialization: explicit values, or a Newton solve for tears."""

    function: ca.Function  # (tears, w, p_all, t, xs, x_start) -> (residual, jacobian, values)
    tears: tuple[int, ...]  # positions in w of the tear nodes
    targets: tuple[int, ...]  # positions in w of the values computed
    description: tuple[str, ...]  # equations of the block
    names: tuple[str, ...]  # unknowns of the block: tears, then computed values
    nominal: tuple[float, ...] = ()  # nominal values of the tears (Newton step scale)


@dataclass(frozen=True, eq=False)
class CompiledModel:
    """Everything the simulator needs; no symbolic work is left for a run."""

    sorted: SortedModel
    dae: dict[str, ca.SX]  # x, z, p, t, ode, alg (scaled)
    x_scale: np.ndarray
    z_scale: np.ndarray
    outputs: ca.Function  # (t, x, z, p) -> values of all output nodes (unscaled)
    output_names: tuple[str, ...]
    state_names: tuple[str, ...]
    tear_names: tuple[str, ...]
    parameter_names: tuple[str, ...]
    parameter_values: np.ndarray
    state_start: np.ndarray
    state_uses_start: tuple[bool, ...]  # whether a state's start value is an initial condition
    n_model_states: int
    signal_states: tuple[tuple[int, int], ...]  # (offset, n) per known signal
    init_blocks: tuple[InitBlock, ...]
    reinit_blocks: tuple[InitBlock, ...]  # all states held: consistent restart after a jump
    init_from_outputs: np.ndarray  # positions in the outputs of each init node
    init_nodes: tuple[str, ...]
    init_state_pos: tuple[int, ...]  # positions in w of the model states
    init_tear_pos: tuple[int, ...]  # positions in w of the DAE tears
    init_mode: str
    init_guess: np.ndarray  # start values of all init nodes
    breakpoints: tuple[float, ...]
    switching: ca.Function  # (t, x, z, p) -> switching functions of the modes
    init_switching: ca.Function  # (w, p, t, xs) -> switching functions at the start
    n_parameters: int
    health: ca.Function  # (t, x, z, p) -> coefficients of explicit solves that may vanish
    health_labels: tuple[str, ...]
    torn_blocks: tuple[tuple[str, tuple[int, ...], tuple[int, ...]], ...]  # alg rows, z cols
    linearization: ca.Function  # (t, x_scaled, z_scaled, p) -> f_x, f_z, g_x, g_z
    #: The system Jacobian (:mod:`backsim.compiler.conversion`) of the highest derivatives:
    #: (w, p, t, xs) -> J, w the initialization nodes. Singular: no inverse there.
    invertibility: ca.Function
    #: (parameters) -> each divisor that depends on parameters only; zero with the values
    #: of a run means that run cannot use this tearing (checked before it starts).
    parameter_pivots: ca.Function
    parameter_pivot_labels: tuple[str, ...]
    #: (t, x_scaled, z_scaled, p) -> determinant of each small torn loop's Jacobian: a
    #: sign change is a point where the loop is singular (watched as a root at run time).
    singular_watch: ca.Function
    singular_watch_labels: tuple[str, ...]
    #: (t, x_scaled, z_scaled, p) -> |det| of the chosen dummy-derivative submatrix minus
    #: SWITCH_RATIO times that of an alternative set: negative where the alternative is
    #: much better conditioned (then the states are chosen again, at the run's values).
    state_watch: ca.Function
    state_watch_labels: tuple[str, ...]
    invertibility_rows: tuple[str, ...]  # each row: its equation, differentiated
    invertibility_outputs: tuple[tuple[str, ...], ...]  # prescribed derivatives in each row
    invertibility_columns: tuple[str, ...]  # each column: an unknown's highest derivative
    invertibility_scale: np.ndarray  # nominal sizes of the columns
    invertibility_used: tuple[str, ...]  # the variables the entries depend on
    invertibility_uses: tuple[tuple[int, ...], ...]  # per row: which of those it uses
    #: The DAE before the known signals are put in, unscaled, for a linearization with
    #: respect to them (:mod:`backsim.simulate.linearize`): (t, x_model, z, p, known) ->
    #: (d(x_model)/dt, alg, the unknown outputs, the switching functions), ``x_model`` the
    #: first ``n_model_states`` states, ``known`` the values of the known signals in the
    #: order of the last names of ``output_names``.
    open_dae: ca.Function

    @property
    def parameters(self) -> tuple[ParameterInfo, ...]:
        """What was declared about each run-time parameter, in the order of
        ``parameter_names``: unit, owner component and admissible values (``domain``)."""
        return self.sorted.model.flat.parameters


def generate(sorted_model: SortedModel, init: str = "steady") -> CompiledModel:
    """Generate the DAE, output and initialization functions of a sorted model."""
    if init not in INIT_MODES:
        raise BuildError(f"init must be one of {INIT_MODES}, got {init!r}")
    model = sorted_model.model
    flat = model.flat
    table = SymbolTable(flat)
    t = flat.time
    t_seg = ca.SX.sym("t_seg")
    p = ca.vertcat(*flat.parameter_symbols) if flat.parameter_symbols else ca.SX(0, 1)
    modes = ca.vertcat(*flat.mode_symbols) if flat.modes else ca.SX(0, 1)
    p_all = ca.vertcat(p, t_seg, modes)

    # Signal states and the exact expressions of known signals and their derivatives.
    known_syms: list[ca.SX] = []
    known_defs: list[ca.SX] = []
    xs_parts, xs_rhs, signal_states = [], [], []
    offset = 0
    for ks in flat.known:
        n = ks.signal.n_states
        xs_k = ca.SX.sym(f"signal{ks.variable}", n)
        xs_parts.append(xs_k)
        xs_rhs.append(ks.signal.state_rhs(t, t_seg, xs_k))
        signal_states.append((offset, n))
        offset += n
        order = model.reduced.known_orders.get(ks.variable, 0)
        for k in range(order + 1):
            known_syms.append(table.symbol((ks.variable, k)))
            # densify: a derivative that is structurally zero (a ramp's second) is SX(00)
            known_defs.append(ca.densify(ca.SX(ks.signal.derivative(k, t, t_seg, xs_k))))
    xs = ca.vertcat(*xs_parts) if xs_parts else ca.SX(0, 1)

    states = list(model.states)
    x_model = [table.symbol(n) for n in states]
    tears = [n for b in sorted_model.blocks for n in b.tears]
    z_syms = [table.symbol(n) for n in tears]
    solved = [(table.symbol(n), e) for b in sorted_model.blocks for _, n, e in b.solved]
    residuals = [model.equations[i].residual for b in sorted_model.blocks for i in b.residuals]

    out_nodes = _output_nodes(model)
    out_syms = [table.symbol(n) for n in out_nodes]
    ode_syms = [table.symbol((v, k + 1)) for v, k in states]

    switching = [m.switching for m in flat.modes]
    # Coefficients of explicit solves that could vanish during a run (run-time health).
    health_exprs, health_labels = [], []
    safe = set(table.parameters)
    for b in sorted_model.blocks:
        for i, node, _ in b.solved:
            coef = ca.jacobian(model.equations[i].residual, table.symbol(node))
            if any(sym.name() not in safe for sym in ca.symvar(coef)):
                health_exprs.append(coef)
                health_labels.append(
                    f"solving {flat.node_name(node)} from [{model.equations[i].description}] "
                    f"(coefficient {_short(coef)})"
                )
    select_exprs, select_labels = _selection_watch(model, table)
    ex = ode_syms + residuals + out_syms + switching + health_exprs + select_exprs
    # Solved unknowns first (sequentially), then the sources' expressions: those may
    # contain interpolant calls, which substitute_inplace cannot handle.
    if solved:
        _, ex = ca.substitute_inplace([s for s, _ in solved], [e for _, e in solved], ex, False)
    open_ex = ex  # before the known signals are put in (open_dae)
    if known_syms:
        ex = ca.substitute(ex, known_syms, known_defs)
    ode = ex[: len(states)]
    alg = ex[len(states) : len(states) + len(residuals)]
    outs = ex[len(states) + len(residuals) : len(states) + len(residuals) + len(out_syms)]
    n_g = len(states) + len(residuals) + len(out_syms)
    g_exprs = ex[n_g : n_g + len(switching)]
    h_exprs = ex[n_g + len(switching) : n_g + len(switching) + len(health_exprs)]
    s_exprs = ex[n_g + len(switching) + len(health_exprs) :]

    x_all = ca.vertcat(*x_model, xs)
    x_scale = np.array(
        [flat.variables[v].nominal for v, _ in states] + [1.0] * xs.numel(), dtype=float
    )
    z_scale = np.array([flat.variables[v].nominal for v, _ in tears], dtype=float)
    if x_all.numel() == 0:  # a purely algebraic model: integrate a dummy state
        x_all = ca.SX.sym("dummy_state")
        ode, xs_rhs, x_scale = [ca.SX(0)], [], np.ones(1)
    z_all = ca.vertcat(*z_syms) if z_syms else ca.SX(0, 1)
    xt = ca.SX.sym("x_scaled", x_all.numel())
    zt = ca.SX.sym("z_scaled", z_all.numel())
    unscale = [x_all, z_all], [xt * x_scale, zt * z_scale]
    ode_all = ca.vertcat(*ode, *xs_rhs) / x_scale
    dae = {
        "x": xt,
        "z": zt,
        "p": p_all,
        "t": t,
        "ode": ca.substitute([ode_all], *unscale)[0],
        "alg": ca.substitute([ca.vertcat(*alg)], *unscale)[0] if alg else ca.SX(0, 1),
    }
    outputs = ca.Function(
        "outputs",
        [t, x_all, z_all, p_all],
        [ca.vertcat(*outs, *known_defs)],  # unknown nodes, then the known signals
    )
    _require_computed(
        [(m.text, g) for m, g in zip(flat.modes, g_exprs)], [t, x_all, z_all, p_all], "switch"
    )
    n_x, n_xz, n_s = len(states), len(states) + len(residuals), n_g + len(switching)
    parts = (open_ex[:n_x], open_ex[n_x:n_xz], open_ex[n_xz:n_g], open_ex[n_g:n_s])
    open_dae = ca.Function(
        "open_dae",
        [t, _column(x_model), _column(z_syms), p_all, _column(known_syms)],
        [_column(part) for part in parts],
    )
    g_fun = ca.Function(
        "switching", [t, x_all, z_all, p_all], [ca.vertcat(*g_exprs) if g_exprs else ca.SX(0, 1)]
    )
    health = ca.Function(
        "health", [t, x_all, z_all, p_all], [ca.vertcat(*h_exprs) if h_exprs else ca.SX(0, 1)]
    )
    linearization = ca.Function(
        "linearization",
        [t, xt, zt, p_all],
        [
            ca.jacobian(dae["ode"], xt),
            ca.jacobian(dae["ode"], zt),
            ca.jacobian(dae["alg"], xt),
            ca.jacobian(dae["alg"], zt),
        ],
    )
    torn: list[tuple[str, tuple[int, ...], tuple[int, ...]]] = []
    row = col = 0
    for b in sorted_model.blocks:
        if b.tears:
            label = "; ".join(model.equations[i].description for i in b.residuals)
            names = ", ".join(flat.node_name(n) for n in b.tears)
            torn.append(
                (
                    f"the loop of [{label}] for {names}",
                    tuple(range(row, row + len(b.residuals))),
                    tuple(range(col, col + len(b.tears))),
                )
            )
            row += len(b.residuals)
            col += len(b.tears)
    dets, det_labels = [], []
    z_all_s = dae["z"]
    for label, rows, cols in torn:
        if len(rows) > MAX_WATCHED_LOOP:
            continue
        sub = ca.jacobian(dae["alg"][list(rows)], z_all_s[list(cols)])
        det = ca.det(sub) if len(rows) > 1 else sub
        if not det.is_constant():
            dets.append(det)
            det_labels.append(label)
    state_watch = ca.Function(
        "state_watch",
        [t, xt, zt, p_all],
        [ca.substitute([ca.vertcat(*s_exprs)], *unscale)[0] if s_exprs else ca.SX(0, 1)],
    )
    singular_watch = ca.Function(
        "singular_watch", [t, xt, zt, p_all], [ca.vertcat(*dets) if dets else ca.SX(0, 1)]
    )
    known_names = [flat.node_name(table.node(s)) for s in known_syms]  # type: ignore[arg-type]
    output_names = tuple(flat.node_name(n) for n in out_nodes) + tuple(known_names)

    init_blocks, init_g, init_nodes, state_pos, tear_pos, init_pivots = _initialization(
        sorted_model, table, init, known_syms, known_defs, t, xs, p_all
    )
    pivots = _parameter_pivots(sorted_model.blocks, model.equations, table, flat)
    seen: dict[str, ca.SX] = {}
    for coef, label in pivots + init_pivots:
        seen.setdefault(label, coef)
    parameter_pivots = ca.Function(
        "parameter_pivots", [p], [ca.vertcat(*seen.values()) if seen else ca.SX(0, 1)]
    )
    invert = _invertibility(sorted_model, table, known_syms, known_defs, t, xs, p_all)
    # Re-initialization after a discontinuity: every state keeps its value.
    reinit_blocks = _initialization(
        sorted_model, table, "start", known_syms, known_defs, t, xs, p_all, fixed_states=True
    )[0]
    out_index = {name: i for i, name in enumerate(output_names)}
    breaks = sorted({b for ks in flat.known for b in ks.signal.breakpoints()})
    return CompiledModel(
        sorted=sorted_model,
        dae=dae,
        x_scale=x_scale,
        z_scale=z_scale,
        outputs=outputs,
        output_names=output_names,
        state_names=tuple(flat.node_name(n) for n in states),
        tear_names=tuple(flat.node_name(n) for n in tears),
        parameter_names=tuple(pi.name for pi in flat.parameters),
        parameter_values=np.array([pi.value for pi in flat.parameters], dtype=float),
        state_start=np.array([_start(flat, n) for n in states], dtype=float),
        state_uses_start=tuple(
            init == "start" or (k == 0 and flat.variables[v].fixed) for v, k in states
        ),
        n_model_states=len(states),
        signal_states=tuple(signal_states),
        init_blocks=init_blocks,
        reinit_blocks=reinit_blocks,
        init_from_outputs=np.array([out_index[n] for n in init_nodes], dtype=int),
        init_nodes=init_nodes,
        init_state_pos=state_pos,
        init_tear_pos=tear_pos,
        init_mode=init,
        init_guess=np.array([_start(flat, _node_of(table, n)) for n in init_nodes]),
        breakpoints=tuple(breaks),
        switching=g_fun,
        init_switching=init_g,
        n_parameters=len(flat.parameters),
        health=health,
        health_labels=tuple(health_labels),
        torn_blocks=tuple(torn),
        linearization=linearization,
        parameter_pivots=parameter_pivots,
        parameter_pivot_labels=tuple(seen),
        singular_watch=singular_watch,
        state_watch=state_watch,
        state_watch_labels=tuple(select_labels),
        singular_watch_labels=tuple(det_labels),
        **invert,
        open_dae=open_dae,
    )


def _abs_det(matrix: ca.SX) -> ca.SX | None:
    """|det| of a square symbolic matrix, or None if too large to write out.

    Rows with a constant non-zero entry are eliminated first (Gaussian elimination on
    constant pivots keeps the expressions small: the rows of ``v = der(x)`` in a
    mechanism); the rest, up to :data:`MAX_WATCHED_LOOP` rows, is expanded.
    """
    m = ca.SX(matrix)
    rows, cols = list(range(m.size1())), list(range(m.size2()))
    factor = 1.0
    progress = True
    while progress and rows:
        progress = False
        for r in rows:
            pivot = next((c for c in cols if m[r, c].is_constant() and float(m[r, c]) != 0.0), None)
            if pivot is None:
                continue
            e = float(m[r, pivot])
            others = [c for c in cols if c != pivot]
            for r2 in rows:
                if r2 != r and not m[r2, pivot].is_zero():
                    ratio = m[r2, pivot] / e
                    for c in others:
                        m[r2, c] = ca.simplify(m[r2, c] - ratio * m[r, c])
                    m[r2, pivot] = 0
            factor *= abs(e)
            rows.remove(r)
            cols.remove(pivot)
            progress = True
            break
    if not rows:
        return ca.SX(factor)
    if len(rows) > MAX_WATCHED_LOOP:
        return None
    rest = m[rows, cols]
    return factor * ca.fabs(ca.det(rest) if len(rows) > 1 else rest[0, 0])


def _selection_watch(model: IndexOneModel, table: SymbolTable) -> tuple[list, list[str]]:
    """For each selection level with a choice (more candidates than equations, at most
    :data:`MAX_WATCHED_LOOP` equations): |det J_D| - SWITCH_RATIO |det J_D'| for each set
    D' that differs from the chosen D by one candidate (columns scaled by nominal)."""
    flat = model.flat
    exprs, labels = [], []
    for level in model.levels:
        m = len(level.equations)
        if len(level.candidates) <= m:
            continue
        res = ca.vertcat(*[model.equations[e].residual for e in level.equations])
        jac = ca.jacobian(res, ca.vertcat(*[table.symbol(n) for n in level.candidates]))
        scale = [flat.variables[v].nominal for v, _ in level.candidates]
        jac = jac @ ca.diag(ca.DM(scale))
        chosen = [level.candidates.index(n) for n in level.dummies]

        def det(idx: list[int], jac: ca.SX = jac) -> ca.SX | None:
            return _abs_det(jac[:, idx])

        now = det(chosen)
        if now is None:
            continue
        for k in range(m):
            for j in range(len(level.candidates)):
                if j in chosen:
                    continue
                other = [*chosen[:k], j, *chosen[k + 1 :]]
                alt = det(sorted(other))
                if alt is None:
                    continue
                g = now - SWITCH_RATIO * alt
                if g.is_constant():
                    continue
                exprs.append(g)
                labels.append(
                    f"{flat.node_name(level.candidates[chosen[k]])} as a dummy derivative "
                    f"against {flat.node_name(level.candidates[j])}"
                )
                if len(exprs) >= MAX_STATE_WATCHES:
                    return exprs, labels
    return exprs, labels


def _invertibility(
    sorted_model: SortedModel,
    table: SymbolTable,
    known_syms: list[ca.SX],
    known_defs: list[ca.SX],
    t: ca.SX,
    xs: ca.SX,
    p: ca.SX,
) -> dict[str, Any]:
    """The system Jacobian as a function of the initialization nodes (run-time check),
    with the values of the variables its entries depend on (for the message)."""
    model = sorted_model.model
    flat = model.flat
    sj = system_jacobian(model.reduced)
    nodes = sorted(set(model.states) | set(model.unknowns))
    w = ca.SX.sym("w", len(nodes))
    old = [*known_syms, *[table.symbol(n) for n in nodes]]
    new = [*known_defs, *[w[i] for i in range(len(nodes))]]
    used = sorted({s.name(): s for s in ca.symvar(sj.matrix) if table.node(s) is not None}.items())
    index = {name: i for i, (name, _) in enumerate(used)}
    exprs = [ca.densify(sj.matrix), *[sym for _, sym in used]]
    exprs = ca.substitute(exprs, old, new) if old else exprs
    prescribed = {k.variable for k in flat.known if flat.variables[k.variable].causality != "input"}
    outputs, uses = [], []
    for r, e in enumerate(sj.rows):
        present: dict[int, int] = {}
        for v, k in table.nodes_in(model.equations[e].residual):
            if v in prescribed:
                present[v] = max(present.get(v, 0), k)
        outputs.append(tuple(flat.node_name((v, k)) for v, k in sorted(present.items())))
        names = {s.name() for s in ca.symvar(sj.matrix[r, :])}
        uses.append(tuple(index[n] for n in sorted(names) if n in index))
    used_values = ca.vertcat(*exprs[1:]) if used else ca.SX(0, 1)
    return {
        "invertibility": ca.Function("invertibility", [w, p, t, xs], [exprs[0], used_values]),
        "invertibility_rows": tuple(model.equations[e].description for e in sj.rows),
        "invertibility_outputs": tuple(outputs),
        "invertibility_columns": tuple(flat.node_name(n) for n in sj.columns),
        "invertibility_scale": np.array([flat.variables[v].nominal for v, _ in sj.columns]),
        "invertibility_used": tuple(name for name, _ in used),
        "invertibility_uses": tuple(uses),
    }


def _column(items: Sequence[ca.SX]) -> ca.SX:
    """The column of ``items`` (an empty column for none)."""
    return ca.vertcat(*items) if len(items) else ca.SX(0, 1)


def _require_computed(
    items: Iterable[tuple[str, ca.SX]], inputs: Iterable[ca.SX], what: str
) -> None:
    """Each expression must use only the inputs given: a switch whose condition holds a
    derivative the model never computes (``if_else(der(x, 2) >= t, ...)`` with ``x``
    algebraic) cannot be evaluated."""
    known = {s.name() for i in inputs for s in ca.symvar(i)}
    for text, expr in items:
        free = sorted({s.name() for s in ca.symvar(expr)} - known)
        if free:
            raise BuildError(
                f"the {what} {text} uses {', '.join(free)}, which the model does not "
                "compute (no equation determines it after index reduction). Write the "
                f"{what} in terms of variables the model has, or add the equation that "
                "defines it."
            )


def _output_nodes(model: IndexOneModel) -> list[Node]:
    """Every node of the model, in a fixed order (the columns of the results)."""
    return sorted(set(model.states) | set(model.unknowns))


def _start(flat: FlatModel, node: Node) -> float:
    v, k = node
    return flat.variables[v].start if k == 0 else 0.0


def _initialization(
    sorted_model: SortedModel,
    table: SymbolTable,
    mode: str,
    known_syms: list[ca.SX],
    known_defs: list[ca.SX],
    t: ca.SX,
    xs: ca.SX,
    p: ca.SX,
    fixed_states: bool = False,
) -> tuple[
    tuple[InitBlock, ...],
    ca.Function,
    tuple[str, ...],
    tuple[int, ...],
    tuple[int, ...],
    list[tuple[ca.SX, str]],
]:
    """Build the block-by-block initialization problem (``fixed_states``: the restart
    problem with every state held; its functions are named ``reinit_*``, so that both
    can be compiled into one library)."""
    prefix = "reinit" if fixed_states else "init"
    model = sorted_model.model
    flat = model.flat
    states = list(model.states)
    x_start = ca.SX.sym("x_start", len(states))
    conditions = initial_conditions(model, table, mode, x_start, fixed_states=fixed_states)
    equations = list(model.equations) + conditions
    nodes = sorted(set(states) | set(model.unknowns))
    try:
        blocks = sort_equations(
            equations, nodes, table, flat.node_name, declared_ranges(flat, sorted_model.t0)
        )
    except BuildError as err:
        raise BuildError(
            "the initialization problem is singular: the initial conditions "
            f"({mode}) do not fix the states {', '.join(flat.node_name(n) for n in states)}."
            " Set fixed=True on the start value of a variable that the steady state leaves"
            " free (e.g. a position), or use init='start'.\n" + str(err)
        ) from None

    pos = {n: i for i, n in enumerate(nodes)}
    w = ca.SX.sym("w", len(nodes))
    node_syms = [table.symbol(n) for n in nodes]
    # Every symbol a block uses but does not compute is read from w.
    base_v = known_syms + node_syms
    base_d = known_defs + [w[i] for i in range(len(nodes))]
    out: list[InitBlock] = []
    pending: list = []  # consecutive explicit blocks, merged into one function

    def flush() -> None:
        if not pending:
            return
        syms = [table.symbol(n) for _, n, _ in pending]
        exprs = [e for _, _, e in pending]
        vals, _ = ca.substitute_inplace(syms, exprs, [], False)
        vals = ca.substitute(vals, base_v, base_d)
        f = ca.Function(
            f"{prefix}_explicit{len(out)}",
            [ca.SX(0, 1), w, p, t, xs, x_start],
            [ca.SX(0, 1), ca.SX(0, 0), ca.vertcat(*vals)],
        )
        out.append(
            InitBlock(
                f,
                (),
                tuple(pos[n] for _, n, _ in pending),
                tuple(equations[i].description for i, _, _ in pending),
                tuple(flat.node_name(n) for _, n, _ in pending),
            )
        )
        pending.clear()

    for b in blocks:
        if not b.tears:
            pending.extend(b.solved)
            continue
        flush()
        tz = ca.SX.sym("tears", len(b.tears))
        syms = [table.symbol(n) for _, n, _ in b.solved]
        exprs = [e for _, _, e in b.solved]
        res = [equations[i].residual for i in b.residuals]
        vals, res = ca.substitute_inplace(syms, exprs, res, False)
        tear_syms = [table.symbol(n) for n in b.tears]
        keep = [(s, d) for s, d in zip(base_v, base_d) if not _in(s, tear_syms)]
        res = ca.substitute(res, tear_syms, [tz[i] for i in range(len(b.tears))])
        if vals:
            vals = ca.substitute(vals, tear_syms, [tz[i] for i in range(len(b.tears))])
        res = ca.substitute(res, [s for s, _ in keep], [d for _, d in keep])
        if vals:  # a block of tears only solves nothing explicitly
            vals = ca.substitute(vals, [s for s, _ in keep], [d for _, d in keep])
        r = ca.vertcat(*res)
        f = ca.Function(
            f"{prefix}_block{len(out)}",
            [tz, w, p, t, xs, x_start],
            [r, ca.densify(ca.jacobian(r, tz)), ca.vertcat(*vals) if vals else ca.SX(0, 1)],
        )
        out.append(
            InitBlock(
                f,
                tuple(pos[n] for n in b.tears),
                tuple(pos[n] for _, n, _ in b.solved),
                tuple(equations[i].description for i in b.equations),
                tuple(flat.node_name(n) for n in (*b.tears, *(n for _, n, _ in b.solved))),
                tuple(flat.variables[v].nominal for v, _ in b.tears),
            )
        )
    flush()
    dae_tears = [n for blk in sorted_model.blocks for n in blk.tears]
    g = [m.switching for m in flat.modes]
    g = ca.substitute(g, base_v, base_d) if g else []
    init_g = ca.Function("init_switching", [w, p, t, xs], [ca.vertcat(*g) if g else ca.SX(0, 1)])
    return (
        tuple(out),
        init_g,
        tuple(flat.node_name(n) for n in nodes),
        tuple(pos[n] for n in states),
        tuple(pos[n] for n in dae_tears),
        _parameter_pivots(blocks, equations, table, flat),
    )


def _parameter_pivots(
    blocks: Iterable[Block],
    equations: Sequence[EquationInfo],
    table: SymbolTable,
    flat: FlatModel,
) -> list[tuple[ca.SX, str]]:
    """Divisors of explicit solves that depend on parameters only (not constants): they
    are checked with the parameter values of each run."""
    params = set(table.parameters)
    out = []
    for b in blocks:
        for i, node, _ in b.solved:
            coef = ca.jacobian(equations[i].residual, table.symbol(node))
            names = {s.name() for s in ca.symvar(coef)}
            if names and names <= params:
                label = (
                    f"{flat.node_name(node)} is solved from [{equations[i].description}] "
                    f"by dividing by {_short(coef)}"
                )
                out.append((coef, label))
    return out


def _short(expr: ca.SX, limit: int = 80) -> str:
    text = str(expr)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _node_of(table: SymbolTable, name: str) -> Node:
    node = table.node_by_name(name)
    assert node is not None
    return node


def _in(sym: ca.SX, group: list[ca.SX]) -> bool:
    name = sym.name()
    return any(g.name() == name for g in group)
