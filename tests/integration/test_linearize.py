"""Linearization of built models (issue 13), against independent truths.

- Paper section 3.2: the forward model G(s) = 1/(s^2 + 2 s + 1) (eq. 4) and the backward
  model with its filter 25/(s^2 + 10 s + 25), whose input u answers the filter's
  reference r as eq. (9): U/R = 25 (s^2 + 2 s + 1)/(s^2 + 10 s + 25); coefficients to 1e-9.
- A mass on a hardening spring whose force f is given implicitly by the elongation
  (x = c1 f + c3 f^3, a torn loop the linearization must eliminate): A, B, C, D by hand,
  and the steady state for a constant force in closed form (f = u, x = c1 u + c3 u^3).
- The index-3 pendulum in Cartesian coordinates (the multiplier and y eliminated, a
  velocity kept as the state der(x)): A and C from the minimal-coordinate equation
  theta'' = -(g/L) sin(theta), differentiated by hand in x = L sin(theta).
- The servo drive of Table 2: the forward drive linearized along the backward run
  agrees with central finite differences of the model's own functions (slow).
"""

from __future__ import annotations

import math
import warnings

import casadi as ca
import control
import numpy as np
import pytest

import backsim as bs
from backsim.library.blocks import TransferFunction
from backsim.library.signals import Filter, Sine, Spline, Step
from backsim.simulate import LinearizationError, UnknownNameError
from conftest import SERVO_CASE, CartesianPendulum


def forward_paper_model() -> bs.Model:
    """Paper eq. (4): y = u / (s^2 + 2 s + 1), u a unit step at 0.5 s."""
    plant = TransferFunction("G", b=[1.0], a=[1.0, 2.0, 1.0])
    return bs.Model(plant).prescribe("u", Step(1.0, start_time=0.5))


def backward_paper_model() -> bs.Model:
    """Paper eq. (8): y prescribed through 25/(s^2 + 10 s + 25) of a unit step."""
    reference = Filter(
        Step(1.0, start_time=0.5), order=2, f_cut=5 / (2 * math.pi), normalized=False
    )
    return bs.Model(TransferFunction("G", b=[1.0], a=[1.0, 2.0, 1.0])).prescribe("y", reference)


def coefficients(lin: bs.Linearization, output: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Numerator (padded to the denominator's length) and monic denominator of one
    input-output transfer function, by python-control."""
    tf = control.tf(lin.system)
    num = np.atleast_1d(np.asarray(tf.num[output][0], dtype=float))
    den = np.atleast_1d(np.asarray(tf.den[output][0], dtype=float))
    num = np.concatenate([np.zeros(len(den) - len(num)), num])
    return num / den[0], den / den[0]


# -- paper section 3.2 --------------------------------------------------------------------


@pytest.mark.parametrize("where", ["steady", "result"])
def test_the_forward_paper_model_is_one_over_s2_2s_1(where: str) -> None:
    if where == "steady":
        lin = bs.linearize(forward_paper_model(), inputs=["u"], outputs=["y"], at={"u": 2.0})
        # At rest for u = 2: y = x1 = 2, x1' = x2 = 0.
        np.testing.assert_allclose(lin.x0, [2.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(lin.y0, [2.0], atol=1e-12)
    else:
        sim = bs.build(forward_paper_model(), 3.0, output_step=0.1)
        lin = bs.linearize(sim, inputs="u", outputs="y", at=sim.run(), time=1.0)
    num, den = coefficients(lin)
    np.testing.assert_allclose(den, [1.0, 2.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(num, [0.0, 0.0, 1.0], atol=1e-9)


def test_the_backward_paper_model_with_its_filter_is_eq_9() -> None:
    sim = bs.build(backward_paper_model(), 4.0, output_step=0.01, rtol=1e-10, atol=1e-12)
    res = sim.run()
    for lin in (
        bs.linearize(sim, inputs=["y"], outputs=["u", "y"], at=res, time=1.0),
        bs.linearize(sim, inputs=["y"], outputs=["u", "y"], at={"y": 1.0}),
        bs.linearize(sim, inputs=["x1"], outputs=["u", "y"], at=res, time=2.5),  # an alias
    ):
        num, den = coefficients(lin, 0)
        np.testing.assert_allclose(den, [1.0, 10.0, 25.0], atol=1e-9)
        np.testing.assert_allclose(num, [25.0, 50.0, 25.0], atol=1e-9)  # eq. (9)
        num_y, den_y = coefficients(lin, 1)
        np.testing.assert_allclose(den_y, [1.0, 10.0, 25.0], atol=1e-9)
        np.testing.assert_allclose(num_y, [0.0, 0.0, 25.0], atol=1e-9)  # eq. (8)
        # The plant has no states left: the filter's are the state-space model's.
        assert lin.states == (f"{lin.inputs[0]}.signal[0]", f"{lin.inputs[0]}.signal[1]")
    # The operating point on the result: u = 1 + e^{-5 s} (24 - 80 s), s = t - 0.5 (eq. 11).
    lin = bs.linearize(sim, inputs="y", outputs=["u"], at=res, time=1.0)
    assert lin.y0[0] == pytest.approx(1 + math.exp(-2.5) * (24 - 40), abs=1e-7)
    assert lin.u0[0] == 1.0  # the step's value after 0.5 s
    # The filter's two sections 5/(s + 5): y1 = 1 - e^{-5 s}, y = 1 - e^{-5 s} (1 + 5 s).
    np.testing.assert_allclose(
        lin.x0, [1 - math.exp(-2.5), 1 - 3.5 * math.exp(-2.5)], rtol=0, atol=1e-9
    )


# -- hand-derived nonlinear models ----------------------------------------------------------

M, DAMPING, C1, C3 = 2.0, 3.0, 0.01, 1e-4


class HardeningMass(bs.Component):
    """A mass m on a damper d and a hardening spring: x = c1 f + c3 f^3 gives the spring
    force f implicitly, m v' = u - f - d v."""

    def __init__(self) -> None:
        super().__init__("mass")
        self.x = self.variable("x", unit="m")
        self.v = self.variable("v", unit="m/s")
        self.f = self.variable("f", unit="N", start=1.0)
        self.u = self.input("u", unit="N")
        m = self.parameter("m", M, unit="kg")
        d = self.parameter("d", DAMPING, unit="N*s/m")
        c1 = self.parameter("c1", C1, unit="m/N")
        c3 = self.parameter("c3", C3, unit="m/N^3")
        self.equations(
            bs.der(self.x) == self.v,
            m * bs.der(self.v) == self.u - self.f - d * self.v,
            (self.x == c1 * self.f + c3 * self.f**3).named("spring"),
        )


def hardening_matrices(f: float) -> tuple[np.ndarray, ...]:
    """By hand: df = dx / (c1 + 3 c3 f^2); states (x, v), outputs (f, der(v))."""
    k = 1.0 / (C1 + 3 * C3 * f**2)  # the spring's stiffness at f
    a = np.array([[0.0, 1.0], [-k / M, -DAMPING / M]])
    b = np.array([[0.0], [1.0 / M]])
    c = np.array([[k, 0.0], a[1]])
    d = np.array([[0.0], [1.0 / M]])
    return a, b, c, d


def test_a_steady_state_from_a_given_input_and_its_hand_linearization() -> None:
    model = bs.Model(HardeningMass()).prescribe("u", Sine(5.0, f=1.0))
    sim = bs.build(model, 2.0, output_step=0.01)
    assert [loop["tears"] for loop in sim.compilation.report()["loops"]] == [["f"]]
    u0 = 5.0
    lin = bs.linearize(sim, inputs="u", outputs=["f", "der(v)"], at={"u": "5 N"})
    # At rest: v = 0, f = u, x = c1 u + c3 u^3.
    np.testing.assert_allclose(lin.x0, [C1 * u0 + C3 * u0**3, 0.0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(lin.y0, [u0, 0.0], rtol=1e-12, atol=1e-12)
    for got, want in zip((lin.A, lin.B, lin.C, lin.D), hardening_matrices(u0), strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_along_a_result_the_torn_force_is_eliminated_at_its_value_there() -> None:
    model = bs.Model(HardeningMass()).prescribe("u", Sine(5.0, f=1.0))
    sim = bs.build(model, 2.0, output_step=0.01)
    res = sim.run()
    for t in (0.25, 0.5, 1.37):
        lin = bs.linearize(sim, inputs="u", outputs=["f", "der(v)"], at=res, time=t)
        f = res.at("f", t)
        assert abs(f) > 1.0  # the stiffness differs from the one at f = 0
        for got, want in zip((lin.A, lin.B, lin.C, lin.D), hardening_matrices(f), strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_names_and_units_of_states_inputs_and_outputs() -> None:
    model = bs.Model(HardeningMass()).prescribe("u", Sine(5.0, f=1.0))
    lin = bs.linearize(model, inputs=["u"], outputs=["f", "der(v)"], at={"u": 1.0})
    assert (lin.states, lin.inputs, lin.outputs) == (("x", "v"), ("u",), ("f", "der(v)"))
    assert lin.state_units == ("m", "m/s")
    assert lin.input_units == ("N",)
    assert lin.output_units == ("N", "m/s^2")
    assert lin.unit("der(v)") == "m/s^2"
    system = lin.system
    assert isinstance(system, control.StateSpace)
    assert system.state_labels == ["x", "v"]
    assert system.input_labels == ["u"]
    assert system.output_labels == ["f", "der(v)"]
    np.testing.assert_array_equal(system.A, lin.A)
    assert "2 states" in repr(lin) and "steady state" in repr(lin)


def test_the_index_3_pendulum_linearized_along_its_swing() -> None:
    L, G, MASS = 1.0, 9.81, 1.0  # as conftest.CartesianPendulum's defaults
    sim = bs.build(
        bs.Model(CartesianPendulum(math.radians(40))), 1.0, output_step=0.01, rtol=1e-10, atol=1e-12
    )
    res = sim.run()
    for t in (0.1, 0.3, 0.62):
        lin = bs.linearize(sim, inputs=[], outputs=["y", "lam"], at=res, time=t)
        assert lin.states == ("x", "der(x)") and lin.state_units == ("m", "m/s")
        x, v = lin.x0
        q = L**2 - x**2  # y = -sqrt(q) on the lower branch
        # x'' = phi(x, v) = -x v^2/q - g x sqrt(q)/L^2 (from theta'' = -(g/L) sin(theta)).
        dphi_dx = -(v**2) / q - 2 * x**2 * v**2 / q**2 - G * math.sqrt(q) / L**2
        dphi_dx += G * x**2 / (L**2 * math.sqrt(q))
        dphi_dv = -2 * x * v / q
        np.testing.assert_allclose(lin.A, [[0.0, 1.0], [dphi_dx, dphi_dv]], rtol=1e-9, atol=1e-9)
        # lam = m v^2/q + m g sqrt(q)/L^2 (m x'' = -lam x).
        dlam_dx = 2 * MASS * v**2 * x / q**2 - MASS * G * x / (L**2 * math.sqrt(q))
        want_c = [[x / math.sqrt(q), 0.0], [dlam_dx, 2 * MASS * v / q]]
        np.testing.assert_allclose(lin.C, want_c, rtol=1e-9, atol=1e-9)
        assert lin.B.shape == (2, 0) and lin.D.shape == (2, 0)


# -- clear errors ----------------------------------------------------------------------------


def test_misspelled_inputs_and_outputs_say_what_was_meant() -> None:
    model = bs.Model(HardeningMass()).prescribe("u", Sine(5.0, f=1.0))
    with pytest.raises(UnknownNameError, match=r"unknown input 'uu'; did you mean u\?"):
        bs.linearize(model, inputs=["uu"], outputs=["f"], at={"u": 1.0})
    with pytest.raises(UnknownNameError, match=r"unknown output 'ff'; did you mean f\?"):
        bs.linearize(model, inputs=["u"], outputs=["ff"], at={"u": 1.0})
    with pytest.raises(LinearizationError, match=r"f is not an input of the model.*\(u\)"):
        bs.linearize(model, inputs=["f"], outputs=["x"], at={"u": 1.0})
    with pytest.raises(LinearizationError, match="needs the value of every input"):
        bs.linearize(model, inputs=["u"], outputs=["x"], at={})
    with pytest.raises(bs.QuantityError, match="at: u"):
        bs.linearize(model, inputs=["u"], outputs=["x"], at={"u": "3 m"})


def test_a_time_that_is_not_one_of_the_result_names_the_nearest() -> None:
    sim = bs.build(forward_paper_model(), 2.0, output_step=0.1)
    res = sim.run()
    with pytest.raises(LinearizationError, match=r"t = 0.33 s is not a time.*0.3 s and 0.4 s"):
        bs.linearize(sim, inputs="u", outputs="y", at=res, time=0.33)
    with pytest.raises(LinearizationError, match="time="):
        bs.linearize(sim, inputs="u", outputs="y", at=res)


def test_an_input_whose_derivatives_the_model_needs_is_not_proper() -> None:
    # The inverse of eq. (4) without a filter needs y'' (eq. 7): no state-space model.
    model = bs.Model(TransferFunction("G", b=[1.0], a=[1.0, 2.0, 1.0])).prescribe(
        "y", Sine(1.0, f=1.0)
    )
    with pytest.raises(LinearizationError, match=r"uses derivative 1 of y.*not proper.*order >= 1"):
        bs.linearize(model, inputs="y", outputs="u", at={"y": 0.0})


class FreeMass(bs.Component):
    """m x'' = F: a free integrator in x, at rest only for F = 0."""

    def __init__(self) -> None:
        super().__init__("body")
        self.x = self.variable("x", unit="m")
        self.v = self.variable("v", unit="m/s")
        self.F = self.input("F", unit="N")
        m = self.parameter("m", 2.0, unit="kg")
        self.equations(bs.der(self.x) == self.v, m * bs.der(self.v) == self.F)


def test_no_steady_state_and_a_steady_state_that_is_not_unique_are_refused() -> None:
    model = bs.Model(FreeMass()).prescribe("F", Step(1.0, start_time=0.0))
    with pytest.raises(LinearizationError, match=r"no steady state found.*d/dt v = 0"):
        bs.linearize(model, inputs="F", outputs="x", at={"F": 1.0})
    # x is held by nothing: without a force, any constant speed is a rest of v.
    with pytest.raises(LinearizationError, match=r"not unique.*do not fix v\b"):
        bs.linearize(model, inputs="F", outputs="x", at={"F": 0.0})


K_HOLD = 0.02  # W/N^2


class MeteredMass(HardeningMass):
    """The hardening mass with a meter of the power k_h f^2 that holding f costs."""

    def __init__(self) -> None:
        super().__init__()
        self.E = self.variable("E", unit="J", start=7.0)
        k_hold = self.parameter("k_hold", K_HOLD, unit="W/N^2")
        self.equations(bs.der(self.E) == k_hold * self.f**2)


def test_a_meter_that_nothing_depends_on_does_not_stop_the_rest() -> None:
    model = bs.Model(MeteredMass()).prescribe("u", Sine(5.0, f=1.0))
    u0 = 5.0
    lin = bs.linearize(model, inputs="u", outputs=["f"], at={"u": u0})
    assert lin.states == ("x", "v", "E")
    # The meter keeps its start value while it counts the holding losses k_h u^2.
    np.testing.assert_allclose(lin.x0, [C1 * u0 + C3 * u0**3, 0.0, 7.0], rtol=1e-12, atol=1e-14)
    a, b, _, _ = hardening_matrices(u0)
    k = 1.0 / (C1 + 3 * C3 * u0**2)
    want = np.zeros((3, 3))
    want[:2, :2] = a
    want[2, 0] = 2 * K_HOLD * u0 * k  # dE' = 2 k_h f df, df = k dx
    np.testing.assert_allclose(lin.A, want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(lin.B, np.vstack([b, [[0.0]]]), rtol=1e-12, atol=1e-12)


# -- the servo drive ---------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:.*is not differentiable where it switches")
def test_the_forward_servo_along_the_table2_cycle_agrees_with_central_differences() -> None:
    from backsim.compiler import compile_model
    from backsim.model.signal import segment_time
    from backsim.studies.case import load_case

    case = load_case(SERVO_CASE)
    settings = case.simulation
    backward = case.build_model()
    res = bs.simulate(
        backward,
        f"{settings.t_end} s",
        dict(case.variant("table2").parameters),
        output_step="1 ms",
        rtol=settings.rtol,
        atol=settings.atol,
    )
    forward = backward.free("x_p").prescribe("u", Spline.from_result(res, "u"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = compile_model(forward).compiled
    n, n_known = c.n_model_states, c.open_dae.size_in(4)[0]
    assert c.tear_names == ()  # the forward drive is an ODE once compiled
    states = c.state_names[:n]
    known = c.output_names[len(c.output_names) - n_known :]
    outputs = ["Q_A", "der(v_p)"]
    rows = [c.output_names.index(name) for name in outputs]
    scale = c.x_scale[:n]
    for t in (0.05, 0.3, 0.7, 1.15, 1.3, 1.45):  # extend, dwell under load, retract, rest
        lin = bs.linearize(forward, inputs="u", outputs=outputs, at=res, time=t)
        assert lin.states == states
        i = int(np.flatnonzero(np.isclose(res.time, t, rtol=0, atol=1e-12))[-1])
        x = np.array([res[name][i] for name in states])
        k = np.array([res[name][i] for name in known])
        p = [res.parameters[name] for name in c.parameter_names]
        p += [segment_time(t, c.breakpoints)]
        modes = np.zeros(c.dae["p"].numel() - len(p))
        for _ in range(3):  # the branches valid at the point
            switching = np.asarray(c.open_dae(t, x, ca.DM(0, 1), np.r_[p, modes], k)[3]).ravel()
            modes = (switching >= 0).astype(float)

        p_all = np.r_[p, modes]
        steps = 1e-6 * np.maximum(np.abs(x), scale)
        fd = np.column_stack(
            [central(c, t, x, k, p_all, rows, x_step=steps[j] * np.eye(n)[j]) for j in range(n)]
        )
        u_step = np.zeros(n_known)
        u_step[known.index("u")] = 1e-8
        fd_u = central(c, t, x, k, p_all, rows, k_step=u_step)[:, None]
        # Compared in the states' nominal sizes (pressures in 1e7 Pa, positions in m).
        out_scale = np.maximum(np.abs(fd[n:]).max(axis=1), 1e-300)[:, None]
        got = [lin.A * scale / scale[:, None], lin.B / scale[:, None]]
        want = [fd[:n] * scale / scale[:, None], fd_u[:n] / scale[:, None]]
        got += [lin.C * scale / out_scale, lin.D / out_scale]
        want += [fd[n:] * scale / out_scale, fd_u[n:] / out_scale]
        for a, b in zip(got, want, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-5 * np.max(np.abs(b)))


def central(
    c: object,
    t: float,
    x: np.ndarray,
    k: np.ndarray,
    p: np.ndarray,
    rows: list[int],
    *,
    x_step: np.ndarray | None = None,
    k_step: np.ndarray | None = None,
) -> np.ndarray:
    """Central difference of the compiled model's own rates x' and outputs ``rows`` (a
    model without tears: ``compiled.open_dae``) along a step of the states or the known
    values."""
    dx = np.zeros_like(x) if x_step is None else x_step
    dk = np.zeros_like(k) if k_step is None else k_step

    def at(sign: float) -> np.ndarray:
        rates, _, others, _ = c.open_dae(t, x + sign * dx, ca.DM(0, 1), p, k + sign * dk)  # type: ignore[attr-defined]
        return np.concatenate([np.asarray(rates).ravel(), np.asarray(others).ravel()[rows]])

    return (at(1.0) - at(-1.0)) / (2 * max(np.max(np.abs(dx)), np.max(np.abs(dk), initial=0.0)))
