"""Property-based tests (hypothesis): inversion of random linear systems.

A random stable, minimum-phase SISO system G(s) = N(s)/D(s) of order n (1..6) and relative
degree r (1..n) is inverted with a critical-damping filter of order r on a step. Feeding
the backward input u into a forward simulation of G must reproduce the prescribed
output to 1e-6 (independent truth: the prescribed signal itself).
"""

from __future__ import annotations

import warnings

import numpy as np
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
