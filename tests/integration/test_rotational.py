"""Rotational mechanics library against closed-form solutions."""

from __future__ import annotations

import math

import numpy as np
import pytest

import backsim as bs
from backsim.library.mechanics import LoadForce, Mass
from backsim.library.rotational import (
    AngleSensor,
    BearingFriction,
    Damper,
    Fixed,
    Flange,
    GearWithEfficiency,
    IdealGear,
    IdealScrew,
    Inertia,
    ScrewWithEfficiency,
    SpeedSensor,
    SpeedSource,
    Spring,
    TorqueSource,
)
from backsim.library.signals import Constant, Filter, PiecewiseLinear
from backsim.model import Component


class DrivenInertia(Component):
    """A torque source spinning an inertia from rest, with angle and speed sensors."""

    def __init__(self, J: float, *, fixed: bool = True):
        super().__init__("driven")
        self.source = self.add(TorqueSource("source"))
        self.inertia = self.add(Inertia("inertia", J, fixed=fixed))
        self.angle = self.add(AngleSensor("angle"))
        self.speed = self.add(SpeedSensor("speed"))
        self.connect(self.source.flange, self.inertia.flange_a)
        self.connect(self.inertia.flange_b, self.angle.flange)
        self.connect(self.inertia.flange_b, self.speed.flange)


@pytest.mark.parametrize("output_step", [1e-2, 0.5])
def test_inertia_under_a_constant_torque(output_step):
    J, tau = 0.02, 3.0
    model = bs.Model(DrivenInertia(J)).prescribe("source.tau", Constant(tau))
    res = bs.build(model, 2.0, output_step=output_step, rtol=1e-10).run()
    t = res.time
    assert t[-1] == pytest.approx(2.0)
    np.testing.assert_allclose(res["inertia.w"], tau * t / J, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res["inertia.phi"], tau * t**2 / (2 * J), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res["speed.w"], tau * t / J, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res["angle.phi"], tau * t**2 / (2 * J), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res["source.P"], tau**2 * t / J, rtol=1e-9, atol=1e-9)
    # The work of the torque is the kinetic energy.
    assert res["inertia.E_kinetic"][-1] == pytest.approx((tau * 2.0) ** 2 / (2 * J), rel=1e-9)


class SpinDown(Component):
    """An inertia spinning at w0, braked by a damper to ground."""

    def __init__(self, J: float, d: float, w0: float):
        super().__init__("spin_down")
        self.ground = self.add(Fixed("ground"))
        self.damper = self.add(Damper("damper", d))
        self.inertia = self.add(Inertia("inertia", J, w_start=w0, fixed=True))
        self.connect(self.ground.flange, self.damper.flange_a)
        self.connect(self.damper.flange_b, self.inertia.flange_a)


def test_inertia_damper_spin_down():
    J, d, w0 = 0.05, 0.1, 100.0
    res = bs.build(bs.Model(SpinDown(J, d, w0)), 1.0, output_step=1e-2, rtol=1e-10).run()
    t = res.time
    decay = np.exp(-d * t / J)
    np.testing.assert_allclose(res["inertia.w"], w0 * decay, rtol=1e-7)
    np.testing.assert_allclose(res["inertia.phi"], w0 * J / d * (1 - decay), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(res["damper.tau"], d * w0 * decay, rtol=1e-7)
    # All the kinetic energy lost went into the damper.
    lost = res["inertia.E_kinetic"][0] - res["inertia.E_kinetic"][-1]
    assert lost == pytest.approx(0.5 * J * w0**2 * (1 - decay[-1] ** 2), rel=1e-7)
    # (the integral is a trapezoidal rule on the output grid: 1e-3 is its accuracy here)
    assert lost == pytest.approx(res.integral("damper.P_loss"), rel=1e-3)
    # The damper's reaction turns the ground in +phi, against the braking.
    np.testing.assert_allclose(res["ground.flange.tau"], d * w0 * decay, rtol=1e-7)


class TorsionPendulum(Component):
    def __init__(self, J: float, c: float, phi0: float):
        super().__init__("pendulum")
        self.ground = self.add(Fixed("ground"))
        self.spring = self.add(Spring("spring", c))
        self.inertia = self.add(Inertia("inertia", J, phi_start=phi0, fixed=True))
        self.connect(self.ground.flange, self.spring.flange_a)
        self.connect(self.spring.flange_b, self.inertia.flange_a)


def test_torsion_spring_oscillation():
    J, c, phi0 = 0.01, 4.0, 0.3
    res = bs.build(bs.Model(TorsionPendulum(J, c, phi0)), 1.0, output_step=1e-3, rtol=1e-10).run()
    w_n = math.sqrt(c / J)
    t = res.time
    np.testing.assert_allclose(res["inertia.phi"], phi0 * np.cos(w_n * t), atol=1e-7 * phi0)
    np.testing.assert_allclose(res["spring.tau"], c * phi0 * np.cos(w_n * t), atol=1e-6 * c * phi0)
    e_total = res["inertia.E_kinetic"] + res["spring.E_potential"]
    np.testing.assert_allclose(e_total, 0.5 * c * phi0**2, rtol=1e-6)


class GearedDrive(Component):
    """Torque source -- inertia J_a -- gear (ratio) -- inertia J_b."""

    def __init__(self, J_a: float, J_b: float, ratio: float):
        super().__init__("geared")
        self.source = self.add(TorqueSource("source"))
        self.motor = self.add(Inertia("motor", J_a))
        self.gear = self.add(IdealGear("gear", ratio))
        self.load = self.add(Inertia("load", J_b, fixed=True))
        self.connect(self.source.flange, self.motor.flange_a)
        self.connect(self.motor.flange_b, self.gear.flange_a)
        self.connect(self.gear.flange_b, self.load.flange_a)


def test_ideal_gear_speed_and_torque_ratio():
    J_a, J_b, ratio, tau = 1e-3, 0.5, 10.0, 2.0
    model = bs.Model(GearedDrive(J_a, J_b, ratio)).prescribe("source.tau", Constant(tau))
    res = bs.build(model, 1.0, output_step=1e-2, rtol=1e-10).run()
    t = res.time
    # Reflected to the load side: (J_a*ratio^2 + J_b)*a_b = ratio*tau.
    a_b = ratio * tau / (J_a * ratio**2 + J_b)
    np.testing.assert_allclose(res["load.w"], a_b * t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res["motor.w"], ratio * a_b * t, rtol=1e-9, atol=1e-12)
    tau_a, tau_b = res["gear.flange_a.tau"], res["gear.flange_b.tau"]
    np.testing.assert_allclose(tau_a, tau - J_a * ratio * a_b, rtol=1e-9)
    np.testing.assert_allclose(tau_b, -ratio * tau_a, rtol=1e-12)
    # The load feels -flange_b.tau = J_b*a_b.
    np.testing.assert_allclose(-tau_b, J_b * a_b, rtol=1e-9)
    power = tau_a * res["motor.w"] + tau_b * res["load.w"]
    np.testing.assert_allclose(power, 0.0, atol=1e-9 * np.max(np.abs(tau_a * res["motor.w"])))


class ScrewDrive(Component):
    """Torque source -- rotor inertia J -- ideal screw -- slide mass m."""

    def __init__(self, J: float, lead: float, m: float):
        super().__init__("screw_drive")
        self.source = self.add(TorqueSource("source"))
        self.rotor = self.add(Inertia("rotor", J))
        self.screw = self.add(IdealScrew("screw", lead))
        self.slide = self.add(Mass("slide", m, fixed=True))
        self.connect(self.source.flange, self.rotor.flange_a)
        self.connect(self.rotor.flange_b, self.screw.flange_r)
        self.connect(self.screw.flange_t, self.slide.flange_a)


@pytest.mark.parametrize("output_step", [1e-2, 0.25])
def test_ideal_screw_drives_a_mass(output_step):
    J, lead, m, tau = 2e-4, 0.01, 50.0, 0.5
    model = bs.Model(ScrewDrive(J, lead, m)).prescribe("source.tau", Constant(tau))
    res = bs.build(model, 1.0, output_step=output_step, rtol=1e-10).run()
    t = res.time
    r = 2 * math.pi / lead
    a = tau * r / (m + J * r**2)
    np.testing.assert_allclose(res["slide.v"], a * t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res["slide.s"], a * t**2 / 2, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res["rotor.w"], r * a * t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res["rotor.phi"], r * res["slide.s"], rtol=1e-9, atol=1e-12)
    # Power in at the rotational flange equals power out at the translational one.
    p_r = res["screw.flange_r.tau"] * res["rotor.w"]
    p_t = res["screw.flange_t.f"] * res["slide.v"]
    np.testing.assert_allclose(p_r + p_t, 0.0, atol=1e-9 * np.max(np.abs(p_r)))
    np.testing.assert_allclose(-res["screw.flange_t.f"], m * a, rtol=1e-9)


def impulse_response_2(a: float, t: np.ndarray) -> np.ndarray:
    """Impulse response of the critically damped 2nd-order low pass a^2/(s + a)^2."""
    return a**2 * t * np.exp(-a * t) * (t >= 0)


class BackwardDrive(Component):
    """Torque source on an inertia braked by a damper; the angle is measured."""

    def __init__(self, J: float, d: float):
        super().__init__("backward")
        self.source = self.add(TorqueSource("source"))
        self.inertia = self.add(Inertia("inertia", J))
        self.ground = self.add(Fixed("ground"))
        self.damper = self.add(Damper("damper", d))
        self.angle = self.add(AngleSensor("angle"))
        self.connect(self.source.flange, self.inertia.flange_a)
        self.connect(self.inertia.flange_b, self.damper.flange_b)
        self.connect(self.ground.flange, self.damper.flange_a)
        self.connect(self.inertia.flange_b, self.angle.flange)


@pytest.mark.parametrize("output_step", [1e-3, 0.1])
def test_backward_run_gives_the_torque_the_motion_needs(output_step):
    J, d, f_cut = 0.02, 0.05, 5.0
    times, angles = [0.0, 0.1, 0.6, 0.8, 1.2], [0.0, 0.0, 2.0, 2.0, 0.5]
    reference = Filter(PiecewiseLinear(times, angles), order=2, f_cut=f_cut)
    model = bs.Model(BackwardDrive(J, d)).prescribe("angle.phi", reference)
    res = bs.build(model, 1.5, output_step=output_step, rtol=1e-10, atol=1e-10).run()
    t = res.time
    # Critically damped, normalized so |H| = 1/sqrt(2) at f_cut: both poles at -a.
    a = 2 * math.pi * f_cut / math.sqrt(math.sqrt(2.0) - 1.0)
    slopes = np.diff(angles) / np.diff(times)
    kinks = np.diff(np.concatenate([[0.0], slopes, [0.0]]))
    # The reference's velocity and acceleration: the filtered ramps and kinks.
    accel = sum(k * impulse_response_2(a, t - tk) for k, tk in zip(kinks, times, strict=True))
    step_2 = lambda s: (1 - (1 + a * s) * np.exp(-a * s)) * (s >= 0)  # noqa: E731
    speed = sum(k * step_2(t - tk) for k, tk in zip(kinks, times, strict=True))
    # The filter's states are integrated: near zero the error is relative to the peak.
    w_peak = np.max(np.abs(speed))
    np.testing.assert_allclose(res["inertia.w"], speed, rtol=1e-6, atol=1e-7 * w_peak)
    expected = J * accel + d * speed
    tau_peak = np.max(np.abs(expected))
    np.testing.assert_allclose(res["source.tau"], expected, rtol=1e-6, atol=1e-7 * tau_peak)
    p_peak = np.max(np.abs(expected * speed))
    np.testing.assert_allclose(res["source.P"], expected * speed, rtol=1e-6, atol=1e-7 * p_peak)


def test_flange_variables_and_units():
    f = Flange("f")
    assert f.phi.kind == "potential" and f.phi.unit == "rad"
    assert f.tau.kind == "flow" and f.tau.unit == "N.m"
    assert Inertia("i", 0.1).J.unit == "kg.m^2"


def test_parameters_outside_their_domain_are_refused():
    with pytest.raises(bs.ModelError, match=r"'J'.*must be > 0"):
        Inertia("i", -1.0)
    with pytest.raises(bs.ModelError, match=r"'lead'.*must be > 0"):
        IdealScrew("s", 0.0)


def assert_ramp_after_start(t: np.ndarray, y: np.ndarray, slope: float, offset: float) -> None:
    """``y`` is ``slope*t`` within ``offset`` (the smooth power-flow switch at the start,
    when no power flows yet) and grows exactly at ``slope`` once moving (t > 0.05 s)."""
    np.testing.assert_allclose(y, slope * t, atol=offset)
    moving = t > 0.05
    rise = (y[moving][1:] - y[moving][0]) / (t[moving][1:] - t[moving][0])
    np.testing.assert_allclose(rise, slope, rtol=1e-8)


class LossyGearedDrive(Component):
    """Torque source -- inertia J_a -- gear with efficiency -- inertia J_b."""

    def __init__(self, J_a: float, J_b: float, ratio: float, eta: float):
        super().__init__("lossy_geared")
        self.source = self.add(TorqueSource("source"))
        self.motor = self.add(Inertia("motor", J_a))
        self.gear = self.add(GearWithEfficiency("gear", ratio, eta, gamma=1e3))
        self.load = self.add(Inertia("load", J_b, fixed=True))
        self.connect(self.source.flange, self.motor.flange_a)
        self.connect(self.motor.flange_b, self.gear.flange_a)
        self.connect(self.gear.flange_b, self.load.flange_a)


def test_gear_with_efficiency_motoring():
    J_a, J_b, ratio, eta, tau = 1e-3, 0.5, 10.0, 0.9, 2.0
    model = bs.Model(LossyGearedDrive(J_a, J_b, ratio, eta)).prescribe("source.tau", Constant(tau))
    res = bs.build(model, 1.0, output_step=1e-2, rtol=1e-10, atol=1e-10).run()
    t = res.time
    # Reflected to the load side: (J_b + eta*J_a*ratio^2)*a_b = eta*ratio*tau. The
    # power flows out of the motor from t = 0+, but the smooth switch passes more torque
    # while gamma*P_a < ~3 (a few microseconds here): the speed keeps an offset ~1e-5.
    a_b = eta * ratio * tau / (J_b + eta * J_a * ratio**2)
    moving = t > 0.05
    w_b = res["load.w"]
    assert_ramp_after_start(t, w_b, a_b, offset=1e-5)
    np.testing.assert_allclose(res["motor.w"], ratio * w_b, rtol=1e-12)
    tau_a, tau_b = res["gear.flange_a.tau"], res["gear.flange_b.tau"]
    np.testing.assert_allclose(tau_a[moving], tau - J_a * ratio * a_b, rtol=1e-8)
    np.testing.assert_allclose(-tau_b[moving], eta * ratio * tau_a[moving], rtol=1e-9)
    p_in = tau_a * res["motor.w"]
    p_out = -tau_b * res["load.w"]
    np.testing.assert_allclose(p_in[moving], p_out[moving] / eta, rtol=1e-9)
    np.testing.assert_allclose(res["gear.P_loss"][moving], (1 - eta) * p_in[moving], rtol=1e-9)


class BackDrivenGear(Component):
    """A spinning load inertia J_b back-drives a gear braked by a damper on its input."""

    def __init__(self, J_b: float, ratio: float, eta: float, d: float, w0: float):
        super().__init__("back_driven")
        self.ground = self.add(Fixed("ground"))
        self.brake = self.add(Damper("brake", d))
        self.gear = self.add(GearWithEfficiency("gear", ratio, eta, gamma=1e3))
        self.load = self.add(Inertia("load", J_b, w_start=w0, fixed=True))
        self.connect(self.ground.flange, self.brake.flange_a)
        self.connect(self.brake.flange_b, self.gear.flange_a)
        self.connect(self.gear.flange_b, self.load.flange_a)


def test_gear_with_efficiency_back_driven():
    J_b, ratio, eta, d, w0 = 0.5, 5.0, 0.8, 0.01, 20.0
    res = bs.build(
        bs.Model(BackDrivenGear(J_b, ratio, eta, d, w0)), 1.0, output_step=1e-2, rtol=1e-10
    ).run()
    t = res.time
    # The load sees the brake reflected through the gear, divided by eta:
    # J_b*der(w_b) = -ratio^2*d*w_b/eta.
    w_b = w0 * np.exp(-(ratio**2) * d * t / (eta * J_b))
    np.testing.assert_allclose(res["load.w"], w_b, rtol=1e-6)
    tau_a, tau_b = res["gear.flange_a.tau"], res["gear.flange_b.tau"]
    w_a = ratio * res["load.w"]
    p_in = tau_b * res["load.w"]  # power entering the gear at flange_b
    p_out = -tau_a * w_a  # power leaving it at flange_a, into the brake
    assert np.all(p_in > 0)
    np.testing.assert_allclose(p_out, eta * p_in, rtol=1e-9)
    np.testing.assert_allclose(res["brake.P_loss"], p_out, rtol=1e-6)
    np.testing.assert_allclose(res["gear.P_loss"], (1 - eta) * p_in, rtol=1e-6)


class LossyScrewLift(Component):
    """Torque source -- rotor J -- screw with efficiency -- slide m lifted against m*g."""

    def __init__(self, J: float, lead: float, eta: float, m: float):
        super().__init__("lossy_lift")
        self.source = self.add(TorqueSource("source"))
        self.rotor = self.add(Inertia("rotor", J))
        self.screw = self.add(ScrewWithEfficiency("screw", lead, eta, gamma=1e3))
        self.slide = self.add(Mass("slide", m, fixed=True))
        self.weight = self.add(LoadForce("weight"))
        self.connect(self.source.flange, self.rotor.flange_a)
        self.connect(self.rotor.flange_b, self.screw.flange_r)
        self.connect(self.screw.flange_t, self.slide.flange_a)
        self.connect(self.slide.flange_b, self.weight.flange)


def test_screw_with_efficiency_lifts_a_mass():
    J, lead, eta, m, g, tau = 2e-4, 0.01, 0.85, 50.0, 9.81, 1.0
    model = (
        bs.Model(LossyScrewLift(J, lead, eta, m))
        .prescribe("source.tau", Constant(tau))
        .prescribe("weight.f", Constant(m * g))
    )
    res = bs.build(model, 1.0, output_step=1e-2, rtol=1e-10, atol=1e-10).run()
    t = res.time
    r = 2 * math.pi / lead
    # m*a = eta*r*(tau - J*r*a) - m*g
    a = (eta * r * tau - m * g) / (m + eta * J * r**2)
    assert a > 0
    assert_ramp_after_start(t, res["slide.v"], a, offset=1e-5)
    tau_r = res["screw.flange_r.tau"]
    moving = t > 0.05
    np.testing.assert_allclose(tau_r[moving], tau - J * r * a, rtol=1e-8)
    f_nut = -res["screw.flange_t.f"]
    np.testing.assert_allclose(f_nut[moving], eta * 2 * math.pi * tau_r[moving] / lead, rtol=1e-9)
    np.testing.assert_allclose(f_nut[moving], m * (a + g), rtol=1e-6)


class BearingAtSpeed(Component):
    """A speed source turning a shaft in a bearing with Stribeck friction."""

    def __init__(self, sigma: float, tau_c0: float, tau_s0: float, w_s: float, gamma: float):
        super().__init__("bearing_at_speed")
        self.drive = self.add(SpeedSource("drive"))
        self.bearing = self.add(BearingFriction("bearing", sigma, tau_c0, tau_s0, w_s, gamma))
        self.connect(self.drive.flange, self.bearing.flange)


@pytest.mark.parametrize("w", [0.05, 2.0, -3.0])
def test_bearing_friction_at_a_constant_speed(w):
    sigma, tau_c0, tau_s0, w_s, gamma = 0.002, 0.1, 0.05, 0.5, 800.0
    model = bs.Model(BearingAtSpeed(sigma, tau_c0, tau_s0, w_s, gamma))
    model = model.prescribe("drive.w", Constant(w))
    res = bs.build(model, 0.5, output_step=0.1, rtol=1e-10).run()
    S = 2 / math.pi * math.atan(gamma * w)
    expected = sigma * w + S * (tau_c0 + tau_s0 * math.exp(-w * S / w_s))
    np.testing.assert_allclose(res["bearing.tau_f"], expected, rtol=1e-12)
    np.testing.assert_allclose(res["drive.tau"], expected, rtol=1e-12)
    np.testing.assert_allclose(res["drive.P"], expected * w, rtol=1e-12)
    np.testing.assert_allclose(res["drive.phi"], w * res.time, rtol=1e-9, atol=1e-12)


def test_efficiency_outside_its_domain_is_refused():
    with pytest.raises(bs.ModelError, match=r"'eta'"):
        GearWithEfficiency("g", 2.0, 1.5)
    with pytest.raises(bs.ModelError, match=r"'eta'"):
        ScrewWithEfficiency("s", 0.01, 0.0)
    with pytest.raises(bs.ModelError, match=r"'w_s'.*must be > 0"):
        BearingFriction("b", 0.0, 0.1, 0.0, 0.0, 1.0)
