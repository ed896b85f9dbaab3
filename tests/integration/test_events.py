"""Events at switches of non-smooth functions, against analytic switching times."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

import backsim as bs
from backsim.library.signals import Expression


class Switches(bs.Component):
    """x' = 1 until x = 1, then 0.5; y' = |cos t|; w' = min(p, t)."""

    def __init__(self):
        super().__init__("e")
        self.p = self.parameter("p", 0.7)
        self.x = self.variable("x", fixed=True)
        self.y = self.variable("y", fixed=True)
        self.w = self.variable("w", fixed=True)
        self.equations(
            bs.der(self.x) == bs.if_else(self.x < 1.0, 1.0, 0.5),
            bs.der(self.y) == bs.abs(bs.cos(bs.time)),
            bs.der(self.w) == bs.min(self.p, bs.time),
        )


@pytest.mark.parametrize("tolerances", [{}, {"rtol": 1e-11, "atol": 1e-12}])
def test_event_times_and_values_match_the_closed_forms(tolerances):
    sim = bs.build(bs.Model(Switches()), 5.0, n_points=51, **tolerances)
    res = sim.run()
    times = sorted(t for t, _ in res.events)
    expected = [0.7, 1.0, math.pi / 2, 3 * math.pi / 2]
    np.testing.assert_allclose(times, expected, atol=1e-8)
    t = res.time
    x_exact = np.where(t < 1, t, 1 + 0.5 * (t - 1))
    assert np.max(np.abs(res["x"] - x_exact)) < 1e-6
    w_exact = np.where(t < 0.7, t**2 / 2, 0.7**2 / 2 + 0.7 * (t - 0.7))
    assert np.max(np.abs(res["w"] - w_exact)) < 1e-6
    # A re-run with another p moves its event (no rebuild).
    moved = sorted(t for t, _ in sim.run({"p": 2.3}).events)
    np.testing.assert_allclose(moved, [1.0, math.pi / 2, 2.3, 3 * math.pi / 2], atol=1e-8)


class Window(bs.Component):
    """x' = max(sin(2 pi t) - 0.99, 0): positive only in windows of 0.045 s."""

    def __init__(self):
        super().__init__("w")
        self.x = self.variable("x", fixed=True)
        self.equations(bs.der(self.x) == bs.max(bs.sin(2 * math.pi * bs.time) - 0.99, 0.0))


def test_a_switch_between_two_output_points_is_not_missed():
    res = bs.simulate(bs.Model(Window()), 2.0, output_step=0.1, rtol=1e-10, atol=1e-12)
    truth = quad(lambda t: max(math.sin(2 * math.pi * t) - 0.99, 0.0), 0, 2, points=[0.25, 1.25])
    assert res["x"][-1] == pytest.approx(truth[0], rel=1e-5)
    assert len(res.events) == 4
    assert min(t for t, _ in res.events) == pytest.approx(math.asin(0.99) / (2 * math.pi), abs=1e-8)


class NonlinearInverse(bs.Component):
    """No states after inversion: u solved pointwise from (1+t) sinh(u) + u^3 = x' + x."""

    def __init__(self):
        super().__init__("b")
        self.u = self.input("u", start=0.3)
        self.x = self.variable("x")
        self.y = self.output("y")
        self.equations(
            bs.der(self.x) == -self.x + (1 + bs.time) * bs.sinh(self.u) + self.u**3,
            self.y == self.x + 0.1 * bs.time * self.x,
        )


def test_tearing_variables_are_exact_at_output_points_whatever_the_grid():
    def y_of(t):  # type: ignore[no-untyped-def]
        return 0.2 * ca.sin(t) + 0.1

    tt = ca.SX.sym("t")
    x_expr = y_of(tt) / (1 + 0.1 * tt)
    x_and_rate = ca.Function("x", [tt], [x_expr, ca.jacobian(x_expr, tt)])

    def truth(t: float) -> float:
        x, dx = (float(v) for v in x_and_rate(t))
        return brentq(lambda u: (1 + t) * math.sinh(u) + u**3 - dx - x, -5, 5, xtol=1e-15)

    model = bs.Model(NonlinearInverse()).prescribe("y", Expression(y_of))
    for grid in ({"n_points": 11}, {"n_points": 41}, {"output_step": 1e-3}):
        res = bs.simulate(model, 2.0, **grid)
        exact = np.array([truth(t) for t in res.time])
        assert np.max(np.abs(res["u"] - exact)) < 1e-9, grid


def test_time_is_a_reserved_name():
    with pytest.raises(ValueError, match="'time' is reserved"):
        bs.Variable("time")
