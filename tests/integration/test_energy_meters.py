"""The in-line meters of every domain book the net, drawn and regenerated energy: hand
integrals of motions that speed up, brake and reverse."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import backsim as bs
from backsim.library.energy import (
    EnergyFlows,
    EnergyMeter,
    HydraulicPowerMeter,
    MechanicalPowerMeter,
    RotationalPowerMeter,
)
from backsim.library.hydraulics import DifferentialCylinder, PressureSource, Tank
from backsim.library.mechanics import ForceSource, Mass
from backsim.library.rotational import Damper, Fixed, Inertia, SpeedSource
from backsim.library.signals import Expression, Sine
from backsim.model import Component

OMEGA = 2 * math.pi * 2.0
#: Three quarter periods of a sine speed: 0 -> V (drawn), V -> 0 (regenerated), 0 -> -V (drawn).
T = 3 * math.pi / (2 * OMEGA)
RUN = dict(output_step=T / 60, rtol=1e-11, atol=1e-12)


def assert_books(res: bs.Result, meter: str, net: str, kinetic_peak: float) -> None:
    """Over the three quarter periods: drawn = twice the peak kinetic energy, regenerated
    = once; the net energy ``net`` = drawn - regenerated throughout."""
    assert res[f"{meter}.drawn.E"][-1] == pytest.approx(2 * kinetic_peak, rel=1e-8)
    assert res[f"{meter}.regen.E"][-1] == pytest.approx(kinetic_peak, rel=1e-8)
    split = res[f"{meter}.drawn.E"] - res[f"{meter}.regen.E"]
    np.testing.assert_allclose(split, res[net], rtol=1e-9, atol=1e-9 * kinetic_peak)
    P = res[f"{meter}.P"]
    atol = 1e-11 * np.max(np.abs(P))
    np.testing.assert_allclose(res[f"{meter}.P_drawn"] - res[f"{meter}.P_regen"], P, atol=atol)
    # (>= 0 up to where the events are located: a mode holds to the located crossing)
    assert res[f"{meter}.P_drawn"].min() > -atol and res[f"{meter}.P_regen"].min() > -atol


class SpunInertia(Component):
    """Speed source -- rotational meter -- inertia, with an optional damper to ground."""

    def __init__(self, J: float, d: float | None = None):
        super().__init__("spun")
        self.drive = self.add(SpeedSource("drive"))
        self.meter = self.add(RotationalPowerMeter("meter", nominal=1.0))
        self.inertia = self.add(Inertia("inertia", J))
        self.connect(self.drive.flange, self.meter.flange_a)
        self.connect(self.meter.flange_b, self.inertia.flange_a)
        if d is not None:
            self.ground = self.add(Fixed("ground"))
            self.damper = self.add(Damper("damper", d))
            self.meter_damper = self.add(EnergyMeter("meter_damper", nominal=1.0))
            self.connect(self.inertia.flange_b, self.damper.flange_b)
            self.connect(self.ground.flange, self.damper.flange_a)
            self.equations(self.meter_damper.P == self.damper.P_loss)
            self.energy_flows = EnergyFlows(
                energy_in="meter.net.E",
                losses={"damping": "meter_damper.E", "kinetic": "inertia.E_kinetic"},
            )


W = 50.0  # speed amplitude [rad/s]


def test_rotational_meter_books_drawn_regenerated_and_net_energy():
    J = 0.02
    model = bs.Model(SpunInertia(J)).prescribe("drive.w", Sine(W, OMEGA / (2 * math.pi)))
    res = bs.build(model, T, **RUN).run()
    t = res.time
    w = W * np.sin(OMEGA * t)
    tau = J * W * OMEGA * np.cos(OMEGA * t)  # all of it accelerates the inertia
    np.testing.assert_allclose(res["meter.w"], w, rtol=1e-9, atol=1e-9 * W)
    np.testing.assert_allclose(res["meter.tau"], tau, rtol=1e-8, atol=1e-9 * J * W * OMEGA)
    np.testing.assert_allclose(res["meter.P"], tau * w, rtol=1e-8, atol=1e-8 * J * W**2 * OMEGA)
    # net = change of the kinetic energy, J w^2/2.
    peak = 0.5 * J * W**2
    np.testing.assert_allclose(res["meter.net.E"], 0.5 * J * w**2, rtol=1e-8, atol=1e-9 * peak)
    assert_books(res, "meter", "meter.net.E", peak)


def test_rotational_losses_and_regeneration_close_the_summary():
    # A damper d on the spun inertia: the energy passed to it is the damping loss (integral
    # of d w^2) plus the kinetic energy; the summary books both and nothing is left over.
    J, d = 0.02, 0.004
    model = bs.Model(SpunInertia(J, d)).prescribe("drive.w", Sine(W, OMEGA / (2 * math.pi)))
    res = bs.build(model, T, **RUN).run()
    damping = d * W**2 * (T / 2 - math.sin(2 * OMEGA * T) / (4 * OMEGA))
    assert res["meter_damper.E"][-1] == pytest.approx(damping, rel=1e-8)
    summary = res.summary()
    kinetic = 0.5 * J * (W * math.sin(OMEGA * T)) ** 2
    assert summary.total.energy_in == pytest.approx(damping + kinetic, rel=1e-8)
    assert summary.total.losses["damping"] == pytest.approx(damping, rel=1e-8)
    assert abs(summary.total.unaccounted) < 1e-8 * summary.total.energy_in
    # Part of the kinetic energy came back through the meter while the inertia braked.
    assert 0 < res["meter.regen.E"][-1] < 0.5 * J * W**2


class PushedMass(Component):
    """Force source -- translational meter -- mass; the mass's position is prescribed."""

    def __init__(self, m: float):
        super().__init__("pushed")
        self.drive = self.add(ForceSource("drive"))
        self.meter = self.add(MechanicalPowerMeter("meter", nominal=1.0))
        self.mass = self.add(Mass("mass", m))
        self.connect(self.drive.flange, self.meter.a)
        self.connect(self.meter.b, self.mass.flange_a)


def test_translational_meter_books_drawn_and_regenerated_energy():
    m, X = 3.0, 0.05
    V = X * OMEGA  # s = X (1 - cos), v = V sin
    path = Expression(lambda t: X * (1 - ca.cos(OMEGA * t)), "out and back")
    model = bs.Model(PushedMass(m)).prescribe("mass.s", path)
    res = bs.build(model, T, init="start", **RUN).run()
    v = V * np.sin(OMEGA * res.time)
    peak = 0.5 * m * V**2
    np.testing.assert_allclose(res["meter.E"], 0.5 * m * v**2, rtol=1e-8, atol=1e-9 * peak)
    assert_books(res, "meter", "meter.E", peak)


A_P, ALPHA, P_S = 7.6e-4, 0.5, 200e5


class HydraulicRig(Component):
    """Supply -> power meter -> cylinder A; B -> tank; the rod is moved along a path."""

    def __init__(self):
        super().__init__("rig")
        self.cyl = self.add(DifferentialCylinder("cyl", A_P, ALPHA, 0.8, 1e-4, 1e-4, 1.7e9, 0.0))
        self.supply = self.add(PressureSource("supply", P_S))
        self.tank = self.add(Tank("tank", 2e5))
        self.hyd = self.add(HydraulicPowerMeter("hyd"))
        self.drive = self.add(ForceSource("drive"))
        self.connect(self.supply.port, self.hyd.a)
        self.connect(self.hyd.b, self.cyl.A)
        self.connect(self.cyl.B, self.tank.port)
        self.connect(self.cyl.flange, self.drive.flange)


def test_hydraulic_meter_books_drawn_and_regenerated_energy():
    # x = x0 + dx sin(pi t) over 1.5 s: out by dx (chamber A takes p_S A_p dx from the
    # supply), then in by 2 dx (it pushes p_S A_p 2 dx back into the supply).
    x0, dx = 0.2, 0.1
    path = Expression(lambda t: x0 + dx * ca.sin(ca.pi * t), "out and back")
    model = bs.Model(HydraulicRig()).prescribe("cyl.x_p", path)
    res = bs.build(model, 1.5, output_step=1e-2, rtol=1e-10, atol=1e-12).run()
    assert res["hyd.drawn.E"][-1] == pytest.approx(P_S * A_P * dx, rel=1e-7)
    assert res["hyd.regen.E"][-1] == pytest.approx(P_S * A_P * 2 * dx, rel=1e-7)
    assert res["hyd.E"][-1] == pytest.approx(-P_S * A_P * dx, rel=1e-7)
    np.testing.assert_allclose(res["hyd.drawn.E"] - res["hyd.regen.E"], res["hyd.E"], atol=1e-5)
