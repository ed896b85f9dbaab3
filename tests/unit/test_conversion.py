"""Cancellations that structure cannot see (issue 9, item 1), against closed forms.

Each model is written as a user would; its system Jacobian is singular identically, and
the linear-combination conversion (Tan, Nedialkov and Pryce 2017) must find the true
relative degree. Truths are hand derivations:

- ``x1' = x2 + u, x2' = -x1 - u, y = x1 + x2``: ``y' = x2 - x1`` (u cancels),
  ``y'' = -y - 2u``, so ``u = -(y'' + y)/2``, ``x1 = (y - y')/2``, ``x2 = (y + y')/2``.
- the linear overhead crane in mass-matrix form, ``(M + m) s'' + m L th'' = F``,
  ``s'' + L th'' + g th = 0``, ``x_L = s + L th``: the second equation is
  ``x_L'' + g th = 0``, so ``th = -x_L''/g``, ``s = x_L + L x_L''/g`` and
  ``F = (M + m) x_L'' + M L x_L''''/g`` (flat output; relative degree 4).
- a floating capacitor written one row per node, ``C (a' - b') = (v - a)/R1``,
  ``C (b' - a') = -b/R2``: the sum gives ``b = R2 (v - a)/R1`` and one state remains,
  ``(1 + R2/R1) a' = (v - a)/(R1 C) + (R2/R1) v'``, integrated by SciPy at 1e-12.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import backsim as bs
from backsim.library.signals import Filter, Step

d = bs.der


class Cancelling(bs.Component):
    def __init__(self) -> None:
        super().__init__("plant")
        self.u = self.input("u")
        self.y = self.output("y")
        x1, x2 = self.variable("x1"), self.variable("x2")
        self.equations(d(x1) == x2 + self.u, d(x2) == -x1 - self.u, self.y == x1 + x2)


M, MASS, L, G = 50.0, 10.0, 2.0, 9.81


class MassMatrixCrane(bs.Component):
    def __init__(self) -> None:
        super().__init__("crane")
        self.F = self.input("F", unit="N")
        self.x_L = self.output("x_L", unit="m")
        s, th = self.variable("s", unit="m"), self.variable("theta", unit="rad")
        self.equations(
            (M + MASS) * d(s, 2) + MASS * L * d(th, 2) == self.F,
            d(s, 2) + L * d(th, 2) + G * th == 0,
            self.x_L == s + L * th,
        )


C, R1, R2 = 1e-3, 10.0, 20.0


class FloatingCapacitor(bs.Component):
    def __init__(self) -> None:
        super().__init__("circuit")
        a, b = self.variable("a", unit="V"), self.variable("b", unit="V")
        v = 5 * bs.sin(2 * math.pi * bs.time)
        self.equations(C * (d(a) - d(b)) == (v - a) / R1, C * (d(b) - d(a)) == -b / R2)


@pytest.mark.parametrize(
    "output_step,rtol", [(1e-2, 1e-8), (0.25, 1e-8), (1e-2, 1e-10)], ids=["fine", "coarse", "tight"]
)
def test_cancelling_input_has_relative_degree_two(output_step: float, rtol: float) -> None:
    model = bs.Model(Cancelling()).prescribe(
        "y", Filter(Step(1.0, start_time=0.1), order=3, f_cut=2.0)
    )
    sim = bs.build(model, 2.0, output_step=output_step, init="start", rtol=rtol, atol=rtol * 1e-2)
    report = sim.compilation.report()
    assert report["differentiated"]["y"]["relative_degree"] == 2
    assert report["states"] == []  # two states, relative degree two: no zero dynamics
    (conv,) = report["cancellations"]
    assert set(conv["cancelled"]) == {"u", "der(x1)", "der(x2)"}
    assert any("cancel" in w for w in report["warnings"])
    res = sim.run()
    assert res.complete
    y, dy, ddy = res["y"], res["der(y)"], res["der(y,2)"]
    tol = 1e3 * rtol
    assert np.max(np.abs(res["u"] + (ddy + y) / 2)) < tol
    assert np.max(np.abs(res["x1"] - (y - dy) / 2)) < tol
    assert np.max(np.abs(res["x2"] - (y + dy) / 2)) < tol


def test_mass_matrix_crane_is_flat_with_relative_degree_four() -> None:
    model = bs.Model(MassMatrixCrane()).prescribe(
        "x_L", Filter(Step(1.0, start_time=0.1), order=4, f_cut=1.0)
    )
    # Masses and lengths are plain numbers here (dimensionless factors): no units check.
    sim = bs.build(
        model, 5.0, output_step=1e-2, init="start", rtol=1e-10, atol=1e-12, check_units=False
    )
    report = sim.compilation.report()
    assert report["differentiated"]["x_L"]["relative_degree"] == 4
    assert report["states"] == []
    res = sim.run()
    assert res.complete
    x2, x4 = res["der(x_L,2)"], res["der(x_L,4)"]
    f_exact = (M + MASS) * x2 + M * L * x4 / G
    assert np.max(np.abs(res["F"] - f_exact)) < 1e-6 * np.max(np.abs(f_exact))
    assert np.max(np.abs(res["theta"] + x2 / G)) < 1e-9
    assert np.max(np.abs(res["s"] - (res["x_L"] + L * x2 / G))) < 1e-9


def test_floating_capacitor_runs_forward_with_one_state() -> None:
    sim = bs.build(  # C, R1, R2 and the source's 5 V are plain numbers: no units check
        bs.Model(FloatingCapacitor()),
        1.0,
        init="start",
        output_step=1e-3,
        rtol=1e-10,
        atol=1e-12,
        check_units=False,
    )
    report = sim.compilation.report()
    assert len(report["states"]) == 1
    assert report["cancellations"]
    res = sim.run()
    assert res.complete and not res.warnings

    def rhs(t: float, a: np.ndarray) -> list[float]:
        v, dv = 5 * math.sin(2 * math.pi * t), 10 * math.pi * math.cos(2 * math.pi * t)
        return [((v - a[0]) / (R1 * C) + R2 / R1 * dv) / (1 + R2 / R1)]

    ref = solve_ivp(rhs, (0, 1), [0.0], t_eval=res.time, rtol=1e-12, atol=1e-12, method="DOP853")
    a_ref = ref.y[0]
    b_ref = R2 * (5 * np.sin(2 * math.pi * res.time) - a_ref) / R1
    assert np.max(np.abs(res["a"] - a_ref)) < 1e-7
    assert np.max(np.abs(res["b"] - b_ref)) < 1e-7


def test_models_without_cancellation_are_not_converted() -> None:
    from backsim.library.blocks import TransferFunction

    model = bs.Model(TransferFunction("G", b=[1.0], a=[1.0, 2.0, 1.0])).prescribe(
        "y", Filter(Step(1.0, start_time=0.1), order=2, f_cut=1.0)
    )
    report = bs.build(model, 1.0).compilation.report()
    assert report["cancellations"] == []
    assert report["differentiated"]["y"]["relative_degree"] == 2


class VaryingCancellation(bs.Component):
    """``x1' = x2 + b u``, ``x2' = -x1 - u``, ``y = x1 + b x2``, ``b = 2 + sin(x3)``,
    ``x3' = 1``: ``y' = x2 - b x1 + b' x2`` (u cancels with the variable weights
    (1, b, 1, b' x2)); in ``y''`` u has the coefficient ``-(1 + b') - b^2 <= -1``."""

    def __init__(self) -> None:
        super().__init__("plant")
        self.u = self.input("u")
        self.y = self.output("y")
        x1, x2 = self.variable("x1"), self.variable("x2")
        x3 = self.variable("x3", fixed=True)
        b = 2 + bs.sin(x3)
        self.equations(
            d(x1) == x2 + b * self.u,
            d(x2) == -x1 - self.u,
            self.y == x1 + b * x2,
            d(x3) == 1,
        )


def test_cancellation_with_variable_weights_gives_the_true_relative_degree() -> None:
    from backsim.library.signals import Spline

    reference = Filter(Step(1.0, start_time=0.2), order=3, f_cut=1.0)
    backward = bs.Model(VaryingCancellation()).prescribe("y", reference)
    sim = bs.build(backward, 3.0, output_step=1e-3, init="start", rtol=1e-10, atol=1e-12)
    report = sim.compilation.report()
    assert report["differentiated"]["y"]["relative_degree"] == 2
    assert report["cancellations"] and "u" in report["cancellations"][0]["cancelled"]
    res = sim.run()
    # Independent check: the computed u drives the plant forward onto the prescribed y.
    forward = bs.Model(VaryingCancellation()).prescribe("u", Spline.from_result(res, "u"))
    fwd = bs.simulate(forward, 3.0, output_step=1e-3, init="start", rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(fwd["y"] - res["y"])) < 1e-6


class ScaledCancelling(bs.Component):
    """The cancelling plant with its first equation in other units (times ``scale``)."""

    def __init__(self, scale: float) -> None:
        super().__init__("plant")
        self.u = self.input("u")
        self.y = self.output("y")
        x1, x2 = self.variable("x1"), self.variable("x2")
        self.equations(
            scale * d(x1) == scale * (x2 + self.u), d(x2) == -x1 - self.u, self.y == x1 + x2
        )


@pytest.mark.parametrize("scale", [1e-12, 1e6, 1e12])
def test_the_conversion_does_not_depend_on_the_units_of_an_equation(scale: float) -> None:
    model = bs.Model(ScaledCancelling(scale)).prescribe(
        "y", Filter(Step(1.0, start_time=0.1), order=3, f_cut=2.0)
    )
    sim = bs.build(model, 2.0, output_step=1e-2, init="start", rtol=1e-10, atol=1e-12)
    assert sim.compilation.report()["differentiated"]["y"]["relative_degree"] == 2
    res = sim.run()
    assert np.max(np.abs(res["u"] + (res["der(y,2)"] + res["y"]) / 2)) < 1e-7


class ParameterCancelling(bs.Component):
    """``x2' = -x1 - k u``: u cancels in y' only for k = 1."""

    def __init__(self, k: float = 1.0) -> None:
        super().__init__("plant")
        self.u = self.input("u")
        self.y = self.output("y")
        x1, x2 = self.variable("x1"), self.variable("x2")
        k = self.parameter("k", k)
        self.equations(d(x1) == x2 + self.u, d(x2) == -x1 - k * self.u, self.y == x1 + x2)


def test_a_cancellation_that_holds_for_the_built_parameters_only_is_not_reused() -> None:
    model = bs.Model(ParameterCancelling()).prescribe(
        "y", Filter(Step(1.0, start_time=0.1), order=3, f_cut=2.0)
    )
    sim = bs.build(model, 2.0, output_step=1e-2, init="start", rtol=1e-10, atol=1e-12)
    (conv,) = sim.compilation.cancellations
    assert conv.parameters == (("k", 1.0),)
    res = sim.run()
    assert np.max(np.abs(res["u"] + (res["der(y,2)"] + res["y"]) / 2)) < 1e-7
    with pytest.raises(bs.SimulationError) as err:
        sim.run({"k": 2.0})
    assert "k = 2 (built with 1)" in str(err.value) and "Build the simulator" in str(err.value)
    # Built with k = 2 there is no cancellation: u reaches y' directly (relative degree 1,
    # y' = x2 - x1 + (1 - k) u).
    other = bs.build(
        bs.Model(ParameterCancelling(2.0)).prescribe("y", Filter(Step(1.0, 0.1), 3, 2.0)),
        2.0,
        init="start",
    )
    assert other.compilation.cancellations == ()
    assert other.compilation.report()["differentiated"]["y"]["relative_degree"] == 1
