"""Each compiler pass alone, on small systems with hand-derived answers."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

import backsim as bs
from backsim.compiler import (
    check_structure,
    eliminate_aliases,
    flatten,
    lock_modes,
    reduce_index,
    select_states,
    sort_blocks,
)
from backsim.compiler.blt import block_triangular
from backsim.compiler.tearing import solve_linear, tear
from backsim.library.signals import Constant
from test_pendulum import Pendulum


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
    flat = check_structure(lock_modes(eliminate_aliases(flatten(bs.Model(Pendulum())))))
    reduced = reduce_index(flat)
    by_label = {str(eq.label): reduced.differentiations[i] for i, eq in enumerate(flat.equations)}
    assert by_label["length constraint"] == 2
    assert sum(reduced.differentiations) == 4  # constraint twice, x' = vx and y' = vy once
    assert len(reduced.equations) == 5 + 4


def _states_for(theta_deg: float) -> tuple[str, ...]:
    p = Pendulum()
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
    flat = check_structure(lock_modes(eliminate_aliases(flatten(bs.Model(Pendulum())))))
    sm = sort_blocks(select_states(reduce_index(flat)))
    torn = [b for b in sm.blocks if b.tears]
    assert all(len(b.tears) == 1 for b in torn)
    assert sum(b.size for b in sm.blocks) == len(sm.model.unknowns)
