"""Points where the inverse does not exist (issue 9, item 2), and pivots that vanish.

Truths by hand: for ``x' = x u`` with ``y = x`` prescribed, ``u = y'/y``: the input has no
effect on ``y'`` where ``y = 0``. For a cart with a pendulum load, ``x_L = s + L sin(th)``,
eliminating ``th''`` gives ``x_L'' = s'' sin(th)^2 - g sin(th) cos(th) - L th'^2 sin(th)``:
at ``th = 0`` the cart force has no effect on ``x_L''``.
"""

from __future__ import annotations

import numpy as np
import pytest

import backsim as bs
from backsim.library.signals import Filter, Step
from backsim.simulate.errors import NotInvertibleError

d = bs.der


class Bilinear(bs.Component):
    def __init__(self, x0: float) -> None:
        super().__init__("p")
        self.u = self.input("u")
        self.y = self.output("y")
        x = self.variable("x", start=x0)
        self.equations(d(x) == x * self.u, self.y == x)


class CartWithLoad(bs.Component):
    def __init__(self) -> None:
        super().__init__("crane")
        self.F = self.input("F", unit="N")
        self.x_L = self.output("x_L", unit="m")
        s, th = self.variable("s", unit="m"), self.variable("theta", unit="rad")
        M, m, L, g = 50.0, 10.0, 2.0, 9.81
        self.equations(
            (M + m) * d(s, 2) + m * L * (d(th, 2) * bs.cos(th) - d(th) ** 2 * bs.sin(th)) == self.F,
            L * d(th, 2) + d(s, 2) * bs.cos(th) + g * bs.sin(th) == 0,
            self.x_L == s + L * bs.sin(th),
        )


def test_input_without_effect_at_the_start_is_refused_in_the_users_terms() -> None:
    model = bs.Model(Bilinear(0.0)).prescribe(
        "y", Filter(Step(1.0, start_time=0.1), order=1, f_cut=1.0)
    )
    sim = bs.build(model, 1.0, init="start")
    with pytest.raises(NotInvertibleError) as err:
        sim.run()
    text = str(err.value)
    assert "u has no effect on der(y) at t = 0 s, where y = 0" in text
    assert "does not exist" in text
    assert "valve" not in text and "switch" not in text


def test_cart_force_without_effect_on_a_hanging_load_is_refused() -> None:
    model = bs.Model(CartWithLoad()).prescribe(
        "x_L", Filter(Step(1.0, start_time=0.1), order=4, f_cut=1.0)
    )
    sim = bs.build(model, 2.0, init="start", check_units=False)  # masses: plain numbers
    with pytest.raises(NotInvertibleError) as err:
        sim.run()
    text = str(err.value)
    assert "F" in text and "no effect on der(x_L,2)" in text and "theta = 0" in text
    assert "valve" not in text and "switch" not in text


@pytest.mark.parametrize("output_step", [1e-2, 0.5])
def test_inverse_that_ceases_to_exist_along_the_run_stops_there(output_step: float) -> None:
    # y falls from 1 through 0 (a first-order filter of a step of -2 at 0.1 s):
    # y(t) = 1 - 2 (1 - exp(-pi (t - 0.1))) = 0 at t = 0.1 + ln(2)/pi.
    model = bs.Model(Bilinear(1.0)).prescribe(
        "y", Filter(Step(-2.0, start_time=0.1, offset=1.0), order=1, f_cut=0.5)
    )
    sim = bs.build(model, 2.0, init="start", output_step=output_step)
    with pytest.raises(NotInvertibleError) as err:
        sim.run()
    text = str(err.value)
    t_zero = 0.1 + np.log(2) / np.pi
    assert "u has no effect on der(y)" in text and "ceases to exist" in text
    assert err.value.time == pytest.approx(t_zero, abs=1e-2)
    partial = err.value.partial
    assert partial is not None and np.all(np.isfinite(partial["u"]))
    assert partial.time[-1] <= t_zero + 1e-9


def test_a_pivot_that_can_vanish_is_not_a_divisor() -> None:
    # s is linear in [L1 sin(phi1) + (L2 + s) sin(phi2) = 0] with the coefficient
    # sin(phi2), which vanishes at the start: tearing must not divide by it.
    import casadi as ca

    from backsim.compiler.intervals import bounds, excludes_zero

    phi, p = ca.SX.sym("phi"), ca.SX.sym("p")
    assert not excludes_zero(ca.sin(phi), {})
    assert excludes_zero(1.7e9 * (1 - ca.exp(-0.4 - 2e-7 * p)), {"p": (0.0, 3e7)})
    assert not excludes_zero(1.7e9 * (1 - ca.exp(-0.4 - 2e-7 * p)), {})
    lo, hi = bounds(ca.cos(phi) + 2, {"phi": (-1.0, 1.0)})
    assert lo == pytest.approx(np.cos(1.0) + 2) and hi == pytest.approx(3.0)


class Oscillator(bs.Component):
    def __init__(self) -> None:
        super().__init__("osc")
        x = self.variable("x", start=1.0, fixed=True)
        v = self.variable("v")
        m = self.parameter("m", 2.0)
        self.equations(d(x) == v, m * d(v) == -x)


def test_a_divisor_made_of_parameters_is_checked_with_the_values_of_the_run() -> None:
    sim = bs.build(bs.Model(Oscillator()), 1.0, init="start")
    # x'' = -x/m: x(1) = cos(1/sqrt(m)) from rest at 1.
    assert sim.run()["x"][-1] == pytest.approx(np.cos(1 / np.sqrt(2.0)), abs=1e-6)
    with pytest.raises(bs.SimulationError) as err:
        sim.run({"m": 0.0})
    text = str(err.value)
    assert "der(v) is solved from" in text and "dividing by m" in text and "m = 0" in text
    assert sim.run({"m": 4.0})["x"][-1] == pytest.approx(np.cos(0.5), abs=1e-6)


class TimeVaryingLoop(bs.Component):
    """``(t + p) a + b = 1``, ``a - b = 0``: a's coefficient t + p is proven non-zero
    for p = 1 and t >= 0, not for p = -1 (it vanishes at t = 1)."""

    def __init__(self, p: float) -> None:
        super().__init__("loop")
        a, b = self.variable("a", start=0.5), self.variable("b", start=0.5)
        x = self.variable("x", fixed=True)
        p_ = self.parameter("p", p)
        self.equations((bs.time + p_) * a + b == 1, a - b == 0, d(x) == a)


def test_a_divisor_proven_for_the_build_values_is_proven_again_for_a_run() -> None:
    sim = bs.build(bs.Model(TimeVaryingLoop(1.0)), 2.0, init="start")
    assert sim.compilation.report()["loops"] == []  # a solved explicitly: t + 1 > 0
    res = sim.run()
    assert res["a"][-1] == pytest.approx(1 / (2.0 + 2.0))  # a = 1/(t + p + 1)
    with pytest.raises(bs.SimulationError) as err:
        sim.run({"p": -1.0})
    assert "p = -1" in str(err.value) and "Build the simulator" in str(err.value)
    other = bs.build(bs.Model(TimeVaryingLoop(-3.0)), 0.5, init="start")
    assert other.compilation.report()["loops"]  # not provable: Newton
    assert other.run()["a"][-1] == pytest.approx(1 / (0.5 - 3.0 + 1.0))
