"""Electrical library against closed-form solutions."""

from __future__ import annotations

import math

import numpy as np
import pytest

import backsim as bs
from backsim.library.electrical import (
    Capacitor,
    CurrentSensor,
    CurrentSource,
    Ground,
    Inductor,
    PowerSensor,
    Resistor,
    VoltageSensor,
    VoltageSource,
)
from backsim.library.energy import EnergyMeter
from backsim.library.signals import Constant, Filter, PiecewiseLinear
from backsim.model import Component, ModelError

U, R, L, C = 12.0, 2.0, 0.05, 0.01


class RLCircuit(Component):
    """Source -- ammeter -- power sensor -- resistor -- inductor -- ground; the power
    sensor measures the resistor and feeds an energy meter."""

    def __init__(self, *, fixed: bool = True):
        super().__init__("rl")
        self.ground = self.add(Ground("ground"))
        self.source = self.add(VoltageSource("source"))
        self.ammeter = self.add(CurrentSensor("ammeter"))
        self.power = self.add(PowerSensor("power"))
        self.R = self.add(Resistor("R", R))
        self.L = self.add(Inductor("L", L, fixed=fixed))
        self.meter = self.add(EnergyMeter("meter", nominal=10.0))
        self.connect(self.ground.p, self.source.n)
        self.connect(self.source.p, self.ammeter.p)
        self.connect(self.ammeter.n, self.power.pc)
        self.connect(self.power.nc, self.R.p)
        self.connect(self.power.pv, self.R.p)
        self.connect(self.power.nv, self.R.n)
        self.connect(self.R.n, self.L.p)
        self.connect(self.L.n, self.ground.p)
        self.connect(self.power.P, self.meter.P)


def rl_step_current(t: np.ndarray) -> np.ndarray:
    return U / R * (1.0 - np.exp(-R * t / L))


def test_rl_step_response_power_and_dissipated_energy():
    model = bs.Model(RLCircuit()).prescribe("source.v", Constant(U))
    T = 0.2
    res = bs.build(model, T, output_step=1e-3, rtol=1e-11, atol=1e-12).run()
    t = res.time
    i = rl_step_current(t)
    np.testing.assert_allclose(res["L.i"], i, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(res["ammeter.i"], i, rtol=1e-7, atol=1e-9)
    # The source's current flows into its + pin: a source feeding the circuit has i < 0.
    np.testing.assert_allclose(res["source.i"], -i, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(res["source.P"], U * i, rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(res["R.v"], R * i, rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(res["L.v"], U * np.exp(-R * t / L), rtol=1e-6, atol=1e-8)
    # The power sensor reads u*i of the resistor, = R*i^2.
    np.testing.assert_allclose(res["power.P"], res["R.v"] * res["R.i"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res["power.P"], R * i**2, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(res["R.P_loss"], res["power.P"], rtol=1e-12, atol=1e-12)
    # Dissipated energy: integral of R*(U/R)^2*(1 - exp(-t/tau))^2 over [0, T].
    tau = L / R
    e_closed = (
        U**2 / R * (T - 2 * tau * (1 - math.exp(-T / tau)) + tau / 2 * (1 - math.exp(-2 * T / tau)))
    )
    assert res["meter.E"][-1] == pytest.approx(e_closed, rel=1e-7)
    # Energy balance: source energy = dissipated + magnetic energy.
    e_source = res.integral("source.P")
    assert e_source == pytest.approx(e_closed + res["L.E_magnetic"][-1], rel=1e-4)
    # Kirchhoff at ground: the source's n pin returns what the inductor sends.
    np.testing.assert_allclose(res["ground.p.i"], 0.0, atol=1e-9)


class RCCircuit(Component):
    """Source -- resistor -- capacitor -- ground, capacitor voltage measured."""

    def __init__(self):
        super().__init__("rc")
        self.ground = self.add(Ground("ground"))
        self.source = self.add(VoltageSource("source"))
        self.R = self.add(Resistor("R", R))
        self.C = self.add(Capacitor("C", C, fixed=True))
        self.vc = self.add(VoltageSensor("vc"))
        self.connect(self.ground.p, self.source.n)
        self.connect(self.source.p, self.R.p)
        self.connect(self.R.n, self.C.p)
        self.connect(self.C.n, self.ground.p)
        self.connect(self.C.p, self.vc.p)
        self.connect(self.C.n, self.vc.n)


@pytest.mark.parametrize("output_step", [1e-3, 0.05])
def test_rc_charge_matches_closed_form(output_step):
    model = bs.Model(RCCircuit()).prescribe("source.v", Constant(U))
    res = bs.build(model, 0.2, output_step=output_step, rtol=1e-11, atol=1e-12).run()
    t = res.time
    if output_step > 0.01:
        assert len(t) == 5  # coarse grid: 0, 0.05, ..., 0.2 (10 time constants in all)
    v = U * (1.0 - np.exp(-t / (R * C)))
    np.testing.assert_allclose(res["C.v"], v, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(res["vc.v"], v, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(res["C.i"], U / R * np.exp(-t / (R * C)), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(res["C.E_electric"], 0.5 * C * v**2, rtol=1e-7, atol=1e-9)


class Divider(Component):
    def __init__(self, R1: float, R2: float):
        super().__init__("divider")
        self.ground = self.add(Ground("ground"))
        self.source = self.add(VoltageSource("source"))
        self.R1 = self.add(Resistor("R1", R1))
        self.R2 = self.add(Resistor("R2", R2))
        self.mid = self.add(VoltageSensor("mid"))
        self.connect(self.ground.p, self.source.n)
        self.connect(self.source.p, self.R1.p)
        self.connect(self.R1.n, self.R2.p)
        self.connect(self.R2.n, self.ground.p)
        self.connect(self.R1.n, self.mid.p)
        self.connect(self.ground.p, self.mid.n)


def test_voltage_divider_obeys_kirchhoff_exactly():
    R1, R2 = 3.0, 5.0
    model = bs.Model(Divider(R1, R2)).prescribe("source.v", Constant(U))
    sim = bs.build(model, 1.0, output_step=0.5)
    res = sim.run()
    np.testing.assert_allclose(res["mid.v"], U * R2 / (R1 + R2), rtol=1e-12)
    np.testing.assert_allclose(res["R1.i"], U / (R1 + R2), rtol=1e-12)
    np.testing.assert_allclose(res["R1.i"], res["R2.i"], rtol=1e-12)
    np.testing.assert_allclose(res["R1.v"] + res["R2.v"], U, rtol=1e-12)
    # Another design without a rebuild.
    res2 = sim.run(parameters={"R2.R": 1.0})
    np.testing.assert_allclose(res2["mid.v"], U * 1.0 / (R1 + 1.0), rtol=1e-12)


class CurrentIntoResistor(Component):
    def __init__(self):
        super().__init__("cs")
        self.ground = self.add(Ground("ground"))
        self.source = self.add(CurrentSource("source"))
        self.R = self.add(Resistor("R", R))
        # The source's current enters the circuit at its n pin.
        self.connect(self.ground.p, self.source.p)
        self.connect(self.source.n, self.R.p)
        self.connect(self.R.n, self.ground.p)


def test_current_source_drives_its_current_through_the_load():
    I = 1.5  # noqa: E741
    model = bs.Model(CurrentIntoResistor()).prescribe("source.i", Constant(I))
    res = bs.build(model, 1.0, output_step=0.5).run()
    np.testing.assert_allclose(res["R.i"], I, rtol=1e-12)
    np.testing.assert_allclose(res["R.v"], R * I, rtol=1e-12)
    np.testing.assert_allclose(res["source.P"], R * I**2, rtol=1e-12)


# A current profile: ramp up, hold, ramp down (A), filtered to first order.
KNOTS_T = (0.0, 0.01, 0.03, 0.06, 0.08, 0.12)
KNOTS_I = (0.0, 0.0, 4.0, 4.0, -2.0, -2.0)
F_CUT = 50.0


def filtered_ramps(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The first-order filter ``y' = w*(u - y)`` (w = 2*pi*f_cut, the half-power cut-off
    of one pole) of the piecewise-linear ``u``, by superposition of ramps: a slope change
    ``ds`` at ``t_k`` adds ``ds*(tau - (1 - exp(-w*tau))/w)`` to ``y`` and
    ``ds*(1 - exp(-w*tau))`` to ``y'``, ``tau = max(t - t_k, 0)``."""
    w = 2 * math.pi * F_CUT
    slopes = np.diff(KNOTS_I) / np.diff(KNOTS_T)
    changes = np.diff(np.concatenate([[0.0], slopes, [0.0]]))
    y = np.zeros_like(t)
    dy = np.zeros_like(t)
    for t_k, ds in zip(KNOTS_T, changes, strict=True):
        tau = np.clip(t - t_k, 0.0, None)
        y += ds * (tau - (1 - np.exp(-w * tau)) / w)
        dy += ds * (1 - np.exp(-w * tau))
    return y, dy


@pytest.mark.parametrize("output_step", [1e-4, 0.02])
def test_backward_rl_source_voltage_for_a_prescribed_current(output_step):
    current = Filter(PiecewiseLinear(KNOTS_T, KNOTS_I), order=1, f_cut=F_CUT)
    # The inductor's current is prescribed; the source voltage, left unprescribed, is
    # the input the inverse computes.
    model = bs.Model(RLCircuit(fixed=False)).prescribe("L.i", current)
    res = bs.build(model, 0.12, output_step=output_step, rtol=1e-11, atol=1e-12).run()
    i, di = filtered_ramps(res.time)
    np.testing.assert_allclose(res["L.i"], i, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(res["source.v"], R * i + L * di, rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(res["power.P"], R * i**2, rtol=1e-7, atol=1e-8)


@pytest.mark.parametrize(
    "make", [lambda: Resistor("R", -1.0), lambda: Inductor("L", 0.0), lambda: Capacitor("C", -1e-6)]
)
def test_non_positive_parameters_are_refused(make):
    with pytest.raises(ModelError):
        make()
