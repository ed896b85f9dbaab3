"""Electromechanical converters (EMF, DC motor) against closed-form solutions."""

from __future__ import annotations

import math

import numpy as np
import pytest

import backsim as bs
from backsim.library.converters import EMF, DCMotor
from backsim.library.electrical import Ground, VoltageSource
from backsim.library.rotational import AngleSensor, TorqueSource
from backsim.library.signals import Constant, Filter, PiecewiseLinear
from backsim.model import Component, ModelError

R, L, K, J = 1.0, 1e-3, 0.1, 1e-4
U, TAU_L = 12.0, 0.05


def time_constants(R: float, k: float) -> float:
    """The electrical plus the mechanical time constant [s] of the motor."""
    return L / R + J * R / k**2


class LoadedMotor(Component):
    """Voltage source -- DC motor -- ground; a torque source loads the shaft."""

    def __init__(self, *, fixed: bool = True):
        super().__init__("drive")
        self.ground = self.add(Ground("ground"))
        self.source = self.add(VoltageSource("source"))
        self.motor = DCMotor("motor", R, L, K, J, fixed=fixed)
        self.add(self.motor)
        self.load = self.add(TorqueSource("load"))
        self.connect(self.ground.p, self.source.n)
        self.connect(self.source.p, self.motor.p)
        self.connect(self.motor.n, self.ground.p)
        self.connect(self.motor.flange, self.load.flange)


def steady_state(U: float, R: float, k: float, tau_L: float) -> tuple[float, float]:
    """Speed [rad/s] and current [A] of a DC motor at ``U`` [V] under ``tau_L`` [N.m]."""
    return (U - R * tau_L / k) / k, tau_L / k


def forward_run(R: float = R, k: float = K) -> bs.Result:
    # The load torque acts against the motion: the torque source drives in -phi.
    model = (
        bs.Model(LoadedMotor())
        .prescribe("source.v", Constant(U))
        .prescribe("load.tau", Constant(-TAU_L))
    )
    T = 20 * time_constants(R, k)
    simulation = bs.build(model, T, output_step=T / 100, rtol=1e-11, atol=1e-12)
    return simulation.run({"motor.R": R, "motor.k": k})


def test_dc_motor_reaches_the_steady_speed_and_current():
    res = forward_run()
    w_ss, i_ss = steady_state(U, R, K, TAU_L)
    assert res["motor.inertia.w"][-1] == pytest.approx(w_ss, rel=1e-6)
    assert res["motor.emf.w"][-1] == pytest.approx(w_ss, rel=1e-6)
    assert res["motor.inductor.i"][-1] == pytest.approx(i_ss, rel=1e-6)
    # The source's current flows into its + pin: feeding the motor, it is -i.
    assert res["source.i"][-1] == pytest.approx(-i_ss, rel=1e-6)
    assert res["motor.emf.tau"][-1] == pytest.approx(TAU_L, rel=1e-6)
    # Power balance: u*i = R*i^2 + tau_L*w (the inductor and rotor store nothing more).
    u_i = res["source.P"][-1]
    assert u_i == pytest.approx(U * i_ss, rel=1e-6)
    assert u_i == pytest.approx(R * i_ss**2 + TAU_L * w_ss, rel=1e-6)
    assert res["motor.resistor.P_loss"][-1] == pytest.approx(R * i_ss**2, rel=1e-6)
    assert -res["load.P"][-1] == pytest.approx(TAU_L * w_ss, rel=1e-6)


def test_motor_parameters_are_settable_by_the_run():
    R2, k2 = 2.0, 0.12
    res = forward_run(R2, k2)
    w_ss, i_ss = steady_state(U, R2, k2, TAU_L)
    assert res["motor.inertia.w"][-1] == pytest.approx(w_ss, rel=1e-6)
    assert res["motor.inductor.i"][-1] == pytest.approx(i_ss, rel=1e-6)


def filtered_ramp(a: float, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A unit ramp starting at ``s = 0`` through ``a^2/(s + a)^2``: value and two derivatives."""
    on = s >= 0
    s = np.where(on, s, 0.0)
    e = np.exp(-a * s)
    value = s - 2 * (1 - e) / a + s * e
    first = 1 - (1 + a * s) * e
    second = a**2 * s * e
    return value * on, first * on, second * on


class FreeMotor(Component):
    """Voltage source -- DC motor -- ground, no load; the shaft angle is measured."""

    def __init__(self):
        super().__init__("free")
        self.ground = self.add(Ground("ground"))
        self.source = self.add(VoltageSource("source"))
        self.motor = DCMotor("motor", R, L, K, J)
        self.add(self.motor)
        self.angle = self.add(AngleSensor("angle"))
        self.connect(self.ground.p, self.source.n)
        self.connect(self.source.p, self.motor.p)
        self.connect(self.motor.n, self.ground.p)
        self.connect(self.motor.flange, self.angle.flange)


SPEED_T = (0.0, 0.01, 0.03, 0.05, 0.08)
SPEED_W = (0.0, 0.0, 100.0, 100.0, -20.0)


@pytest.mark.parametrize("output_step", [1e-4, 0.01])
def test_backward_motor_gives_the_voltage_a_speed_profile_needs(output_step):
    f_cut = 100.0
    speed = Filter(PiecewiseLinear(SPEED_T, SPEED_W), order=2, f_cut=f_cut)
    # The speed is prescribed; the source voltage, left unprescribed, is what the
    # inverse computes.
    model = bs.Model(FreeMotor()).prescribe("motor.inertia.w", speed)
    # The shaft angle is a state that the speed leaves free: it starts at its start value.
    simulation = bs.build(model, 0.1, output_step=output_step, rtol=1e-11, atol=1e-12, init="start")
    res = simulation.run()
    t = res.time
    # Critically damped, normalized so |H| = 1/sqrt(2) at f_cut: both poles at -a.
    a = 2 * math.pi * f_cut / math.sqrt(math.sqrt(2.0) - 1.0)
    slopes = np.diff(SPEED_W) / np.diff(SPEED_T)
    kinks = np.diff(np.concatenate([[0.0], slopes, [0.0]]))
    w, dw, ddw = (np.zeros_like(t) for _ in range(3))
    for kink, t_k in zip(kinks, SPEED_T, strict=True):
        value, first, second = filtered_ramp(a, t - t_k)
        w, dw, ddw = w + kink * value, dw + kink * first, ddw + kink * second
    w_peak, dw_peak = np.max(np.abs(w)), np.max(np.abs(dw))
    np.testing.assert_allclose(res["motor.inertia.w"], w, rtol=1e-6, atol=1e-7 * w_peak)
    # No load: the whole EMF torque accelerates the rotor, i = J*dw/dt/k.
    i, di = J * dw / K, J * ddw / K
    i_peak = J * dw_peak / K
    np.testing.assert_allclose(res["motor.inductor.i"], i, rtol=1e-6, atol=1e-7 * i_peak)
    u = R * i + L * di + K * w
    u_peak = np.max(np.abs(u))
    np.testing.assert_allclose(res["source.v"], u, rtol=1e-6, atol=1e-7 * u_peak)
    np.testing.assert_allclose(res["angle.phi"], res["motor.inertia.phi"], rtol=1e-12)


def test_emf_variables_and_units():
    emf = EMF("emf", 0.2)
    assert emf.k.unit == "N.m/A"
    assert emf.flange.tau.kind == "flow" and emf.p.i.kind == "flow"


@pytest.mark.parametrize(
    "make",
    [
        lambda: EMF("emf", 0.0),
        lambda: DCMotor("m", -1.0, L, K, J),
        lambda: DCMotor("m", R, 0.0, K, J),
        lambda: DCMotor("m", R, L, -K, J),
        lambda: DCMotor("m", R, L, K, 0.0),
    ],
)
def test_non_positive_parameters_are_refused(make):
    with pytest.raises(ModelError):
        make()
