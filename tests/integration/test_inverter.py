"""Average-value converters (H-bridge, three-phase inverter): losses by hand, the energy
balance DC = AC + losses, the reduction to an ideal converter, and their limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

import backsim as bs
from backsim.library.converters import DCMotor
from backsim.library.electrical import Ground, Resistor, VoltageSource
from backsim.library.inverter import AverageInverter, HBridge, ThreePhaseInverter
from backsim.library.pmsm import PMSM
from backsim.library.rotational import TorqueSource
from backsim.library.signals import Constant, Expression, Sine
from backsim.model import Component, ModelError

U_DC = 48.0
SMALL = 1e-9  # the smoothing of |i| and |v|: far below the tolerances
#: A lossy device and leg: threshold, on-resistance, switching energy at (I_ref, U_ref).
LOSSY = dict(V_T0=0.8, r_T=0.05, E_sw=2e-4, f_sw=16e3, I_ref=10.0, U_ref=60.0, i_small=SMALL)
IDEAL = dict(V_T0=0.0, r_T=0.0, E_sw=0.0, i_small=SMALL)


class DCSide(Component):
    """A voltage source U_DC and ground feeding the DC pins of ``converter``."""

    def __init__(self, name: str, converter: AverageInverter):
        super().__init__(name)
        self.ground = self.add(Ground("ground"))
        self.source = self.add(VoltageSource("source"))
        self.conv = self.add(converter)
        self.connect(self.ground.p, self.source.n)
        self.connect(self.source.p, self.conv.dc_p)
        self.connect(self.source.n, self.conv.dc_n)
        # The bench's energies are the converter's: declared here, as a drive declares its.
        self.energy_flows = converter.books.under("conv")


class BridgeOnResistor(DCSide):
    def __init__(self, R_load: float, **params: object):
        super().__init__("bridge_rig", HBridge("conv", **params))
        self.R = self.add(Resistor("R", R_load))
        self.connect(self.conv.ac_p, self.R.p)
        self.connect(self.R.n, self.conv.ac_n)


def hbridge_losses(i: float, u_dc: float, p: dict[str, float]) -> tuple[float, float]:
    """Conduction and switching loss [W] of an H-bridge at output current ``i``: two
    devices in series conduct |i|; two legs switch |i| at f_sw."""
    conduction = 2 * (p["V_T0"] * abs(i) + p["r_T"] * i**2)
    switching = 2 * p["f_sw"] * p["E_sw"] * abs(i) / p["I_ref"] * u_dc / p["U_ref"]
    return conduction, switching


@pytest.mark.parametrize("duty", [0.6, -0.35])
def test_hbridge_losses_at_a_constant_operating_point(duty):
    R_load, T = 3.0, 0.5
    model = (
        bs.Model(BridgeOnResistor(R_load, I_max=100.0, **LOSSY))
        .prescribe("source.v", Constant(U_DC))
        .prescribe("conv.d", Constant(duty))
    )
    res = bs.build(model, T, output_step=0.25, rtol=1e-11, atol=1e-12).run()
    v = duty * U_DC
    i = v / R_load
    conduction, switching = hbridge_losses(i, U_DC, LOSSY)
    np.testing.assert_allclose(res["conv.v"], v, rtol=1e-12)
    np.testing.assert_allclose(res["conv.i"], i, rtol=1e-12)
    np.testing.assert_allclose(res["R.i"], i, rtol=1e-12)
    np.testing.assert_allclose(res["conv.P_cond"], conduction, rtol=1e-9)
    np.testing.assert_allclose(res["conv.P_sw"], switching, rtol=1e-9)
    # The source delivers the load's power plus the losses: i_dc = P_dc/U_DC.
    p_dc = v * i + conduction + switching
    np.testing.assert_allclose(res["conv.P_dc"], p_dc, rtol=1e-9)
    np.testing.assert_allclose(res["conv.i_dc"], p_dc / U_DC, rtol=1e-9)
    np.testing.assert_allclose(res["source.P"], p_dc, rtol=1e-9)
    # The meters integrate constant powers: E = P*t.
    for meter, power in (
        ("meter_dc", p_dc),
        ("meter_ac", v * i),
        ("meter_conduction", conduction),
        ("meter_switching", switching),
    ):
        np.testing.assert_allclose(res[f"conv.{meter}.E"], power * res.time, rtol=1e-9, atol=1e-9)
    summary = res.summary()
    assert summary.total.energy_in == pytest.approx(p_dc * T, rel=1e-9)
    assert summary.total.losses["switching"] == pytest.approx(switching * T, rel=1e-9)
    assert res.violations() == ()


def test_hbridge_limits_current_and_duty():
    # d = 1.5*t on a resistor: |i| = 1.5 t U/R > I_max from I_max R/(1.5 U); d > 1 from 2/3 s.
    R_load, I_max, T = 4.0, 9.0, 1.0
    model = (
        bs.Model(BridgeOnResistor(R_load, I_max=I_max, **IDEAL))
        .prescribe("source.v", Constant(U_DC))
        .prescribe("conv.d", Expression(lambda t: 1.5 * t, "a duty ramp"))
    )
    res = bs.build(model, T, output_step=0.1, rtol=1e-11, atol=1e-12).run()
    found = {v.variable: v for v in res.violations()}
    assert set(found) == {"conv.i_abs", "conv.d"}
    current, duty = found["conv.i_abs"], found["conv.d"]
    assert current.bound.parameter == "conv.I_max" and duty.bound.side == "upper"
    assert current.t_start == pytest.approx(I_max * R_load / (1.5 * U_DC), abs=1e-8)
    assert duty.t_start == pytest.approx(2 / 3, abs=1e-8)
    assert current.t_end == pytest.approx(T) and duty.t_end == pytest.approx(T)
    assert duty.extreme == pytest.approx(1.5, rel=1e-9)


class BridgeOnMotor(DCSide):
    """DC source -- H-bridge -- DC motor, no load; the motor speed is prescribed."""

    def __init__(self, **params: object):
        super().__init__("bridge_motor", HBridge("conv", **params))
        self.motor = DCMotor("motor", 1.0, 1e-3, 0.1, 1e-4)
        self.add(self.motor)
        self.connect(self.conv.ac_p, self.motor.p)
        self.connect(self.motor.n, self.conv.ac_n)


def test_ideal_hbridge_is_a_controlled_voltage_source():
    # Zero losses: the duty is the voltage the motor needs over U_DC, and the DC side
    # draws exactly the motor's power. w = W (1 - cos(omega t)), i = J dw/dt / k.
    W, f = 300.0, 4.0
    omega = 2 * math.pi * f
    Rm, Lm, k, Jm = 1.0, 1e-3, 0.1, 1e-4
    model = bs.Model(BridgeOnMotor(I_max=100.0, **IDEAL)).prescribe(
        "motor.inertia.w", Sine(-W, f, phase=math.pi / 2, offset=W)
    )
    model = model.prescribe("source.v", Constant(U_DC))
    res = bs.build(model, 1 / f, output_step=1e-3, rtol=1e-11, atol=1e-12, init="start").run()
    t = res.time
    w = W * (1 - np.cos(omega * t))
    i = Jm * W * omega * np.sin(omega * t) / k
    di = Jm * W * omega**2 * np.cos(omega * t) / k
    u = Rm * i + Lm * di + k * w
    u_peak = np.max(np.abs(u))
    np.testing.assert_allclose(res["conv.d"], u / U_DC, rtol=1e-7, atol=1e-8 * u_peak / U_DC)
    np.testing.assert_allclose(res["conv.i"], i, rtol=1e-7, atol=1e-8 * np.max(np.abs(i)))
    p_peak = np.max(np.abs(u * i))
    np.testing.assert_allclose(res["conv.P_dc"], res["conv.P_ac"], rtol=1e-12, atol=1e-12 * p_peak)
    np.testing.assert_allclose(res["conv.P_dc"], u * i, rtol=1e-6, atol=1e-7 * p_peak)
    np.testing.assert_allclose(res["conv.P_loss"], 0.0, atol=1e-12)
    assert res["conv.meter_dc.E"][-1] == pytest.approx(res["conv.meter_ac.E"][-1], rel=1e-10)
    # Back at rest after one period: all the energy drawn went into the armature resistance,
    # integral of R*(c sin)^2 = R c^2 T/2.
    c = Jm * W * omega / k
    assert res["conv.meter_dc.E"][-1] == pytest.approx(Rm * c**2 / (2 * f), rel=1e-7)


# -- three-phase inverter and PMSM -----------------------------------------------------------

R, L_D, L_Q, PSI, P, J = 0.2, 2e-3, 3e-3, 0.05, 4.0, 1e-3


class InverterOnMotor(DCSide):
    """DC source -- three-phase inverter -- PMSM -- load torque."""

    def __init__(self, *, fixed: bool = False, **params: object):
        super().__init__("inverter_rig", ThreePhaseInverter("conv", v_small=SMALL, **params))
        small = dict(i_small=SMALL, v_small=SMALL)
        self.motor = PMSM("motor", R, L_D, L_Q, PSI, P, J, fixed=fixed, **small)
        self.add(self.motor)
        self.load = self.add(TorqueSource("load"))
        self.connect(self.conv.ac, self.motor.dq)
        self.connect(self.motor.flange, self.load.flange)


def inverter_losses(i_abs: float, u_dc: float, p: dict[str, float]) -> tuple[float, float]:
    """Conduction and switching loss [W] of a three-phase inverter at phase amplitude
    ``i_abs``, averaged over an electrical period: each of 3 legs carries a mean |i| of
    2 i_abs/pi and a mean square of i_abs^2/2."""
    s1, s2 = 3 * 2 * i_abs / math.pi, 3 * i_abs**2 / 2
    conduction = p["V_T0"] * s1 + p["r_T"] * s2
    switching = p["f_sw"] * p["E_sw"] * s1 / p["I_ref"] * u_dc / p["U_ref"]
    return conduction, switching


def test_three_phase_losses_at_a_constant_operating_point():
    w, tau_L = 120.0, 2.0
    model = (
        bs.Model(InverterOnMotor(I_max=50.0, **LOSSY))
        .prescribe("source.v", Constant(U_DC))
        .prescribe("motor.w", Constant(w))
        .prescribe("load.tau", Constant(-tau_L))
    )
    T = 0.2
    res = bs.build(model, T, output_step=0.1, rtol=1e-11, atol=1e-12, init="start").run()
    i_q = tau_L / (1.5 * P * PSI)
    v_d, v_q = -P * w * L_Q * i_q, R * i_q + P * w * PSI
    p_ac = tau_L * w + 1.5 * R * i_q**2
    conduction, switching = inverter_losses(i_q, U_DC, LOSSY)
    np.testing.assert_allclose(res["conv.i_q"], i_q, rtol=1e-9)
    np.testing.assert_allclose(res["conv.v_q"], v_q, rtol=1e-9)
    np.testing.assert_allclose(res["conv.P_ac"], p_ac, rtol=1e-9)
    np.testing.assert_allclose(res["conv.P_cond"], conduction, rtol=1e-8)
    np.testing.assert_allclose(res["conv.P_sw"], switching, rtol=1e-8)
    p_dc = p_ac + conduction + switching
    np.testing.assert_allclose(res["conv.i_dc"], p_dc / U_DC, rtol=1e-8)
    np.testing.assert_allclose(res["source.P"], p_dc, rtol=1e-8)
    # Space-vector modulation: m = sqrt(3)*|v|/U_dc.
    m = math.sqrt(3) * math.hypot(v_d, v_q) / U_DC
    assert 0.5 < m < 1
    np.testing.assert_allclose(res["conv.m"], m, rtol=1e-8)
    summary = res.summary()
    assert summary.total.energy_in == pytest.approx(p_dc * T, rel=1e-8)
    assert summary.total.energy_out == pytest.approx(p_ac * T, rel=1e-8)
    assert summary.total.losses["conduction"] == pytest.approx(conduction * T, rel=1e-8)
    assert res.violations() == ()


@pytest.mark.parametrize("params", [LOSSY, IDEAL], ids=["lossy", "ideal"])
def test_three_phase_energy_balance_through_motoring_and_regeneration(params):
    # w = W (1 - cos(omega t)) over one period, no load: the motor takes energy while
    # accelerating and gives it back while braking (P_ac < 0 in the second half).
    W, f = 200.0, 5.0
    omega = 2 * math.pi * f
    model = (
        bs.Model(InverterOnMotor(I_max=50.0, **params))
        .prescribe("source.v", Constant(U_DC))
        .prescribe("motor.w", Sine(-W, f, phase=math.pi / 2, offset=W))
        .prescribe("load.tau", Constant(0.0))
    )
    T = 1 / f
    res = bs.build(model, T, output_step=T / 200, rtol=1e-11, atol=1e-12, init="start").run()
    assert res["conv.P_ac"].min() < -10.0  # a real regeneration
    e = {k: res[f"conv.meter_{k}.E"] for k in ("dc", "ac", "conduction", "switching")}
    scale = np.max(np.abs(e["dc"]))
    np.testing.assert_allclose(
        e["dc"], e["ac"] + e["conduction"] + e["switching"], rtol=1e-9, atol=1e-10 * scale
    )
    # Hand integrals over the period: i_q = c sin(omega t), |i| = c |sin|; integral of
    # |sin| over a period is 4/omega, of sin^2 is T/2. Back at rest, the energy the
    # machine took is its copper loss.
    c = J * W * omega / (1.5 * P * PSI)
    assert e["ac"][-1] == pytest.approx(1.5 * R * c**2 * T / 2, rel=1e-7)
    mean_abs = c * 4 / omega
    conduction = params["V_T0"] * 6 / math.pi * mean_abs + params["r_T"] * 1.5 * c**2 * T / 2
    assert e["conduction"][-1] == pytest.approx(conduction, rel=1e-6, abs=1e-12)
    if params["E_sw"]:
        p = params
        switching = p["f_sw"] * p["E_sw"] * 6 / math.pi * mean_abs / p["I_ref"] * U_DC / p["U_ref"]
        assert e["switching"][-1] == pytest.approx(switching, rel=1e-6)
    else:
        np.testing.assert_allclose(e["dc"], e["ac"], rtol=1e-12, atol=1e-12 * scale)
        np.testing.assert_allclose(res["conv.P_dc"], res["motor.P_el"], rtol=1e-12, atol=1e-9)


def test_three_phase_modulation_limit():
    # Forward: constant torque demand, the speed ramps, |v| grows and m = sqrt(3)|v|/U_dc
    # crosses 1 where |v| = U_dc/sqrt(3): a quadratic in t (see test_pmsm).
    tau_ref, U = 1.0, 12.0
    model = (
        bs.Model(InverterOnMotor(fixed=True, I_max=50.0, **IDEAL))
        .prescribe("source.v", Constant(U))
        .prescribe("motor.tau_ref", Constant(tau_ref))
        .prescribe("load.tau", Constant(0.0))
    )
    T = 0.1
    res = bs.build(model, T, output_step=0.01, rtol=1e-11, atol=1e-12).run()
    a, i_q = tau_ref / J, tau_ref / (1.5 * P * PSI)
    k1, k2 = P * a * PSI, P * a * L_Q * i_q
    V = U / math.sqrt(3)
    qa, qb, qc = k1**2 + k2**2, 2 * R * i_q * k1, (R * i_q) ** 2 - V**2
    t_m = (-qb + math.sqrt(qb**2 - 4 * qa * qc)) / (2 * qa)
    assert 0 < t_m < T
    (violation,) = res.violations()
    assert violation.variable == "conv.m" and violation.bound.limit == 1.0
    assert violation.t_start == pytest.approx(t_m, abs=1e-8)


@pytest.mark.parametrize(
    "make",
    [
        lambda: HBridge("b", I_max=0.0),
        lambda: HBridge("b", I_max=10.0, V_T0=-0.1),
        lambda: ThreePhaseInverter("i", I_max=10.0, r_T=-1.0),
        lambda: ThreePhaseInverter("i", I_max=10.0, f_sw=0.0),
        lambda: ThreePhaseInverter("i", I_max=10.0, E_sw=1e-3, I_ref=0.0),
    ],
)
def test_parameters_outside_their_domain_are_refused(make):
    with pytest.raises(ModelError):
        make()


def test_a_model_holding_a_converter_does_not_take_its_balance_for_its_own():
    """The converter's books are its own: a drive holding one declares its energies."""
    from backsim.model.energy import declared_flows

    drive = Component("drive")
    bridge = HBridge("bridge", I_max=10.0)
    drive.add(bridge)
    assert declared_flows(bs.Model(drive)) is None
    books = bridge.books.under("bridge")
    assert books.energy_in == "bridge.meter_dc.E" and books.energy_out == "bridge.meter_ac.E"
    assert dict(books.losses) == {
        "conduction": "bridge.meter_conduction.E",
        "switching": "bridge.meter_switching.E",
    }
