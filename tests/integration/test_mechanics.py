"""Translational mechanics library against closed-form solutions."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import backsim as bs
from backsim.library.mechanics import (
    Damper,
    Fixed,
    Flange,
    ForceSource,
    LoadForce,
    Mass,
    PositionSensor,
    Spring,
    StribeckFriction,
    VelocitySensor,
)
from backsim.library.signals import Constant, Expression, Step
from backsim.model import Component, Parameter


class MassSpringDamper(Component):
    """Fixed -- spring || damper -- mass, released from s0 at rest."""

    def __init__(self, m: float, c: float, d: float, s0: float):
        super().__init__("msd")
        self.ground = self.add(Fixed("ground"))
        self.spring = self.add(Spring("spring", c))
        self.damper = self.add(Damper("damper", d))
        self.mass = self.add(Mass("mass", m, s_start=s0, fixed=True))
        self.pos = self.add(PositionSensor("pos"))
        self.vel = self.add(VelocitySensor("vel"))
        self.connect(self.ground.flange, self.spring.flange_a)
        self.connect(self.ground.flange, self.damper.flange_a)
        self.connect(self.spring.flange_b, self.mass.flange_a)
        self.connect(self.damper.flange_b, self.mass.flange_a)
        self.connect(self.mass.flange_b, self.pos.flange)
        self.connect(self.mass.flange_b, self.vel.flange)


def test_mass_spring_damper_free_vibration_matches_closed_form():
    m, c, d, s0 = 2.0, 800.0, 8.0, 0.01
    sim = bs.build(bs.Model(MassSpringDamper(m, c, d, s0)), 1.0, output_step=1e-3, rtol=1e-10)
    res = sim.run()
    t = res.time
    w0 = math.sqrt(c / m)
    zeta = d / (2 * math.sqrt(c * m))
    wd = w0 * math.sqrt(1 - zeta**2)
    s = np.exp(-zeta * w0 * t) * s0 * (np.cos(wd * t) + zeta * w0 / wd * np.sin(wd * t))
    v = -np.exp(-zeta * w0 * t) * s0 * w0**2 / wd * np.sin(wd * t)
    np.testing.assert_allclose(res["mass.s"], s, atol=1e-8)
    np.testing.assert_allclose(res["pos.s"], s, atol=1e-6)
    np.testing.assert_allclose(res["vel.v"], v, atol=1e-5)
    np.testing.assert_allclose(res["spring.f"], c * s, atol=1e-3)
    np.testing.assert_allclose(res["damper.f"], d * v, atol=1e-4)
    # Energy: kinetic + potential decays by the dissipated power.
    e_total = res["mass.E_kinetic"] + res["spring.E_potential"]
    assert e_total[0] == pytest.approx(0.5 * c * s0**2, rel=1e-9)
    dissipated = res.integral("damper.P_loss")
    assert e_total[0] - e_total[-1] == pytest.approx(dissipated, rel=1e-4)
    # The stretched spring and the damper pull the ground in +x with c*s + d*v.
    np.testing.assert_allclose(res["ground.flange.f"], c * s + d * v, atol=1e-3)


class PushedMass(Component):
    def __init__(self, m: float):
        super().__init__("pushed")
        self.source = self.add(ForceSource("source"))
        self.mass = self.add(Mass("mass", m, fixed=True))
        self.connect(self.source.flange, self.mass.flange_a)


def test_free_mass_under_a_force_step():
    m, F, t1 = 5.0, 20.0, 0.2
    model = bs.Model(PushedMass(m)).prescribe("source.f", Step(F, start_time=t1))
    res = bs.build(model, 1.0, output_step=1e-2, rtol=1e-10).run()
    t = res.time
    tau = np.clip(t - t1, 0.0, None)
    np.testing.assert_allclose(res["mass.s"], F * tau**2 / (2 * m), atol=1e-9)
    np.testing.assert_allclose(res["mass.v"], F * tau / m, atol=1e-9)
    # Work of the force = kinetic energy.
    np.testing.assert_allclose(res["source.P"], F * res["mass.v"] * (t >= t1), atol=1e-8)
    assert res["mass.E_kinetic"][-1] == pytest.approx((F * (1 - t1)) ** 2 / (2 * m), rel=1e-9)


def test_mass_parameter_changes_without_rebuild():
    model = bs.Model(PushedMass(1.0)).prescribe("source.f", Constant(3.0))
    sim = bs.build(model, 1.0, output_step=0.1, rtol=1e-10)
    assert set(sim.parameters()) == {"mass.m"}
    res = sim.run(parameters={"mass.m": 6.0})
    np.testing.assert_allclose(res["mass.s"], 3.0 * res.time**2 / 12.0, atol=1e-10)


class FrictionRig(Component):
    """A force source moving a friction element along a prescribed path."""

    def __init__(self):
        super().__init__("rig")
        self.friction = self.add(
            StribeckFriction(
                "friction", sigma=1000.0, F_c0=100.0, F_s0=100.0, c_s=0.01, gamma=800.0
            )
        )
        self.drive = self.add(ForceSource("drive"))
        self.connect(self.drive.flange, self.friction.flange)


def stribeck(v: np.ndarray, sigma=1000.0, F_c0=100.0, F_s0=100.0, c_s=0.01, gamma=800.0):
    """Paper eqs. 22-24, written independently with numpy."""
    S = 2 / np.pi * np.arctan(gamma * v)
    return sigma * v + S * (F_c0 + F_s0 * np.exp(-v * S / c_s))


def test_stribeck_friction_with_prescribed_motion():
    amp, f = 0.01, 2.0
    path = Expression(lambda t: amp * ca.sin(2 * ca.pi * f * t), "sine path")
    model = bs.Model(FrictionRig()).prescribe("friction.flange.s", path)
    res = bs.build(model, 1.0, output_step=1e-3, rtol=1e-10).run()
    v = amp * 2 * np.pi * f * np.cos(2 * np.pi * f * res.time)
    np.testing.assert_allclose(res["friction.v"], v, atol=1e-12)
    np.testing.assert_allclose(res["friction.F_f"], stribeck(v), rtol=1e-9, atol=1e-9)
    # The drive delivers exactly the friction force (no mass in between).
    np.testing.assert_allclose(res["drive.f"], stribeck(v), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res["friction.P_loss"], stribeck(v) * v, rtol=1e-9, atol=1e-9)
    assert np.all(res["friction.P_loss"] >= -1e-12)


class LoadedMass(Component):
    """Force source pushing a mass against a load force."""

    def __init__(self):
        super().__init__("loaded")
        self.source = self.add(ForceSource("source"))
        self.mass = self.add(Mass("mass", 2.0, fixed=True))
        self.load = self.add(LoadForce("load"))
        self.connect(self.source.flange, self.mass.flange_a)
        self.connect(self.mass.flange_b, self.load.flange)


def test_load_force_acts_against_motion_and_its_power():
    model = (
        bs.Model(LoadedMass())
        .prescribe("source.f", Constant(30.0))
        .prescribe("load.f", Constant(10.0))
    )
    res = bs.build(model, 1.0, output_step=0.1, rtol=1e-10).run()
    a = (30.0 - 10.0) / 2.0
    np.testing.assert_allclose(res["mass.v"], a * res.time, atol=1e-10)
    np.testing.assert_allclose(res["load.P_load"], 10.0 * a * res.time, atol=1e-8)
    np.testing.assert_allclose(res["load.flange.f"], 10.0, atol=1e-12)


class SpringUnderForce(Component):
    def __init__(self):
        super().__init__("static")
        self.ground = self.add(Fixed("ground", s0=0.1))
        self.spring = self.add(Spring("spring", 1e4, s_rel0=0.05))
        self.mass = self.add(Mass("mass", 1.0, s_start=0.15))
        self.source = self.add(ForceSource("source"))
        self.connect(self.ground.flange, self.spring.flange_a)
        self.connect(self.spring.flange_b, self.mass.flange_a)
        self.connect(self.source.flange, self.mass.flange_b)


def test_spring_steady_deflection():
    model = bs.Model(SpringUnderForce()).prescribe("source.f", Constant(200.0))
    res = bs.build(model, 0.1, output_step=0.05, init="steady").run()
    # Steady state: c*(s - s0 - s_rel0) = F.
    np.testing.assert_allclose(res["mass.s"], 0.1 + 0.05 + 200.0 / 1e4, rtol=1e-10)
    np.testing.assert_allclose(res["spring.f"], 200.0, rtol=1e-9)


class SharedMass(Component):
    """A parent's parameter passed down is used, not copied."""

    def __init__(self):
        super().__init__("shared")
        self.m = self.parameter("m", 4.0, unit="kg")
        self.source = self.add(ForceSource("source"))
        self.mass = self.add(Mass("mass", self.m, fixed=True))
        self.connect(self.source.flange, self.mass.flange_a)


def test_shared_parameter_is_the_parents():
    drive = SharedMass()
    assert isinstance(drive.mass.m, Parameter) and drive.mass.m is drive.m
    sim = bs.build(bs.Model(drive).prescribe("source.f", Constant(8.0)), 1.0, output_step=0.5)
    assert set(sim.parameters()) == {"m"}
    res = sim.run(parameters={"m": 2.0})
    assert res["mass.v"][-1] == pytest.approx(4.0, rel=1e-9)


def test_flange_variables():
    f = Flange("f")
    assert f.s.kind == "potential" and f.s.unit == "m"
    assert f.f.kind == "flow" and f.f.unit == "N"
