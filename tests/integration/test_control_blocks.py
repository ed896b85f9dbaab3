"""Controller blocks (backsim.library.control) against closed forms.

Each block runs forward in a small closed loop whose answer is known by hand: a mass on a
damper under P and PI velocity control, an open-loop PI held at its limit, a double
integrator under pole-placement state feedback, low-pass step responses, a clipped sine,
and the feedforward spline of a backward run (paper sec. 3.2, eqs. 9-11).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import backsim as bs
from backsim.compiler.errors import DimensionError
from backsim.library.blocks import TransferFunction
from backsim.library.control import (
    PID,
    Feedforward,
    FirstOrderLowPass,
    Saturation,
    SecondOrderLowPass,
    StateFeedback,
    gain_unit,
)
from backsim.library.mechanics import (
    Damper,
    Fixed,
    ForceSource,
    Mass,
    PositionSensor,
    VelocitySensor,
)
from backsim.library.signals import Constant, Filter, Sine, Spline, Step, Sum
from backsim.model import Component, ModelError
from backsim.units import parse_unit
from conftest import ROOT

TIGHT = {"rtol": 1e-10, "atol": 1e-12}


def same_unit(a: str, b: str) -> bool:
    """Whether two unit strings are the same unit (same dimension and scale)."""
    return bool(parse_unit(a) == parse_unit(b))


# -- units -------------------------------------------------------------------------------


def test_gain_units_follow_from_the_signal_units():
    assert same_unit(gain_unit("1", "m"), "1/m")
    assert same_unit(gain_unit("1", "m", -1), "1/(m*s)")
    assert same_unit(gain_unit("1", "m", 1), "s/m")
    assert same_unit(gain_unit("N", "m/s"), "N*s/m")
    assert gain_unit("m", "m") == "1"
    pid = PID("pid", 2.0, 3.0, 0.1, u_max=1.0, error_unit="m", output_unit="1")
    assert same_unit(pid.k_p.unit, "1/m") and same_unit(pid.k_i.unit, "1/(m*s)")
    assert same_unit(pid.k_d.unit, "s/m") and same_unit(pid.T_f.unit, "s")
    assert same_unit(pid.T_t.unit, "s") and same_unit(pid.u_max.unit, "1")
    fb = StateFeedback(
        "fb", [1.0, 2.0], N=1.0, state_units=["m", "m/s"], output_units="N", reference_units="m"
    )
    units = {p: fb.declared_parameters[p].unit for p in ("K_1_1", "K_1_2", "N_1_1")}
    assert same_unit(units["K_1_1"], "N/m") and same_unit(units["K_1_2"], "N*s/m")
    assert same_unit(units["N_1_1"], "N/m")


def test_a_controller_wired_to_a_signal_of_another_dimension_is_refused_at_build():
    loop = VelocityLoop(m=2.0, d=4.0, k_p=6.0, error_unit="m")  # the sensor gives m/s
    with pytest.raises(DimensionError) as err:
        bs.build(bs.Model(loop).prescribe("pid.u_s", Step(0.5)), 1.0)
    assert "pid.u_m" in err.value.variables


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda: PID("p", error_unit="banana"), "error_unit"),
        (lambda: PID("p", output_unit=""), "output_unit"),
        (lambda: PID("p", 1.0, 1.0, u_max=1.0, u_min=2.0), "u_min < u_max"),
        (lambda: PID("p", 0.0, 1.0, u_max=1.0), "give T_t"),
        (lambda: PID("p", 0.0, None, 1.0), "give T_f"),
        (lambda: PID("p", 1.0, None, None, T_t=1.0), "needs k_i"),
        (lambda: PID("p", 1.0, 1.0, None, T_t=1.0), "needs output limits"),
        (lambda: PID("p", 1.0, T_f=-1.0, k_d=1.0), "T_f"),
        (lambda: Saturation("s", 1.0, u_min=1.0), "u_min < u_max"),
        (lambda: StateFeedback("f", [1.0, 2.0], state_units=["m"]), "state_units"),
        (lambda: StateFeedback("f", [[1.0], [2.0]], N=[[1.0]]), "one per output"),
        (lambda: FirstOrderLowPass("f", "5 m"), "T"),
        (lambda: SecondOrderLowPass("f", "3 Hz"), "rad/s"),
    ],
)
def test_bad_arguments_are_refused_in_the_engineers_words(make, words):
    with pytest.raises(ModelError, match=re.escape(words)):
        make()


# -- PID in closed loop on a first-order plant -------------------------------------------


class VelocityLoop(Component):
    """A mass ``m`` on a damper ``d`` to ground, pushed by a force the PID commands from
    the measured velocity: ``m v' = f - d v``, the first-order plant ``1/(m s + d)``."""

    def __init__(self, m: float, d: float, k_p: float, *, error_unit: str = "m/s", **pid):
        super().__init__("loop")
        self.ground = self.add(Fixed("ground"))
        self.damper = self.add(Damper("damper", d))
        self.mass = self.add(Mass("mass", m, fixed=True))
        self.force = self.add(ForceSource("force"))
        self.speed = self.add(VelocitySensor("speed"))
        self.pid = self.add(PID("pid", k_p, error_unit=error_unit, output_unit="N", **pid))
        self.connect(self.ground.flange, self.damper.flange_a)
        self.connect(self.damper.flange_b, self.mass.flange_a)
        self.connect(self.force.flange, self.mass.flange_b)
        self.connect(self.speed.flange, self.mass.flange_b)
        self.connect(self.speed.v, self.pid.u_m)
        self.connect(self.pid.y, self.force.f)


M, D, KP, R = 2.0, 4.0, 6.0, 0.5  # kg, N.s/m, N.s/m, m/s


def run_loop(t_end: float, **pid) -> bs.Result:
    loop = VelocityLoop(M, D, pid.pop("k_p", KP), **pid)
    model = bs.Model(loop).prescribe("pid.u_s", Step(R))  # from t = 0 on
    return bs.build(model, t_end, output_step=1e-2, **TIGHT).run()


def test_p_control_of_a_first_order_plant_leaves_the_closed_form_error():
    res = run_loop(5.0)
    t = res.time
    # m v' = k_p (r - v) - d v: v = r k_p/(k_p + d) (1 - exp(-(k_p + d) t/m)).
    v = R * KP / (KP + D) * (1 - np.exp(-(KP + D) * t / M))
    np.testing.assert_allclose(res["mass.v"], v, atol=1e-9)
    np.testing.assert_allclose(res["pid.e"], R - v, atol=1e-9)
    assert res["pid.e"][-1] == pytest.approx(R * D / (KP + D), rel=1e-8)  # r d/(k_p + d)


def test_pi_control_removes_the_steady_state_error():
    # T_i = k_p/k_i = m/d cancels the plant's pole: the loop is 1/(1 + m s/k_p).
    res = run_loop(3.0, k_i=KP * D / M)
    t = res.time
    np.testing.assert_allclose(res["mass.v"], R * (1 - np.exp(-KP * t / M)), atol=1e-9)
    assert abs(res["pid.e"][-1]) < 1e-3 * R
    np.testing.assert_allclose(res["pid.I"], D * R * (1 - np.exp(-KP * t / M)), atol=1e-9)


def test_the_derivative_filter_step_response():
    k_d, T_f, E, t0 = 0.3, 0.05, 2.0, 0.1
    pid = PID("pid", 0.0, None, k_d, T_f=T_f)
    model = bs.Model(pid).prescribe("u_s", Step(E, start_time=t0)).prescribe("u_m", Constant(0))
    res = bs.build(model, 0.5, output_step=1e-3, **TIGHT).run()
    t = res.time
    after = t >= t0
    after[np.flatnonzero(t == t0)[0]] = False  # the left limit at t0: still 0
    # D(s) = k_d s/(T_f s + 1): a step E gives D = k_d E/T_f exp(-(t - t0)/T_f).
    expected = np.where(after, k_d * E / T_f * np.exp(-(t - t0) / T_f), 0.0)
    np.testing.assert_allclose(res["y"], expected, atol=1e-8)


# -- anti-windup -------------------------------------------------------------------------

KP_W, KI_W, U_MAX, T_T, T1 = 2.0, 4.0, 1.0, 0.5, 2.0


def held_at_the_limit(T_t: float) -> bs.Result:
    """A PI (limits +-1) on the error e = 1 until T1, then -0.5 (no plant)."""
    pid = PID("pid", KP_W, KI_W, u_max=U_MAX, T_t=T_t)
    error = Sum(Step(1.0), Step(-1.5, start_time=T1))
    model = bs.Model(pid).prescribe("u_s", error).prescribe("u_m", Constant(0.0))
    return bs.build(model, 5.5, output_step=1e-2, **TIGHT).run()


def test_back_calculation_keeps_the_integrator_bounded_and_recovers_at_once():
    res = held_at_the_limit(T_T)
    t, integral = res.time, res["I"]
    # Held at u_max with e = 1: I' = k_i e + (u_max - k_p e - I)/T_t, so I settles at
    # I* = u_max - k_p e + k_i T_t e = 1 (hand numbers), I = I*(1 - exp(-t/T_t)).
    i_star = U_MAX - KP_W + KI_W * T_T
    before = t < T1
    np.testing.assert_allclose(integral[before], i_star * (1 - np.exp(-t[before] / T_T)), atol=1e-9)
    assert integral.max() <= i_star
    # At T1 the error becomes -0.5: v = -1 + I(T1) is inside the limits at once, I falls
    # at k_i e = -2 /s until v reaches u_min = -1 at t_a = T1 + I(T1)/2, then tracks it:
    # I' = -2 + (-1 - v)/T_t = -2 - 2 I, I = -1 + exp(-2 (t - t_a)).
    i_1 = i_star * (1 - math.exp(-T1 / T_T))
    t_a = T1 + i_1 / 2
    linear = (t > T1) & (t <= t_a)
    np.testing.assert_allclose(integral[linear], i_1 - 2 * (t[linear] - T1), atol=1e-8)
    tracking = t > t_a
    np.testing.assert_allclose(integral[tracking], -1 + np.exp(-2 * (t[tracking] - t_a)), atol=1e-8)
    assert res["y"][np.flatnonzero(t > T1)[1]] < U_MAX  # out of saturation right after T1
    assert [when for when, _ in res.events] == pytest.approx([T1, t_a], abs=1e-9)


def test_without_anti_windup_the_integrator_winds_up():
    res = held_at_the_limit(math.inf)
    t, integral = res.time, res["I"]
    # No tracking: I = k_i t while e = 1, then falls at 2 /s from I(T1) = 8; the output
    # stays at u_max until v = -1 + I drops below 1, at t = T1 + 3 s = 5 s.
    before = t < T1
    np.testing.assert_allclose(integral[before], KI_W * t[before], atol=1e-9)
    assert integral.max() == pytest.approx(KI_W * T1, rel=1e-9)
    held = (t > T1) & (t < 5.0)
    np.testing.assert_allclose(res["y"][held], U_MAX, atol=1e-12)
    late = t > 5.0
    np.testing.assert_allclose(res["y"][late], -1 + KI_W * T1 - 2 * (t[late] - T1), atol=1e-8)


def test_anti_windup_in_closed_loop_bounds_the_integrator_and_the_overshoot():
    r, u_max = 0.6, 2.5  # the force limit is just above the d r = 2.4 N the setpoint needs
    k_i = KP * D / M
    t_t = KP / k_i  # the default: T_i
    runs = {}
    for label, T_t in (("anti-windup", None), ("windup", math.inf)):
        loop = VelocityLoop(M, D, KP, k_i=k_i, u_max=u_max, T_t=T_t)
        model = bs.Model(loop).prescribe("pid.u_s", Step(r))
        runs[label] = bs.build(model, 8.0, output_step=1e-2, **TIGHT).run()
    aw, wu = runs["anti-windup"], runs["windup"]
    assert aw.parameters["pid.T_t"] == pytest.approx(t_t)
    # Held at u_max with 0 <= e <= r: I' <= (u_max + (k_i T_t - k_p) e - I)/T_t, so
    # I <= u_max + max(0, k_i T_t - k_p) r = u_max (here k_i T_t = k_p).
    bound = u_max + max(0.0, k_i * t_t - KP) * r
    held = np.abs(aw["pid.y"] - u_max) < 1e-12
    assert held[:10].all() and aw["pid.I"][held].max() <= bound + 1e-9
    assert wu["pid.I"].max() > bound + 0.5  # the same loop winds up without it
    overshoot = {k: run["mass.v"].max() - r for k, run in runs.items()}
    assert overshoot["anti-windup"] < 1e-3 * r < overshoot["windup"]
    assert abs(aw["mass.v"][-1] - r) < 1e-3 * r  # recovered


# -- saturation --------------------------------------------------------------------------


def clipped_sine() -> bs.Result:
    limit = Saturation("limit", 1.0, u_min=-0.5)
    model = bs.Model(limit).prescribe("u", Sine(2.0, f=1.0))
    return bs.build(model, 1.0, output_step=1e-3, **TIGHT).run()


def test_saturation_clips_exactly_and_locates_each_crossing():
    res = clipped_sine()
    np.testing.assert_allclose(res["y"], np.clip(2 * np.sin(2 * np.pi * res.time), -0.5, 1.0))
    # 2 sin(2 pi t) = 1 at t = 1/12, 5/12; = -0.5 at t = 1/2 + asin(1/4)/(2 pi), 1 - ...
    a = math.asin(0.25) / (2 * math.pi)
    crossings = [1 / 12, 5 / 12, 0.5 + a, 1.0 - a]
    np.testing.assert_allclose([when for when, _ in res.events], crossings, atol=1e-9)


# -- state feedback ----------------------------------------------------------------------


class PositionLoop(Component):
    """Masses on frictionless slides (``m x'' = f``: double integrators), each force
    commanded by one state feedback from the measured positions and velocities."""

    def __init__(self, masses: list[float], K, N, x0: float = 0.0):
        super().__init__("axes")
        n = len(masses)
        self.fb = self.add(
            StateFeedback(
                "fb",
                K,
                N=N,
                state_units=["m", "m/s"] * n,
                output_units="N",
                reference_units="m",
            )
        )
        for i, m in enumerate(masses):
            mass = self.add(Mass(f"mass{i + 1}", m, s_start=x0, fixed=True))
            force = self.add(ForceSource(f"force{i + 1}"))
            pos = self.add(PositionSensor(f"pos{i + 1}"))
            vel = self.add(VelocitySensor(f"vel{i + 1}"))
            for part in (force, pos, vel):
                self.connect(part.flange, mass.flange_a)
            self.connect(pos.s, self.fb.x[2 * i])
            self.connect(vel.v, self.fb.x[2 * i + 1])
            self.connect(self.fb.u[i], force.f)


def test_pole_placement_on_a_double_integrator():
    import control

    m = 2.0
    # Poles -1, -2: m s^2 + k2 s + k1 = m (s + 1)(s + 2), so K = [2 m, 3 m]; N = k1 makes
    # the static gain from r to x one.
    K = np.array([[2 * m, 3 * m]])
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1 / m]])
    np.testing.assert_allclose(np.ravel(control.acker(A, B, [-1.0, -2.0])), K[0], rtol=1e-12)
    model = bs.Model(PositionLoop([m], K, N=2 * m)).prescribe("fb.r1", Step(1.0))
    res = bs.build(model, 6.0, output_step=1e-2, **TIGHT).run()
    t = res.time
    np.testing.assert_allclose(res["mass1.s"], 1 - 2 * np.exp(-t) + np.exp(-2 * t), atol=1e-9)
    # u = m x'' = m (4 e^-2t - 2 e^-t)
    np.testing.assert_allclose(res["fb.u1"], m * (4 * np.exp(-2 * t) - 2 * np.exp(-t)), atol=1e-8)


def test_state_feedback_of_two_axes_from_rest_and_from_an_offset():
    m_a, m_b = 1.0, 0.5
    # Axis a: poles -1, -2 (K = [2, 3] m_a); axis b: -3 twice ((s + 3)^2: K = [9, 6] m_b).
    K = [[2 * m_a, 3 * m_a, 0, 0], [0, 0, 9 * m_b, 6 * m_b]]
    N = [[2 * m_a, 0.0], [0.0, 9 * m_b]]
    model = (
        bs.Model(PositionLoop([m_a, m_b], K, N, x0=0.2))
        .prescribe("fb.r1", Constant(0.0))
        .prescribe("fb.r2", Step(1.0, start_time=1.0))
    )
    res = bs.build(model, 5.0, output_step=1e-2, **TIGHT).run()
    t = res.time
    # From x = 0.2 at rest with r = 0: x = 0.2 (2 e^-t - e^-2t).
    np.testing.assert_allclose(res["mass1.s"], 0.2 * (2 * np.exp(-t) - np.exp(-2 * t)), atol=1e-9)
    # From 0.2: 0.2 (1 + 3t) e^-3t, plus the step to 1 at t = 1: 1 - (1 + 3s) e^-3s.
    s = np.maximum(t - 1.0, 0.0)
    free = 0.2 * (1 + 3 * t) * np.exp(-3 * t)
    np.testing.assert_allclose(res["mass2.s"], free + 1 - (1 + 3 * s) * np.exp(-3 * s), atol=1e-9)


# -- measurement filters -----------------------------------------------------------------


def step_response(block: Component, t0: float, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    res = bs.build(bs.Model(block).prescribe("u", Step(1.0, start_time=t0)), t_end, **TIGHT).run()
    return res.time - t0, res["y"]


def test_first_order_low_pass_step_response():
    T = 0.2
    s, y = step_response(FirstOrderLowPass("lp", "200 ms", unit="m"), 0.1, 1.5)
    np.testing.assert_allclose(y, np.where(s > 0, 1 - np.exp(-np.maximum(s, 0) / T), 0), atol=1e-9)


@pytest.mark.parametrize("zeta", [0.3, 1.0])
def test_second_order_low_pass_step_response(zeta):
    w = 10.0
    s, y = step_response(SecondOrderLowPass("lp", w, zeta, unit="Pa"), 0.1, 2.0)
    s = np.maximum(s, 0.0)
    if zeta < 1:
        w_d = w * math.sqrt(1 - zeta**2)
        decay = np.cos(w_d * s) + zeta * w / w_d * np.sin(w_d * s)
    else:
        decay = 1 + w * s
    np.testing.assert_allclose(y, 1 - np.exp(-zeta * w * s) * decay, atol=1e-9)


# -- feedforward from a result -----------------------------------------------------------


@pytest.mark.parametrize("m", [1, 2])
def test_the_hermite_spline_reproduces_polynomials_of_its_degree(m):
    rng = np.random.default_rng(1)
    t = np.sort(np.r_[0.0, rng.uniform(0.0, 2.0, 9), 2.0])
    coef = rng.normal(size=2 * m + 2)  # a polynomial of degree 2m + 1
    columns = [np.polyval(np.polyder(coef, k), t) for k in range(m + 1)]
    spline = Spline(t, columns[0], derivatives=columns[1:])
    assert spline.supplies == m and spline.breakpoints() == ()
    tt = np.linspace(0.0, 2.0, 301)
    for k in range(m + 1):
        exact = np.polyval(np.polyder(coef, k), tt)
        np.testing.assert_allclose(spline.evaluate(tt, k), exact, atol=1e-10 * 10**k)


@pytest.mark.parametrize(("m", "order"), [(0, 4), (1, 4), (2, 6)])
def test_the_spline_error_falls_with_the_interpolation_order(m, order):
    # Values only: the not-a-knot cubic spline, O(h^4) (its end conditions add a term
    # that fades as h falls); Hermite with m derivatives: O(h^(2m + 2)). Halving h
    # divides the error by 2^order.
    def error(n: int) -> float:
        t = np.linspace(0.0, 2.0, n + 1)
        columns = [3.0**k * np.sin(3.0 * t + k * np.pi / 2) for k in range(m + 1)]
        spline = Spline(t, columns[0], derivatives=columns[1:])
        tt = np.linspace(0.0, 2.0, 2001)
        return float(np.max(np.abs(spline.evaluate(tt) - np.sin(3.0 * tt))))

    errors = [error(n) for n in (20, 40, 80)]
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(rates > order - 0.1) and np.all(rates < order + 0.5), rates


T_STEP = 0.5


def paper_inverse() -> tuple[bs.Result, TransferFunction]:
    """Paper sec. 3.2: y = 25/(s^2 + 10 s + 25) of a unit step at 0.5 s prescribed on
    G = 1/(s + 1)^2; the backward run computes u = y'' + 2 y' + y."""
    reference = Filter(
        Step(1.0, start_time=T_STEP), order=2, f_cut=5 / (2 * math.pi), normalized=False
    )
    backward = bs.Model(TransferFunction("G", b=[1.0], a=[1.0, 2.0, 1.0])).prescribe("y", reference)
    return bs.build(backward, 3.0, output_step=1e-3, **TIGHT).run(), reference


class Replay(Component):
    """G = 1/(s + 1)^2 driven forward by the feedforward of a backward run."""

    def __init__(self, result: bs.Result):
        super().__init__("replay")
        self.ff = self.add(Feedforward("ff", result, "u", unit="1"))
        self.plant = self.add(TransferFunction("G", b=[1.0], a=[1.0, 2.0, 1.0]))
        self.connect(self.ff.y, self.plant.u)


def test_feedforward_replays_a_backward_input_exactly_and_keeps_its_breakpoint():
    res, _ = paper_inverse()
    replay = Replay(res)
    spline = replay.ff.signal
    assert spline.breakpoints() == (T_STEP,) and spline.supplies == 2
    # Eqs. 9-11: u = 1 + exp(-5 s)(24 - 80 s) after the step (s = t - 0.5), 0 before.
    mid = np.linspace(T_STEP + 5e-4, 2.9995, 2500)  # between the samples
    s = mid - T_STEP
    np.testing.assert_allclose(spline.evaluate(mid), 1 + np.exp(-5 * s) * (24 - 80 * s), atol=1e-7)
    left, right = spline.evaluate(np.array([T_STEP - 1e-9, T_STEP]))
    assert abs(left) < 1e-9 and right == pytest.approx(25.0, abs=1e-9)
    fwd = bs.build(bs.Model(replay), 3.0, output_step=1e-3, init="start", **TIGHT).run()
    assert np.max(np.abs(fwd["G.y"] - res["y"])) < 1e-7


def test_feedforward_takes_the_derivatives_the_result_carries():
    res, _ = paper_inverse()
    assert "der(y)" in res and "der(y,2)" in res  # the backward run differentiated y
    ff = Feedforward("ff", res, "y", unit="1")
    spline = ff.signal
    assert spline.supplies == 2 and T_STEP in spline.breakpoints()
    # Through the samples and their recorded derivatives (right limits at the jump).
    inside = np.flatnonzero(np.diff(res.time) > 0)[1:]
    for k, name in enumerate(("y", "der(y)", "der(y,2)")):
        np.testing.assert_allclose(
            spline.evaluate(res.time[inside], k), res[name][inside], atol=1e-9
        )


def test_feedforward_keeps_the_events_of_a_result_as_breakpoints():
    res = clipped_sine()
    spline = Feedforward("ff", res, "y", unit="1").signal
    np.testing.assert_allclose(spline.breakpoints(), [when for when, _ in res.events], atol=0)
    # Split at the kinks, each piece is smooth: the spline follows the clipped sine.
    tt = np.linspace(0.0, 1.0, 4001)
    np.testing.assert_allclose(
        spline.evaluate(tt), np.clip(2 * np.sin(2 * np.pi * tt), -0.5, 1.0), atol=1e-9
    )


def test_feedforward_needs_a_unit_where_the_result_has_none():
    res, _ = paper_inverse()
    with pytest.raises(ModelError, match="declares no unit for 'u'"):
        Feedforward("ff", res, "u")
    with pytest.raises(bs.UnknownNameError, match="no variable 'uu'"):
        Feedforward("ff", res, "uu", unit="1")


# -- the guide -----------------------------------------------------------------------------


def test_the_control_guide_runs_as_written():
    text = (ROOT / "docs" / "control.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) == 3
    scope: dict = {}
    for block in blocks:
        exec(compile(block, "docs/control.md", "exec"), scope)
    m, k_p, r = (scope[k] for k in ("m", "k_p", "r"))
    # The PI loop with T_i = m/d: v = r (1 - exp(-k_p t/m)).
    res = scope["res"]
    np.testing.assert_allclose(
        res["slide.mass.v"], r * (1 - np.exp(-k_p * res.time / m)), atol=1e-6
    )
    assert same_unit(res.units["slide.force.f"], "N")
    # Feedforward from the backward run: the loop tracks the profile to the tolerance.
    assert scope["max_error"] < 1e-8 * r
    assert np.max(np.abs(scope["run"]["pid.I"])) < 1e-6 * scope["sized"]["force.f"].max()
    # The pole placement of the guide: K = [2 m, 3 m] (hand derivation, poles -1, -2).
    np.testing.assert_allclose(scope["K"], [[2 * m, 3 * m]], rtol=1e-12)
