"""Hydraulics library against hand evaluations and closed-form solutions."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import backsim as bs
from backsim.compiler.flatten import flatten
from backsim.library.hydraulics import (
    DifferentialCylinder,
    FixedVolume,
    HydraulicPort,
    PressureSource,
    ServoValve,
    Tank,
)
from backsim.library.mechanics import ForceSource
from backsim.library.signals import Constant, Expression, Step
from backsim.model import Component

C_V, X_O, DP_SMALL, OMEGA, D = 8.9e-8, -0.01, 1e3, 628.0, 0.9
P_S, P_A, P_B, P_T = 200e5, 80e5, 120e5, 2e5


def reg_root(dp: float, delta: float = DP_SMALL) -> float:
    return dp / (dp**2 + delta**2) ** 0.25


def hand_flows(x: float) -> dict[str, float]:
    """Paper eqs. 16-18 evaluated by hand for the valve between the test pressures."""
    sg = lambda z: max(z, 0.0)  # noqa: E731
    q = {
        "Q_PA": C_V * sg(x - X_O) * reg_root(P_S - P_A),
        "Q_AT": C_V * sg(-x - X_O) * reg_root(P_A - P_T),
        "Q_PB": C_V * sg(-x - X_O) * reg_root(P_S - P_B),
        "Q_BT": C_V * sg(x - X_O) * reg_root(P_B - P_T),
    }
    q["P_throttle"] = (
        (P_S - P_A) * q["Q_PA"]
        + (P_A - P_T) * q["Q_AT"]
        + (P_S - P_B) * q["Q_PB"]
        + (P_B - P_T) * q["Q_BT"]
    )
    return q


class ValveBench(Component):
    """A servo valve between four constant pressures."""

    def __init__(self):
        super().__init__("bench")
        self.valve = self.add(ServoValve("valve", C_V, X_O, DP_SMALL, OMEGA, D))
        self.supply = self.add(PressureSource("supply", P_S))
        self.src_A = self.add(PressureSource("src_A", P_A))
        self.src_B = self.add(PressureSource("src_B", P_B))
        self.tank = self.add(Tank("tank", P_T))
        self.connect(self.supply.port, self.valve.P)
        self.connect(self.tank.port, self.valve.T)
        self.connect(self.src_A.port, self.valve.A)
        self.connect(self.src_B.port, self.valve.B)


@pytest.mark.parametrize("u", [0.3, -0.4, 0.0, 0.005])
def test_valve_flows_at_fixed_pressures_and_opening(u):
    model = bs.Model(ValveBench()).prescribe("valve.u", Constant(u))
    res = bs.build(model, 0.01, output_step=0.005, init="steady").run()
    assert res["valve.x_V"] == pytest.approx(np.full(3, u), abs=1e-12)
    hand = hand_flows(u)
    for key in ("Q_PA", "Q_AT", "Q_PB", "Q_BT", "P_throttle"):
        np.testing.assert_allclose(res[f"valve.{key}"], hand[key], rtol=1e-10, atol=1e-15)
    # Port flows: the supply delivers Q_PA + Q_PB, the tank takes Q_AT + Q_BT, the
    # sources at A and B take what the valve sends there.
    np.testing.assert_allclose(res["supply.Q"], hand["Q_PA"] + hand["Q_PB"], rtol=1e-10)
    np.testing.assert_allclose(res["tank.Q"], hand["Q_AT"] + hand["Q_BT"], rtol=1e-10)
    np.testing.assert_allclose(res["src_A.Q"], -(hand["Q_PA"] - hand["Q_AT"]), rtol=1e-10)
    np.testing.assert_allclose(res["src_B.Q"], -(hand["Q_PB"] - hand["Q_BT"]), rtol=1e-10)
    # Power balance: what the four boundaries deliver is throttled.
    delivered = res["supply.P"] + res["src_A.P"] + res["src_B.P"] - res["tank.P"]
    np.testing.assert_allclose(delivered, hand["P_throttle"], rtol=1e-9)


def test_valve_flow_magnitude_by_hand():
    # Fully open: Q_PA ~ c_V*1.01*sqrt(120e5) (reg_root is ~sqrt far from 0).
    q = hand_flows(1.0)["Q_PA"]
    assert q == pytest.approx(8.9e-8 * 1.01 * math.sqrt(120e5), rel=1e-8)


def test_spool_step_response_matches_second_order_closed_form():
    u0, t1 = 0.5, 0.01
    model = bs.Model(ValveBench()).prescribe("valve.u", Step(u0, start_time=t1))
    res = bs.build(model, 0.03, output_step=1e-4, rtol=1e-10, atol=1e-12).run()
    tau = np.clip(res.time - t1, 0.0, None)
    wd = OMEGA * math.sqrt(1 - D**2)
    x = u0 * (
        1
        - np.exp(-D * OMEGA * tau) * (np.cos(wd * tau) + D / math.sqrt(1 - D**2) * np.sin(wd * tau))
    )
    np.testing.assert_allclose(res["valve.x_V"], x, atol=1e-8)
    v = u0 * OMEGA**2 / wd * np.exp(-D * OMEGA * tau) * np.sin(wd * tau)
    np.testing.assert_allclose(res["valve.w_V"], v, atol=1e-5)


# -- cylinder --------------------------------------------------------------------------

A_P, ALPHA, STROKE, V_0A, V_0B, E_MAX = 7.6e-4, 0.5, 0.8, 1e-4, 1e-4, 1.7e9
V_VOL, P0 = 1e-4, 50e5


class PumpingRig(Component):
    """The rod is moved along a given path; chamber A pumps into a closed volume."""

    def __init__(self, C_Li: float = 0.0):
        super().__init__("rig")
        self.cyl = self.add(
            DifferentialCylinder("cyl", A_P, ALPHA, STROKE, V_0A, V_0B, E_MAX, C_Li)
        )
        self.volume = self.add(FixedVolume("volume", V_VOL, E_MAX, p_start=P0, fixed=True))
        self.tank = self.add(Tank("tank", P_T))
        self.drive = self.add(ForceSource("drive"))
        self.connect(self.cyl.A, self.volume.port)
        self.connect(self.cyl.B, self.tank.port)
        self.connect(self.cyl.flange, self.drive.flange)


def closed_volume_pressure(V: np.ndarray, V0: float, p0: float) -> np.ndarray:
    """Pressure of a closed oil volume compressed from V0 to V (hand derivation).

    dp/dt = -E'(p)/V dV/dt with E'(p) = E_max*(1 - exp(-a - b*p)) separates:
    int dp/E'(p) = ln(exp(a + b*p) - 1)/(b*E_max) = -ln(V) + const, hence
    exp(a + b*p) - 1 = (exp(a + b*p0) - 1)*(V0/V)**(b*E_max).
    """
    a, b = 0.4, 2e-7
    return (np.log1p(np.expm1(a + b * p0) * (V0 / V) ** (b * E_MAX)) - a) / b


def test_cylinder_pumping_into_a_fixed_volume_matches_closed_form():
    x0, dx = 0.1, 0.002
    path = Expression(lambda t: x0 - dx * (1 - ca.cos(ca.pi * t)) / 2, "into chamber A")
    model = bs.Model(PumpingRig()).prescribe("cyl.x_p", path)
    res = bs.build(model, 1.0, output_step=1e-2, rtol=1e-10, atol=1e-12).run()
    t = res.time
    x = x0 - dx * (1 - np.cos(np.pi * t)) / 2
    v = -dx * np.pi * np.sin(np.pi * t) / 2
    V = V_VOL + V_0A + A_P * x
    p = closed_volume_pressure(V, V[0], P0)
    assert p[-1] > 1.5 * P0  # a real compression
    np.testing.assert_allclose(res["cyl.p_A"], p, rtol=1e-7)
    np.testing.assert_allclose(res["volume.p"], p, rtol=1e-7)
    # Side B is held at tank pressure: the rod side pushes alpha*A_p*v to the tank.
    np.testing.assert_allclose(res["cyl.p_B"], P_T, rtol=1e-12)
    np.testing.assert_allclose(res["tank.Q"], ALPHA * A_P * v, atol=1e-12)
    np.testing.assert_allclose(res["cyl.Q_B"], -ALPHA * A_P * v, atol=1e-12)
    # Flow out of A into the volume; the volume's capacity C_h = V_vol/E'(p).
    np.testing.assert_allclose(res["cyl.Q_A"], -res["volume.port.q"], atol=1e-15)
    # Force on the rod (in +x), held by the drive.
    F = (p - ALPHA * P_T) * A_P
    np.testing.assert_allclose(res["cyl.F"], F, rtol=1e-7)
    np.testing.assert_allclose(res["drive.f"], -F, rtol=1e-7)
    # Capacities, eq. 20/21.
    E = E_MAX * (1 - np.exp(-0.4 - 2e-7 * p))
    np.testing.assert_allclose(res["cyl.C_hA"], (V_0A + A_P * x) / E, rtol=1e-7)
    np.testing.assert_allclose(res["volume.C_h"], V_VOL / E, rtol=1e-7)


def test_cylinder_leakage_and_force_at_rest():
    C_Li = 1.6e-13
    cyl = DifferentialCylinder("cyl", A_P, ALPHA, STROKE, V_0A, V_0B, E_MAX, C_Li)
    src_A = PressureSource("src_A", 150e5)
    src_B = PressureSource("src_B", 50e5)
    drive = ForceSource("drive")
    rig = Component("rig")
    for part in (cyl, src_A, src_B, drive):
        rig.add(part)
    rig.connect(cyl.A, src_A.port)
    rig.connect(cyl.B, src_B.port)
    rig.connect(cyl.flange, drive.flange)
    res = bs.build(bs.Model(rig).prescribe("cyl.x_p", Constant(0.3)), 0.1, output_step=0.05).run()
    dp = 150e5 - 50e5
    np.testing.assert_allclose(res["cyl.Q_Li"], -C_Li * dp, rtol=1e-10)  # flows A -> B
    np.testing.assert_allclose(res["src_A.Q"], C_Li * dp, rtol=1e-10)
    np.testing.assert_allclose(res["src_B.Q"], -C_Li * dp, rtol=1e-10)
    np.testing.assert_allclose(res["cyl.P_leakage"], C_Li * dp**2, rtol=1e-10)
    np.testing.assert_allclose(res["cyl.F"], (150e5 - ALPHA * 50e5) * A_P, rtol=1e-12)
    np.testing.assert_allclose(res["drive.f"], -(150e5 - ALPHA * 50e5) * A_P, rtol=1e-12)
    np.testing.assert_allclose(res["cyl.P_compression"], 0.0, atol=1e-9)


def test_cylinder_limits_follow_parameters():
    rig = Component("rig")
    p_lo = rig.parameter("p_lo", 1e5, unit="Pa")
    rig.add(
        DifferentialCylinder(
            "cyl", A_P, ALPHA, STROKE, V_0A, V_0B, E_MAX, 0.0, p_min=p_lo, p_max=300e5
        )
    )
    flat = flatten(bs.Model(rig))
    info = {v.name: v for v in flat.variables}
    assert info["cyl.x_p"].min == 0.0 and info["cyl.x_p"].max == "cyl.stroke"
    assert info["cyl.p_A"].min == "p_lo" and info["cyl.p_B"].max == 300e5
    assert info["cyl.p_A"].unit == "Pa"


def test_port_variables():
    port = HydraulicPort("port")
    assert port.p.kind == "potential" and port.p.unit == "Pa" and port.p.nominal == 1e7
    assert port.q.kind == "flow" and port.q.unit == "m^3/s"
