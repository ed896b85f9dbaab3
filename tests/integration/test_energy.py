"""Energy meters against analytic integrals."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import backsim as bs
from backsim.library.energy import EnergyMeter, HydraulicPowerMeter, MechanicalPowerMeter
from backsim.library.hydraulics import DifferentialCylinder, PressureSource, Tank
from backsim.library.mechanics import ForceSource, Mass
from backsim.library.signals import Constant, Expression
from backsim.model import Component


def test_energy_meter_integrates_a_prescribed_power():
    w = 2 * math.pi * 3.0
    power = Expression(lambda t: 500.0 + 200.0 * ca.sin(w * t), "a power")
    model = bs.Model(EnergyMeter("meter")).prescribe("P", power)
    res = bs.build(model, 1.0, output_step=1e-2, rtol=1e-10, atol=1e-12).run()
    t = res.time
    exact = 500.0 * t + 200.0 / w * (1 - np.cos(w * t))
    np.testing.assert_allclose(res["E"], exact, rtol=1e-8, atol=1e-8)
    assert res["E"][0] == 0.0


class HydraulicRig(Component):
    """Supply -> power meter -> cylinder A; B -> tank; the rod is moved along a path."""

    def __init__(self):
        super().__init__("rig")
        self.cyl = self.add(DifferentialCylinder("cyl", 7.6e-4, 0.5, 0.8, 1e-4, 1e-4, 1.7e9, 0.0))
        self.supply = self.add(PressureSource("supply", 200e5))
        self.tank = self.add(Tank("tank", 2e5))
        self.hyd = self.add(HydraulicPowerMeter("hyd"))
        self.mech = self.add(MechanicalPowerMeter("mech"))
        self.drive = self.add(ForceSource("drive"))
        self.connect(self.supply.port, self.hyd.a)
        self.connect(self.hyd.b, self.cyl.A)
        self.connect(self.cyl.B, self.tank.port)
        self.connect(self.cyl.flange, self.mech.a)
        self.connect(self.mech.b, self.drive.flange)


def test_hydraulic_and_mechanical_meters_on_a_moving_cylinder():
    x0, dx = 0.2, 0.1
    path = Expression(lambda t: x0 + dx * ca.sin(ca.pi * t), "out and back")
    model = bs.Model(HydraulicRig()).prescribe("cyl.x_p", path)
    res = bs.build(model, 1.5, output_step=1e-2, rtol=1e-10, atol=1e-12).run()
    t = res.time
    x = x0 + dx * np.sin(np.pi * t)
    v = dx * np.pi * np.cos(np.pi * t)
    A_p, alpha, p_S, p_T = 7.6e-4, 0.5, 200e5, 2e5
    # Chamber A at supply pressure: the supply fills the swept volume A_p*v.
    np.testing.assert_allclose(res["hyd.Q"], A_p * v, rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(res["hyd.P"], p_S * A_p * v, rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(res["hyd.E"], p_S * A_p * (x - x0), rtol=1e-8, atol=1e-5)
    # The rod delivers the hydraulic force (p_S - alpha*p_T)*A_p times v to the drive.
    F = (p_S - alpha * p_T) * A_p
    np.testing.assert_allclose(res["mech.f"], F, rtol=1e-12)
    np.testing.assert_allclose(res["mech.v"], v, atol=1e-12)
    np.testing.assert_allclose(res["mech.E"], F * (x - x0), rtol=1e-8, atol=1e-5)
    # Energy balance: hydraulic in = mechanical out + returned to the tank (no losses).
    tank_E = alpha * A_p * p_T * (x - x0)
    np.testing.assert_allclose(res["hyd.E"], res["mech.E"] + tank_E, rtol=1e-8, atol=1e-5)


class Accelerated(Component):
    """A constant force accelerating a mass through a power meter."""

    def __init__(self):
        super().__init__("acc")
        self.source = self.add(ForceSource("source"))
        self.meter = self.add(MechanicalPowerMeter("meter"))
        self.mass = self.add(Mass("mass", 3.0, fixed=True))
        self.connect(self.source.flange, self.meter.a)
        self.connect(self.meter.b, self.mass.flange_a)


def test_mechanical_meter_work_equals_kinetic_energy():
    F, m = 12.0, 3.0
    res = bs.build(
        bs.Model(Accelerated()).prescribe("source.f", Constant(F)),
        2.0,
        output_step=0.1,
        rtol=1e-10,
        atol=1e-12,
    ).run()
    t = res.time
    exact = (F * t) ** 2 / (2 * m)
    np.testing.assert_allclose(res["meter.E"], exact, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(res["mass.E_kinetic"], exact, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(res["meter.P"], F**2 * t / m, rtol=1e-8, atol=1e-9)


def test_energy_meter_is_a_fixed_state():
    meter = EnergyMeter("meter", nominal=10.0)
    assert meter.E.fixed and meter.E.start == 0.0 and meter.E.nominal == 10.0
    assert meter.P.causality == "input" and meter.E.causality == "output"
    assert meter.E.unit == "J" and meter.P.unit == "W"


@pytest.mark.parametrize("cls", [HydraulicPowerMeter, MechanicalPowerMeter])
def test_in_line_meters_start_at_zero(cls):
    meter = cls("m")
    assert meter.E.fixed and meter.E.start == 0.0
