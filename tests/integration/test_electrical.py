"""Electrical library against closed-form solutions."""

from __future__ import annotations

import math

import numpy as np
import pytest

import backsim as bs
from backsim.library.electrical import (
    Capacitor,
    ConstantVoltage,
    CurrentSensor,
    CurrentSource,
    DCLink,
    ElectricalEnergyMeter,
    Ground,
    IdealDiode,
    IdealSwitch,
    Inductor,
    PowerSensor,
    Resistor,
    VoltageSensor,
    VoltageSource,
)
from backsim.library.energy import EnergyMeter
from backsim.library.signals import Constant, Filter, PiecewiseLinear, Sine, Step, Sum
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


class SupplyIntoRC(Component):
    """Constant supply -- resistor -- capacitor -- ground: the supply delivers the
    charge C*U at the voltage U, half of it dissipated in R, half stored in C."""

    def __init__(self):
        super().__init__("supplied")
        self.ground = self.add(Ground("ground"))
        self.supply = self.add(ConstantVoltage("supply", U))
        self.R = self.add(Resistor("R", R))
        self.C = self.add(Capacitor("C", C, fixed=True))
        self.meter = self.add(EnergyMeter("meter"))
        self.connect(self.ground.p, self.supply.n)
        self.connect(self.supply.p, self.R.p)
        self.connect(self.R.n, self.C.p)
        self.connect(self.C.n, self.ground.p)
        self.equations(self.meter.P == self.supply.P)


def test_constant_voltage_supply_charges_a_capacitor():
    res = bs.build(bs.Model(SupplyIntoRC()), 0.2, output_step=0.01, rtol=1e-11, atol=1e-12).run()
    t = res.time
    np.testing.assert_allclose(res["C.v"], U * (1.0 - np.exp(-t / (R * C))), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(res["supply.v"], U)
    # Delivered: U times the charge C*v(t); stored: C*v^2/2. The rest is the resistor's
    # integral of U^2/R*exp(-2t/RC): C*U^2*(1 - exp(-2T/RC))/2.
    v = res["C.v"]
    np.testing.assert_allclose(res["meter.E"], C * U * v, rtol=1e-7, atol=1e-9)
    lost = res["meter.E"][-1] - res["C.E_electric"][-1]
    assert lost == pytest.approx(0.5 * C * U**2 * (1.0 - math.exp(-0.4 / (R * C))), rel=1e-7)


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


RON, GOFF = 0.01, 1e-4


class HalfWaveRectifier(Component):
    """Sine source -- ideal diode -- resistor -- ground."""

    def __init__(self):
        super().__init__("rectifier")
        self.ground = self.add(Ground("ground"))
        self.source = self.add(VoltageSource("source"))
        self.D = self.add(IdealDiode("D", Ron=RON, Goff=GOFF))
        self.R = self.add(Resistor("R", R))
        self.connect(self.ground.p, self.source.n)
        self.connect(self.source.p, self.D.p)
        self.connect(self.D.n, self.R.p)
        self.connect(self.R.n, self.ground.p)


def test_ideal_diode_half_wave_rectifier():
    model = bs.Model(HalfWaveRectifier()).prescribe("source.v", Sine(U, 50.0))
    res = bs.build(model, 0.05, output_step=1e-4, rtol=1e-10, atol=1e-12).run()
    v = U * np.sin(2 * math.pi * 50.0 * res.time)
    # Forward: i = v/(R + Ron); reverse: the leakage i = v*Goff/(1 + R*Goff).
    i = np.where(v > 0, v / (R + RON), v * GOFF / (1 + R * GOFF))
    # atol: at the events (zero crossings, located to ~1e-9 s) v is ~1e-7 V and either
    # branch may hold; the reverse leakage (~1e-3 A) is still resolved to 1e-4.
    np.testing.assert_allclose(res["R.i"], i, rtol=1e-8, atol=1e-7)
    np.testing.assert_allclose(res["D.i"], i, rtol=1e-8, atol=1e-7)
    assert res["R.i"].min() == pytest.approx(-U * GOFF / (1 + R * GOFF), rel=1e-6)
    np.testing.assert_allclose(res["D.P_loss"], res["D.v"] * i, rtol=1e-8, atol=1e-12)
    assert res["D.P_loss"].min() >= 0.0


T_OPEN, T_CLOSE, T_END = 0.1, 0.1002, 0.25


class SwitchedRL(Component):
    """Source -- ideal switch -- resistor -- inductor -- ground."""

    def __init__(self):
        super().__init__("switched")
        self.ground = self.add(Ground("ground"))
        self.source = self.add(VoltageSource("source"))
        self.S = self.add(IdealSwitch("S", Ron=RON, Goff=GOFF))
        self.R = self.add(Resistor("R", R))
        self.L = self.add(Inductor("L", L, fixed=True))
        self.connect(self.ground.p, self.source.n)
        self.connect(self.source.p, self.S.p)
        self.connect(self.S.n, self.R.p)
        self.connect(self.R.n, self.L.p)
        self.connect(self.L.n, self.ground.p)


def switched_rl_current(t: np.ndarray) -> np.ndarray:
    """Closed on [0, T_OPEN), open on [T_OPEN, T_CLOSE), closed again: after each switch
    the current relaxes exponentially from where it was to U/(R + R_switch)."""
    out = np.empty_like(t)
    i0, t0 = 0.0, 0.0
    for t_end, r_switch in ((T_OPEN, RON), (T_CLOSE, 1 / GOFF), (math.inf, RON)):
        r_total = R + r_switch
        i_inf = U / r_total
        seg = (t >= t0) & (t < t_end)
        out[seg] = i_inf + (i0 - i_inf) * np.exp(-r_total * (t[seg] - t0) / L)
        if math.isfinite(t_end):
            i0 = i_inf + (i0 - i_inf) * math.exp(-r_total * (t_end - t0) / L)
        t0 = t_end
    return out


def test_ideal_switch_opens_and_closes_an_rl_circuit():
    control = Sum(Step(-1.0, T_OPEN, offset=1.0), Step(1.0, T_CLOSE))
    model = (
        bs.Model(SwitchedRL()).prescribe("source.v", Constant(U)).prescribe("S.control", control)
    )
    res = bs.build(model, T_END, output_step=1e-5, rtol=1e-10, atol=1e-12).run()
    i = switched_rl_current(res.time)
    np.testing.assert_allclose(res["L.i"], i, rtol=1e-6, atol=1e-8)
    # Open, the switch takes nearly the whole source voltage plus the inductor's kick.
    opened = (res.time > T_OPEN + 1e-5) & (res.time < T_CLOSE)
    np.testing.assert_allclose(res["S.v"][opened], res["L.i"][opened] / GOFF, rtol=1e-6)


V_START, V_END, EMF = 12.0, 4.0, 8.0


class SourceIntoEMF(Component):
    """Source -- energy meter -- resistor -- counter-EMF (a second source) -- ground:
    the source drives the resistor while its voltage is above the EMF, then takes
    energy back."""

    def __init__(self):
        super().__init__("metered")
        self.ground = self.add(Ground("ground"))
        self.source = self.add(VoltageSource("source"))
        self.meter = self.add(ElectricalEnergyMeter("meter", nominal=10.0))
        self.R = self.add(Resistor("R", R))
        self.emf = self.add(VoltageSource("emf"))
        self.connect(self.ground.p, self.source.n)
        self.connect(self.source.p, self.meter.pc)
        self.connect(self.source.p, self.meter.pv)
        self.connect(self.meter.nv, self.ground.p)
        self.connect(self.meter.nc, self.R.p)
        self.connect(self.R.n, self.emf.p)
        self.connect(self.emf.n, self.ground.p)


def test_electrical_energy_meter_books_drawn_regenerated_and_net_energy():
    T = 1.0
    ramp = PiecewiseLinear((0.0, T), (V_START, V_END))
    model = bs.Model(SourceIntoEMF()).prescribe("source.v", ramp).prescribe("emf.v", Constant(EMF))
    res = bs.build(model, T, output_step=1e-3, rtol=1e-11, atol=1e-12).run()
    # P = v*(v - EMF)/R with v = V_START + (V_END - V_START)*t/T: integrate over v.
    dv_dt = (V_END - V_START) / T

    def energy(v_from: float, v_to: float) -> float:
        def F(v: float) -> float:
            return v**3 / 3 - EMF * v**2 / 2

        return (F(v_to) - F(v_from)) / (R * dv_dt)

    drawn = energy(V_START, EMF)
    regen = -energy(EMF, V_END)
    assert drawn == pytest.approx(16 / 3) and regen == pytest.approx(8 / 3)
    assert res["meter.drawn.E"][-1] == pytest.approx(drawn, rel=1e-8)
    assert res["meter.regen.E"][-1] == pytest.approx(regen, rel=1e-8)
    assert res["meter.net.E"][-1] == pytest.approx(drawn - regen, rel=1e-8)
    v = V_START + dv_dt * res.time
    np.testing.assert_allclose(res["meter.P"], v * (v - EMF) / R, rtol=1e-9, atol=1e-9)


class LinkWithLoad(Component):
    """DC link feeding a current source (a drive that draws, then regenerates)."""

    def __init__(self):
        super().__init__("link")
        self.ground = self.add(Ground("ground"))
        self.link = self.add(DCLink("dc", U_dc=48.0, R_brake=10.0))
        self.load = self.add(CurrentSource("load"))
        self.connect(self.ground.p, self.link.n)
        self.connect(self.link.p, self.load.p)
        self.connect(self.load.n, self.ground.p)


def test_dc_link_dissipates_regenerated_energy_in_the_braking_resistor():
    # The load current p -> n: 3 A drawn, then 2 A sent back from t = 0.5 s.
    model = bs.Model(LinkWithLoad()).prescribe("load.i", Step(-5.0, 0.5, offset=3.0))
    res = bs.build(model, 1.0, output_step=0.25).run()
    np.testing.assert_allclose(res["dc.v"], 48.0, rtol=1e-12)
    # The grid holds t = 0.5 s twice, before and after the step.
    drawing = res.time < 0.5
    drawing[np.flatnonzero(res.time == 0.5)[0]] = True
    np.testing.assert_allclose(res["load.i"], np.where(drawing, 3.0, -2.0), atol=1e-12)
    np.testing.assert_allclose(res["dc.i_supply"], np.where(drawing, 3.0, 0.0), atol=1e-9)
    np.testing.assert_allclose(res["dc.i_brake"], np.where(drawing, 0.0, 2.0), atol=1e-9)
    np.testing.assert_allclose(res["dc.P_brake"], 48.0 * res["dc.i_brake"], atol=1e-9)
    np.testing.assert_allclose(res["dc.d_brake"], 10.0 * res["dc.i_brake"] / 48.0, atol=1e-9)


@pytest.mark.parametrize(
    "make",
    [
        lambda: IdealDiode("D", Ron=0.0),
        lambda: IdealSwitch("S", Goff=-1.0),
        lambda: IdealDiode("D", Ron=10.0, Goff=0.2),
        lambda: DCLink("dc", U_dc=0.0, R_brake=1.0),
    ],
)
def test_switching_elements_refuse_impossible_parameters(make):
    with pytest.raises(ModelError):
        make()
