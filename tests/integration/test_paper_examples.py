"""The paper's section 3 examples against their closed forms.

3.1: valve Q = c_v*x_V*RegRoot(p1 - p2): prescribing Q at given pressures gives
x_V = Q / (c_v*RegRoot(p1 - p2)) (eq. 3 with the regularized root).
3.2: G(s) = 1/(s^2 + 2s + 1) inverted with the filter 25/(s^2 + 10s + 25) on a unit
step: u(t) = y'' + 2y' + y with y = 1 - e^{-5t}(1 + 5t), i.e.
u(t) = 1 + e^{-5t}(24 - 80t) (eqs. 9-11, hand derivation in the test).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import backsim as bs
from backsim.compiler.errors import DerivativeError
from backsim.library.blocks import InverseBlockConstraints, Source
from backsim.library.signals import Constant, Filter, Step


class Valve(bs.Component):
    """Valve of paper eq. 2: Q = c_v * x_V * RegRoot(p1 - p2, dp_small)."""

    def __init__(self, name: str, c_v: float = 1e-6, dp_small: float = 1e3):
        super().__init__(name)
        c_v_ = self.parameter("c_v", c_v, unit="m^3/(s*Pa^0.5)")
        dps = self.parameter("dp_small", dp_small, unit="Pa")
        self.x_V = self.input("x_V")
        self.p1 = self.input("p1", unit="Pa", nominal=1e5)
        self.p2 = self.input("p2", unit="Pa", nominal=1e5)
        self.Q = self.output("Q", unit="m^3/s", nominal=1e-4)
        self.equations(self.Q == c_v_ * self.x_V * bs.reg_root(self.p1 - self.p2, dps))


class ValveRig(bs.Component):
    """Paper Fig. 3: pressure sources, the valve, and an InverseBlockConstraints."""

    def __init__(self, q_ref: bs.Signal):
        super().__init__("rig")
        valve = self.add(Valve("valve"))
        ref = self.add(Source("ref", q_ref))
        p1 = self.add(Source("p1", Constant(5e5)))
        p2 = self.add(Source("p2", Constant(1e5)))
        inv = self.add(InverseBlockConstraints("inverse"))
        self.connect(ref.y, inv.u1)
        self.connect(valve.Q, inv.u2)
        self.connect(inv.y2, valve.x_V)
        self.connect(p1.y, valve.p1)
        self.connect(p2.y, valve.p2)


def eq3(q: np.ndarray, dp: float, c_v: float = 1e-6, dp_small: float = 1e3) -> np.ndarray:
    return q / (c_v * dp / (dp**2 + dp_small**2) ** 0.25)


def test_valve_inverse_block_constraints_matches_eq3():
    q_ref = Filter(Step(1e-4, start_time=0.1), order=1, f_cut=10)
    result = bs.simulate(bs.Model(ValveRig(q_ref)), 1.0, output_step=1e-3)
    x_v = result["valve.x_V"]
    expected = eq3(result["ref.y"], 4e5)
    assert np.max(np.abs(x_v - expected)) <= 1e-8 * np.max(np.abs(expected))
    # The prescribed flow really is the filtered step (first-order lag, closed form).
    t = result.time
    q_exact = np.where(t > 0.1, 1e-4 * (1 - np.exp(-2 * math.pi * 10 * (t - 0.1))), 0.0)
    assert np.max(np.abs(result["valve.Q"] - q_exact)) < 1e-9
    # The freed input comes out of the block's other output.
    np.testing.assert_allclose(result["inverse.y1"], x_v, rtol=1e-12)


def test_valve_inverse_by_prescribe_and_free():
    valve = Valve("valve")
    forward = (
        bs.Model(valve)
        .prescribe("x_V", Constant(0.5))
        .prescribe("p1", Constant(3e5))
        .prescribe("p2", Constant(1e5))
    )
    fwd = bs.simulate(forward, 0.5, n_points=11)
    q_fwd = 1e-6 * 0.5 * 2e5 / ((2e5) ** 2 + 1e6) ** 0.25
    np.testing.assert_allclose(fwd["Q"], q_fwd, rtol=1e-12)
    q_ref = Filter(Step(1e-4, start_time=0.1), order=1, f_cut=10)
    backward = forward.free("x_V").prescribe("Q", q_ref)
    res = bs.simulate(backward, 0.5, output_step=1e-3)
    expected = eq3(res["Q"], 2e5)
    assert np.max(np.abs(res["x_V"] - expected)) <= 1e-8 * np.max(np.abs(expected))


class SecondOrder(bs.Component):
    """G(s) = 1/(s^2 + 2s + 1) in state form (paper eqs. 5-6)."""

    def __init__(self, name: str = "G"):
        super().__init__(name)
        self.u = self.input("u")
        self.y = self.output("y")
        x1, x2 = self.variable("x1"), self.variable("x2")
        self.equations(
            bs.der(x1) == x2,
            bs.der(x2) == -x1 - 2 * x2 + self.u,
            self.y == x1,
        )


T_STEP = 0.5  # the unit step comes after a rest, so the filter starts at rest


def reference_filter(order: int = 2) -> Filter:
    # 25/(s^2+10s+25): two first-order sections at w = 5 rad/s, not normalized.
    return Filter(
        Step(1.0, start_time=T_STEP), order=order, f_cut=5 / (2 * math.pi), normalized=False
    )


def test_linear_inverse_matches_closed_form_and_forward_reproduces_reference():
    backward = bs.Model(SecondOrder()).prescribe("y", reference_filter())
    sim = bs.build(backward, 2.5, output_step=1e-3, rtol=1e-10, atol=1e-12)
    assert sim.compilation.report()["differentiated"]["y"]["times"] == 2
    res = sim.run()
    t = res.time
    assert np.sum(t == T_STEP) == 2  # left and right limit at the step
    s = np.maximum(t - T_STEP, 0.0)
    on = t > T_STEP
    u_exact = np.where(on, 1 + np.exp(-5 * s) * (24 - 80 * s), 0.0)
    assert np.max(np.abs(res["u"][on] - u_exact[on])) < 1e-6
    assert np.max(np.abs(res["u"][~on][:-1])) < 1e-12
    assert res["u"][~on][-1] == pytest.approx(25.0, abs=1e-9)  # right limit: eq. 11

    # Forward simulation of G fed with the backward u: zero before the step, a cubic
    # spline of the backward samples after it (u jumps at the step).
    after = np.flatnonzero(t >= T_STEP)[1:]  # from the right limit recorded at the step
    spline = ca.interpolant("u_backward", "bspline", [t[after]], res["u"][after])
    forward = bs.Model(SecondOrder()).prescribe("u", SampledAfterStep(spline, T_STEP))
    fwd = bs.simulate(forward, 2.5, output_step=1e-3, rtol=1e-10, atol=1e-12, init="start")
    y_ref = np.where(on, 1 - np.exp(-5 * s) * (1 + 5 * s), 0.0)
    assert np.max(np.abs(fwd["y"] - y_ref)) < 1e-6
    assert np.max(np.abs(fwd["y"] - res["y"])) < 1e-6


class SampledAfterStep(bs.Signal):
    """0 before ``t_step``, a spline of samples after it (for feeding results forward)."""

    supplies = 0

    def __init__(self, spline: ca.Function, t_step: float):
        self.spline, self.t_step = spline, t_step

    def derivative(self, k, t, t_seg, x):  # type: ignore[no-untyped-def]
        return ca.if_else(t_seg < self.t_step, 0.0, self.spline(ca.fmax(t, self.t_step)))

    def breakpoints(self) -> tuple[float, ...]:
        return (self.t_step,)


def test_first_order_filter_is_refused_with_the_derivative_count():
    backward = bs.Model(SecondOrder()).prescribe("y", reference_filter(order=1))
    with pytest.raises(DerivativeError) as err:
        bs.build(backward, 2.5)
    text = str(err.value)
    assert "y is differentiated 2 times" in text
    assert "supplies 1" in text
    assert "use a filter of order >= 2" in text
