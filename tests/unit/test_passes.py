"""Each compiler pass alone, on small systems with hand-derived answers."""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import backsim as bs
from backsim.compiler import (
    check_structure,
    compile_model,
    eliminate_aliases,
    flatten,
    lock_modes,
    reduce_index,
    select_states,
    sort_blocks,
)
from backsim.compiler.blt import block_triangular
from backsim.compiler.ir import Node
from backsim.compiler.matching import augment, maximum_matching, unmarked
from backsim.compiler.pantelides import pantelides
from backsim.compiler.pipeline import PASSES
from backsim.compiler.smoothness import NonSmoothWarning
from backsim.compiler.tearing import solve_linear, tear
from backsim.library.signals import Constant
from conftest import CartesianPendulum


# --- a tiny electrical domain to exercise connectors and hierarchy ---------------------
class Pin(bs.Connector):
    def __init__(self, name: str):
        super().__init__(name)
        self.v = self.potential("v", unit="V")
        self.i = self.flow("i", unit="A")


class Resistor(bs.Component):
    def __init__(self, name: str, R: float):
        super().__init__(name)
        self.R = self.parameter("R", R, unit="Ohm")
        self.p, self.n = self.add(Pin("p")), self.add(Pin("n"))
        self.equations(
            self.p.v - self.n.v == self.R * self.p.i,
            self.p.i + self.n.i == 0,
        )


class VoltageSource(bs.Component):
    def __init__(self, name: str):
        super().__init__(name)
        self.V = self.input("V", unit="V")
        self.p, self.n = self.add(Pin("p")), self.add(Pin("n"))
        self.equations(self.p.v - self.n.v == self.V, self.p.i + self.n.i == 0)


class Ground(bs.Component):
    def __init__(self, name: str):
        super().__init__(name)
        self.p = self.add(Pin("p"))
        self.equations(self.p.v == 0)


class TwoInSeries(bs.Component):
    """A composite with outside connectors: exercises the Modelica sign rule."""

    def __init__(self, name: str, R1: float, R2: float):
        super().__init__(name)
        self.p, self.n = self.add(Pin("p")), self.add(Pin("n"))
        r1, r2 = self.add(Resistor("r1", R1)), self.add(Resistor("r2", R2))
        self.connect(self.p, r1.p)
        self.connect(r1.n, r2.p)
        self.connect(r2.n, self.n)


class Divider(bs.Component):
    def __init__(self):
        super().__init__("circuit")
        src, gnd = self.add(VoltageSource("src")), self.add(Ground("gnd"))
        chain = self.add(TwoInSeries("chain", 100.0, 300.0))
        self.connect(src.p, chain.p)
        self.connect(chain.n, src.n)
        self.connect(src.n, gnd.p)


def divider_model() -> bs.Model:
    return bs.Model(Divider()).prescribe("src.V", Constant(8.0))


def test_flatten_counts_and_connection_semantics():
    flat = flatten(divider_model())
    names = {v.name for v in flat.variables}
    assert {"chain.r1.p.v", "chain.p.i", "gnd.p.i", "src.V"} <= names
    # 2 + 2 + 2 + 2 component equations + 1 ground + connection sets.
    labels = [eq.component for eq in flat.equations]
    assert sum("connection set" in lab for lab in labels) > 0
    res = bs.simulate(divider_model(), 1.0, n_points=3)
    # Closed form: i = 8/(100+300) = 0.02 A, midpoint at 8*300/400 = 6 V.
    np.testing.assert_allclose(res["chain.r1.n.v"], 6.0, rtol=1e-12)
    np.testing.assert_allclose(res["chain.r1.p.i"], 0.02, rtol=1e-12)
    # Seen from outside the composite, the current enters at chain.p (inside sign +).
    np.testing.assert_allclose(res["chain.p.i"], 0.02, rtol=1e-12)
    np.testing.assert_allclose(res["src.p.i"], -0.02, rtol=1e-12)


def test_alias_elimination_keeps_names_and_propagates_known_signals():
    flat = flatten(divider_model())
    reduced = eliminate_aliases(flat)
    assert len(reduced.variables) < len(flat.variables)
    assert len(reduced.equations) == len(flat.equations) - (
        len(flat.variables) - len(reduced.variables)
    )
    alias_names = {a.name for a in reduced.aliases}
    kept = {v.name for v in reduced.variables}
    assert alias_names | kept == {v.name for v in flat.variables}
    assert not alias_names & kept


def test_pantelides_differentiates_the_pendulum_constraint_twice():
    flat = check_structure(lock_modes(eliminate_aliases(flatten(bs.Model(CartesianPendulum())))))
    reduced = reduce_index(flat)
    by_label = {str(eq.label): reduced.differentiations[i] for i, eq in enumerate(flat.equations)}
    assert by_label["length constraint"] == 2
    assert sum(reduced.differentiations) == 4  # constraint twice, x' = vx and y' = vy once
    assert len(reduced.equations) == 5 + 4


def _states_for(theta_deg: float) -> tuple[str, ...]:
    p = CartesianPendulum()
    p.x.start = math.sin(math.radians(theta_deg))
    p.y.start = -math.cos(math.radians(theta_deg))
    flat = check_structure(lock_modes(eliminate_aliases(flatten(bs.Model(p)))))
    index1 = select_states(reduce_index(flat))
    return tuple(flat.node_name(n) for n in index1.states)


def test_dummy_derivatives_pick_the_well_conditioned_coordinate():
    # Hanging near the bottom (|y| > |x|): x is the state, y follows from the constraint.
    assert _states_for(30) == ("x", "der(x)")
    # Near the horizontal (|x| > |y|): y is the state.
    assert _states_for(80) == ("y", "der(y)")


def test_block_triangular_orders_a_chain_and_finds_a_loop():
    # e0: x0; e1: x0, x1, x2; e2: x1, x2 (a 2x2 loop of x1, x2); e3: x2, x3.
    incidence = [{0}, {0, 1, 2}, {1, 2}, {2, 3}]
    blocks = block_triangular(incidence, 4)
    sizes = [len(eqs) for eqs, _ in blocks]
    assert sizes == [1, 2, 1]
    first, loop, last = blocks
    assert first == ([0], [0]) and sorted(loop[1]) == [1, 2] and last[1] == [3]


def test_tearing_solves_linear_equations_and_tears_a_loop():
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    sol, quality = solve_linear(3 * a - 6, a)
    assert float(ca.evalf(sol)) == 2.0 and quality == 3
    assert solve_linear(a**2 - 4, a) is None  # not linear
    # a = b + 1, b = sin(a) (nonlinear loop): one tear, one residual.
    solved, tears, residuals = tear([a - b - 1, b - ca.sin(a)], [a, b])
    assert len(tears) == 1 and len(residuals) == 1 and len(solved) == 1


def test_sorted_model_of_the_pendulum_has_one_small_newton_loop():
    flat = check_structure(lock_modes(eliminate_aliases(flatten(bs.Model(CartesianPendulum())))))
    sm = sort_blocks(select_states(reduce_index(flat)))
    torn = [b for b in sm.blocks if b.tears]
    assert all(len(b.tears) == 1 for b in torn)
    assert sum(b.size for b in sm.blocks) == len(sm.model.unknowns)


# --- matching (backsim.compiler.matching) and the pipeline ------------------------------


def _networkx_matching(incidence: list[set[int]], n_vars: int) -> dict[int, int]:
    """networkx's Hopcroft-Karp, as the compiler used it before it had its own."""
    import networkx as nx

    n = len(incidence)
    g = nx.Graph()
    g.add_nodes_from(range(n + n_vars))
    for i, vs in enumerate(incidence):
        g.add_edges_from((i, n + j) for j in sorted(vs))
    m = nx.bipartite.hopcroft_karp_matching(g, top_nodes=range(n))
    return {a: b - n for a, b in m.items() if a < n}


def test_maximum_matching_chooses_what_networkx_chose():
    # The matching decides the order of unknowns in each block, hence the tears: it
    # must stay the one the compiler always chose.
    rng = np.random.default_rng(7)
    for _ in range(300):
        n, m = rng.integers(0, 16, size=2)
        density = rng.choice([0.1, 0.2, 0.4])
        incidence = [{int(j) for j in np.flatnonzero(rng.random(m) < density)} for _ in range(n)]
        row_to_col, col_to_row = maximum_matching(incidence, int(m))
        assert row_to_col == _networkx_matching(incidence, int(m))
        assert col_to_row == {c: r for r, c in row_to_col.items()}


def test_maximum_matching_of_a_long_chain_needs_no_deep_stack():
    # e_i: x_i, x_{i+1}, listed backwards: every augmenting path runs the whole chain.
    n = 20_000
    incidence = [{i, i + 1} if i + 1 < n else {i} for i in reversed(range(n))]
    row_to_col, _ = maximum_matching(incidence, n)
    assert len(row_to_col) == n


def test_maximum_matching_refuses_a_column_out_of_range():
    with pytest.raises(ValueError, match=r"row 1 names column 3, outside 0 \.\. 2"):
        maximum_matching([{0}, {3}], 3)


def test_the_examples_of_the_matching_run():
    import doctest

    import backsim.compiler.matching

    result = doctest.testmod(backsim.compiler.matching)
    assert result.attempted > 0 and result.failed == 0


def test_augment_leaves_the_marks_of_a_failed_search():
    # Three equations in two unknowns: the third finds no path; its search reached
    # every column.
    incidence = [[0, 1], [0], [1]]
    mate: dict[int, int] = {}
    for row in (0, 1):
        assert augment(row, unmarked(incidence, set()), mate)
    marks: set[int] = set()
    assert not augment(2, unmarked(incidence, marks), mate)
    assert marks == {0, 1} and mate == {0: 1, 1: 0}


def test_pantelides_on_the_graph_alone():
    # The pendulum's structure: x' = vx, y' = vy, m vx' = -x F, m vy' = -y F - m g,
    # x^2 + y^2 = L^2 (variables x, y, vx, vy, F = 0..4; nodes (variable, order)).
    incidence = [
        {(0, 1), (2, 0)},
        {(1, 1), (3, 0)},
        {(2, 1), (0, 0), (4, 0)},
        {(3, 1), (1, 0), (4, 0)},
        {(0, 0), (1, 0)},
    ]
    graph_eqs = list(incidence)

    def differentiate(e: int, attempt: int) -> set[Node]:
        # Structurally: every node and its next derivative.
        derived = {(v, k + 1) for v, k in graph_eqs[e]} | set(graph_eqs[e])
        graph_eqs.append(derived)
        return derived

    result = pantelides(incidence, range(5), differentiate, str)
    # The constraint twice (4 -> 5 -> 8), x' = vx and y' = vy once (0 -> 6, 1 -> 7).
    assert result.derivative_of == (6, 7, -1, -1, 5, 8, -1, -1, -1)
    assert result.highest == {0: 2, 1: 2, 2: 1, 3: 1, 4: 0}
    # Each highest derivative matched to an equation at its highest form.
    assert sorted(result.assignment.values()) == [2, 3, 6, 7, 8]


def test_compile_model_times_each_pass_in_order():
    compilation = compile_model(bs.Model(CartesianPendulum()))
    assert list(compilation.timings) == [
        "flatten",
        "units",
        "aliases",
        "modes",
        "structure",
        "pantelides",
        "dummy_derivatives",
        "blt",
        "codegen",
    ]
    assert [p.name for p in PASSES if p.timed] == list(compilation.timings)
    assert compilation.build_s == sum(compilation.timings.values())


class _Kinked(bs.Component):
    """y = max(x, 0) with x' = u: prescribing y differentiates the max once."""

    def __init__(self):
        super().__init__("kinked")
        self.x = self.variable("x", start=1.0)
        self.u = self.input("u")
        self.y = self.output("y")
        self.equations(bs.der(self.x) == self.u, self.y == bs.max(self.x, 0.0))


def test_a_kink_is_warned_of_where_the_model_is_compiled():
    model = bs.Model(_Kinked()).prescribe("y", Constant(1.0))
    with pytest.warns(NonSmoothWarning) as caught:
        compilation = compile_model(model)
    assert [Path(w.filename).name for w in caught] == [Path(__file__).name]
    assert [f.kind for f in compilation.findings] == ["max"]
