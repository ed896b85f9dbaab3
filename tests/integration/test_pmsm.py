"""The PMSM (dq model, ideal field-oriented current loop) against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

import backsim as bs
from backsim.library.dq import DQPort, DQSupply
from backsim.library.energy import EnergyMeter
from backsim.library.pmsm import PMSM
from backsim.library.rotational import TorqueSource
from backsim.library.signals import Constant, Sine
from backsim.model import Component, ModelError

# A small servo motor: 4 pole pairs, interior magnets (L_d < L_q) unless told otherwise.
R, L_D, L_Q, PSI, P, J = 0.2, 2e-3, 3e-3, 0.05, 4.0, 1e-3
SMALL = 1e-9  # the smoothing of the magnitudes: far below the tolerances
TOL = dict(rtol=1e-9, atol=1e-9)


class MotorRig(Component):
    """Ideal dq supply -- PMSM -- load torque; meters for the electrical and copper energy."""

    def __init__(self, L_d: float = L_D, **options: object):
        super().__init__("rig")
        self.supply = self.add(DQSupply("supply"))
        self.motor = PMSM("motor", R, L_d, L_Q, PSI, P, J, i_small=SMALL, v_small=SMALL, **options)
        self.add(self.motor)
        self.load = self.add(TorqueSource("load"))
        self.connect(self.supply.port, self.motor.dq)
        self.connect(self.motor.flange, self.load.flange)
        self.meter_el = self.add(EnergyMeter("meter_el", nominal=1.0))
        self.meter_cu = self.add(EnergyMeter("meter_cu", nominal=1.0))
        self.equations(self.meter_el.P == self.motor.P_el, self.meter_cu.P == self.motor.P_copper)


def run(model: bs.Model, T: float, **options: object) -> bs.Result:
    return bs.build(model, T, output_step=T / 50, rtol=1e-11, atol=1e-12, **options).run()


@pytest.mark.parametrize("i_d", [0.0, -5.0])
def test_steady_speed_and_load_torque(i_d):
    # Surface magnets (L_d = L_q) at i_d = 0; interior magnets with field weakening.
    L_d = L_Q if i_d == 0.0 else L_D
    w, tau_L = 150.0, 2.0
    model = (
        bs.Model(MotorRig(L_d=L_d, i_d_ref=i_d))
        .prescribe("motor.w", Constant(w))
        .prescribe("load.tau", Constant(-tau_L))
    )
    res = run(model, 0.1, init="start")
    w_el = P * w
    i_q = tau_L / (1.5 * P * (PSI + (L_d - L_Q) * i_d))
    v_d = R * i_d - w_el * L_Q * i_q
    v_q = R * i_q + w_el * (L_d * i_d + PSI)
    np.testing.assert_allclose(res["motor.tau_ref"], tau_L, **TOL)
    np.testing.assert_allclose(res["motor.tau"], tau_L, **TOL)
    np.testing.assert_allclose(res["motor.i_d"], i_d, **TOL)
    np.testing.assert_allclose(res["motor.i_q"], i_q, **TOL)
    np.testing.assert_allclose(res["motor.v_d"], v_d, **TOL)
    np.testing.assert_allclose(res["motor.v_q"], v_q, **TOL)
    np.testing.assert_allclose(res["motor.w_el"], w_el, **TOL)
    # P_el = tau*w + 3/2*R*|i|^2: the mechanical power plus the copper losses.
    copper = 1.5 * R * (i_d**2 + i_q**2)
    np.testing.assert_allclose(res["motor.P_el"], tau_L * w + copper, **TOL)
    np.testing.assert_allclose(res["motor.P_copper"], copper, **TOL)
    np.testing.assert_allclose(res["supply.P"], tau_L * w + copper, **TOL)
    np.testing.assert_allclose(res["motor.i_abs"], math.hypot(i_d, i_q), rtol=1e-8)
    np.testing.assert_allclose(res["motor.v_abs"], math.hypot(v_d, v_q), rtol=1e-8)
    # The port carries the same currents into the motor, and out of the supply.
    np.testing.assert_allclose(res["motor.dq.i_q"], i_q, **TOL)
    np.testing.assert_allclose(res["supply.port.i_q"], -i_q, **TOL)


def test_surface_magnet_steady_closed_forms_of_the_task():
    # i_q = tau/(1.5 p psi), v_q = R i_q + p w psi, v_d = -p w L_q i_q, P = tau w + 1.5 R i_q^2.
    w, tau = 80.0, 1.2
    model = (
        bs.Model(MotorRig(L_d=L_Q))
        .prescribe("motor.w", Constant(w))
        .prescribe("load.tau", Constant(-tau))
    )
    res = run(model, 0.05, init="start")
    i_q = tau / (1.5 * P * PSI)
    assert i_q == pytest.approx(4.0)
    np.testing.assert_allclose(res["motor.i_q"], 4.0, **TOL)
    np.testing.assert_allclose(res["motor.v_q"], R * 4.0 + P * w * PSI, **TOL)
    np.testing.assert_allclose(res["motor.v_d"], -P * w * L_Q * 4.0, **TOL)
    np.testing.assert_allclose(res["motor.P_el"], tau * w + 1.5 * R * 16.0, **TOL)


W, F = 200.0, 5.0  # speed profile w = W*(1 - cos(2 pi F t)) [rad/s]


def test_backward_speed_profile_needs_the_voltage_of_the_inductances():
    # No load: the whole torque accelerates the rotor, tau = J*dw/dt, i_q = tau/(1.5 p psi)
    # (i_d = 0), and v_q carries L_q*di_q/dt.
    omega = 2 * math.pi * F
    speed = Sine(-W, F, phase=math.pi / 2, offset=W)
    model = bs.Model(MotorRig()).prescribe("motor.w", speed).prescribe("load.tau", Constant(0.0))
    T = 1 / F
    res = run(model, T, init="start")
    t = res.time
    w = W * (1 - np.cos(omega * t))
    c = J * W * omega / (1.5 * P * PSI)  # i_q = c*sin(omega t)
    i_q, di_q = c * np.sin(omega * t), c * omega * np.cos(omega * t)
    np.testing.assert_allclose(res["motor.w"], w, rtol=1e-8, atol=1e-8 * W)
    np.testing.assert_allclose(res["motor.i_q"], i_q, rtol=1e-8, atol=1e-8 * c)
    v_q = R * i_q + L_Q * di_q + P * w * PSI
    v_d = -P * w * L_Q * i_q
    v_peak = np.max(np.abs(v_q))
    np.testing.assert_allclose(res["motor.v_q"], v_q, rtol=1e-8, atol=1e-8 * v_peak)
    np.testing.assert_allclose(res["motor.v_d"], v_d, rtol=1e-8, atol=1e-8 * v_peak)
    # Energies over one period, back at rest: the electrical energy is the copper loss,
    # integral of 1.5*R*c^2*sin^2 = 1.5*R*c^2*T/2; kinetic and magnetic energy end at 0.
    copper = 1.5 * R * c**2 * T / 2
    assert res["meter_cu.E"][-1] == pytest.approx(copper, rel=1e-8)
    assert res["meter_el.E"][-1] == pytest.approx(copper, rel=1e-7)
    # Mid-period the balance holds with the stored energies: E_el = E_cu + E_mag + E_kin.
    stored = res["motor.E_magnetic"] + res["motor.E_kinetic"]
    np.testing.assert_allclose(
        res["meter_el.E"], res["meter_cu.E"] + stored, rtol=1e-7, atol=1e-9 * copper
    )
    np.testing.assert_allclose(res["motor.E_kinetic"], 0.5 * J * w**2, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(res["motor.E_magnetic"], 0.75 * L_Q * i_q**2, rtol=1e-7, atol=1e-12)


def test_d_current_reference_as_a_signal_and_its_inductance():
    # Field weakening along i_d = -A*sin(omega t) at constant speed and load torque:
    # v_d = R i_d + L_d di_d/dt - w_el L_q i_q, i_q = tau/(1.5 p (psi + (L_d - L_q) i_d)).
    A, w, tau_L, f = 8.0, 100.0, 1.5, 10.0
    omega = 2 * math.pi * f
    model = (
        bs.Model(MotorRig(i_d_ref=None))
        .prescribe("motor.i_d_ref", Sine(-A, f))
        .prescribe("motor.w", Constant(w))
        .prescribe("load.tau", Constant(-tau_L))
    )
    res = run(model, 0.1, init="start")
    t = res.time
    i_d, di_d = -A * np.sin(omega * t), -A * omega * np.cos(omega * t)
    flux = PSI + (L_D - L_Q) * i_d
    i_q = tau_L / (1.5 * P * flux)
    di_q = -tau_L * (L_D - L_Q) * di_d / (1.5 * P * flux**2)
    w_el = P * w
    np.testing.assert_allclose(res["motor.i_d"], i_d, rtol=1e-8, atol=1e-8 * A)
    np.testing.assert_allclose(res["motor.i_q"], i_q, rtol=1e-8)
    v_d = R * i_d + L_D * di_d - w_el * L_Q * i_q
    v_q = R * i_q + L_Q * di_q + w_el * (L_D * i_d + PSI)
    np.testing.assert_allclose(res["motor.v_d"], v_d, rtol=1e-7, atol=1e-8 * np.max(np.abs(v_d)))
    np.testing.assert_allclose(res["motor.v_q"], v_q, rtol=1e-7, atol=1e-8 * np.max(np.abs(v_q)))
    np.testing.assert_allclose(res["motor.tau"], tau_L, rtol=1e-9)


def test_forward_torque_demand_and_the_limits_of_the_magnitudes():
    # tau_ref against a load: w = (tau_ref - tau_L)*t/J; i_q constant above I_max for the
    # whole run; v_abs grows with w and crosses V_max at a closed-form time.
    tau_ref, tau_L, I_max, V_max = 1.0, 0.4, 3.0, 10.0
    rig = MotorRig(fixed=True, I_max=I_max, V_max=V_max)
    model = (
        bs.Model(rig)
        .prescribe("motor.tau_ref", Constant(tau_ref))
        .prescribe("load.tau", Constant(-tau_L))
    )
    T = 0.1
    res = run(model, T)
    t = res.time
    a = (tau_ref - tau_L) / J
    i_q = tau_ref / (1.5 * P * PSI)
    np.testing.assert_allclose(res["motor.w"], a * t, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res["motor.i_q"], i_q, **TOL)
    np.testing.assert_allclose(res["motor.v_q"], R * i_q + P * a * t * PSI, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res["motor.v_d"], -P * a * t * L_Q * i_q, rtol=1e-9, atol=1e-9)
    # |v|^2 = (R i_q + p a t psi)^2 + (p a t L_q i_q)^2 = V_max^2: a quadratic in t.
    k1, k2 = P * a * PSI, P * a * L_Q * i_q
    qa, qb, qc = k1**2 + k2**2, 2 * R * i_q * k1, (R * i_q) ** 2 - V_max**2
    t_v = (-qb + math.sqrt(qb**2 - 4 * qa * qc)) / (2 * qa)
    assert 0 < t_v < T
    found = {v.variable: v for v in res.violations()}
    assert set(found) == {"motor.i_abs", "motor.v_abs"}
    current, voltage = found["motor.i_abs"], found["motor.v_abs"]
    assert (current.t_start, current.t_end) == pytest.approx((0.0, T), abs=1e-9)
    assert current.extreme == pytest.approx(i_q, rel=1e-8)
    assert current.bound.parameter == "motor.I_max"
    assert voltage.t_start == pytest.approx(t_v, abs=1e-8)
    assert voltage.t_end == pytest.approx(T, abs=1e-9)


def test_port_and_parameters():
    port = DQPort("dq")
    assert (port.v_d.kind, port.v_q.kind, port.i_d.kind, port.i_q.kind) == (
        "potential",
        "potential",
        "flow",
        "flow",
    )
    motor = PMSM("m", R, L_D, L_Q, PSI, P, J)
    assert motor.psi.unit == "Wb" and motor.p.unit == "1" and motor.i_abs.max is None
    assert motor.tau_ref.causality == "input"


@pytest.mark.parametrize(
    "make",
    [
        lambda: PMSM("m", -R, L_D, L_Q, PSI, P, J),
        lambda: PMSM("m", R, 0.0, L_Q, PSI, P, J),
        lambda: PMSM("m", R, L_D, L_Q, 0.0, P, J),
        lambda: PMSM("m", R, L_D, L_Q, PSI, 0.0, J),
        lambda: PMSM("m", R, L_D, L_Q, PSI, P, J, I_max=0.0),
    ],
)
def test_parameters_outside_their_domain_are_refused(make):
    with pytest.raises(ModelError):
        make()
