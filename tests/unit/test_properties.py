"""Property-based tests (hypothesis): inversion of random linear systems.

A random stable, minimum-phase SISO system G(s) = N(s)/D(s) of order n (1..6) and relative
degree r (1..n) is inverted with a critical-damping filter of order r on a step. Feeding
the backward input u into a forward simulation of G must reproduce the prescribed
output to 1e-6 (independent truth: the prescribed signal itself).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import backsim as bs
from backsim.library.blocks import TransferFunction
from backsim.library.signals import Filter, Spline, Step

T_STEP, T_END = 0.2, 8.0


@st.composite
def minimum_phase_systems(draw):  # type: ignore[no-untyped-def]
    n = draw(st.integers(1, 6))
    r = draw(st.integers(1, n))
    root = st.floats(0.5, 4.0)
    poles = [-draw(root) for _ in range(n)]
    zeros = [-draw(root) for _ in range(n - r)]
    gain = draw(st.floats(0.5, 3.0))
    a = np.poly(poles)
    b = gain * np.poly(zeros) * a[-1] / np.poly(zeros)[-1] if zeros else np.array([gain * a[-1]])
    return list(b), list(a), r


@pytest.mark.slow
@given(minimum_phase_systems())
def test_forward_of_backward_reproduces_the_prescribed_output(system):
    b, a, r = system
    reference = Filter(Step(1.0, start_time=T_STEP), order=r, f_cut=0.3)
    backward = bs.Model(TransferFunction("G", b=b, a=a)).prescribe("y", reference)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a linear system has nothing non-smooth
        # Tight: the input contains y^(r), amplified by (2*pi*f_cut)^r from the states.
        sim = bs.build(backward, T_END, output_step=1e-3, rtol=1e-12, atol=1e-14)
    assert sim.compilation.report()["differentiated"]["y"]["times"] == r
    res = sim.run()
    forward = bs.Model(TransferFunction("G", b=b, a=a)).prescribe("u", Spline.from_result(res, "u"))
    fwd = bs.simulate(forward, T_END, output_step=1e-3, rtol=1e-10, atol=1e-12, init="start")
    assert np.max(np.abs(fwd["y"] - res["y"])) < 1e-6


# --- random connection graphs of library components -----------------------------------
from backsim.compiler import check_structure, eliminate_aliases, flatten  # noqa: E402
from backsim.compiler.errors import StructuralError  # noqa: E402
from backsim.library import mechanics as mech  # noqa: E402
from backsim.library.signals import Constant  # noqa: E402

_PARTS = {
    "mass": lambda n: mech.Mass(n, 1.0),
    "spring": lambda n: mech.Spring(n, 100.0),
    "damper": lambda n: mech.Damper(n, 5.0),
    "fixed": lambda n: mech.Fixed(n),
    "force": lambda n: mech.ForceSource(n),
}


def _flanges(part: bs.Component) -> list[bs.Connector]:
    return [c for c in part.children() if isinstance(c, mech.Flange)]


@st.composite
def mechanisms(draw):  # type: ignore[no-untyped-def]
    kinds = draw(st.lists(st.sampled_from(sorted(_PARTS)), min_size=1, max_size=6))
    n_nodes = draw(st.integers(1, 4))
    ends = []
    for kind in kinds:
        n_flanges = {"fixed": 1, "force": 1}.get(kind, 2)
        ends.append([draw(st.integers(0, n_nodes - 1)) for _ in range(n_flanges)])
    return kinds, ends


class _Mechanism(bs.Component):
    def __init__(self, kinds, ends):  # type: ignore[no-untyped-def]
        super().__init__("mechanism")
        first_at: dict[int, bs.Connector] = {}
        for i, (kind, nodes) in enumerate(zip(kinds, ends)):
            part = self.add(_PARTS[kind](f"{kind}{i}"))
            for flange, node in zip(_flanges(part), nodes):
                if node in first_at:
                    self.connect(first_at[node], flange)
                else:
                    first_at[node] = flange


@given(mechanisms())
def test_random_mechanisms_flatten_square_or_are_refused_clearly(mechanism):
    kinds, ends = mechanism
    system = _Mechanism(kinds, ends)
    model = bs.Model(system)
    for i, kind in enumerate(kinds):
        if kind == "force":
            model = model.prescribe(f"{kind}{i}.f", Constant(1.0))
    try:
        checked = check_structure(eliminate_aliases(flatten(model)))
    except StructuralError as err:
        text = str(err)
        assert err.variables or err.equations  # names what is wrong
        # What is wrong (e.g. both ends of a part on one node, two forces on one node) ...
        assert any(k in text for k in ("structurally singular", "redundant", "over-determined"))
        # ... and what to do.
        assert any(
            k in text
            for k in ("Add an equation", "Remove an equation", "remove it", "prescribe only one")
        )
        return
    assert len(checked.equations) == len(checked.unknown_variables())
