"""The smooth diode and switch against their closed-form characteristics."""

from __future__ import annotations

import math

import numpy as np
import pytest

import backsim as bs
from backsim.library.electrical import (
    Ground,
    Inductor,
    Resistor,
    SmoothDiode,
    SmoothSwitch,
    VoltageSource,
)
from backsim.library.signals import Constant, Sine
from backsim.model import Component, ModelError

RON, GOFF = 0.01, 1e-4


def conductance(x: np.ndarray | float) -> np.ndarray | float:
    """The blend of 1/RON and GOFF at the distance ``x`` from the switching point."""
    return GOFF + (1 / RON - GOFF) * (1 + np.tanh(x)) / 2


class DiodeAcrossSource(Component):
    """A voltage source straight across a smooth diode: the diode's voltage is given."""

    def __init__(self, V_smooth: float):
        super().__init__("across")
        self.ground = self.add(Ground("ground"))
        self.source = self.add(VoltageSource("source"))
        self.D = self.add(SmoothDiode("D", Ron=RON, Goff=GOFF, V_smooth=V_smooth))
        self.connect(self.ground.p, self.source.n)
        self.connect(self.source.p, self.D.p)
        self.connect(self.D.n, self.ground.p)


def test_smooth_diode_follows_its_characteristic():
    V_s, U = 0.02, 0.5
    model = bs.Model(DiodeAcrossSource(V_s)).prescribe("source.v", Sine(U, 50.0))
    res = bs.build(model, 0.04, output_step=1e-4, rtol=1e-10, atol=1e-12).run()
    v = U * np.sin(2 * math.pi * 50.0 * res.time)
    i = v * conductance(v / V_s)
    np.testing.assert_allclose(res["D.v"], v, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res["D.i"], i, rtol=1e-8, atol=1e-10)
    # Far from the switching point it is the ideal diode: v/Ron forward, Goff*v reverse.
    # The weight of the on conductance, (1 + tanh(x))/2, differs from 1 or 0 by about
    # exp(-2|x|): forward that is relative to 1/Ron, in reverse to Goff, i.e. 1/(Ron*Goff)
    # = 1e6 times larger.
    forward, reverse = v > 10 * V_s, v < -16 * V_s
    assert forward.any() and reverse.any()
    np.testing.assert_allclose(res["D.i"][forward], v[forward] / RON, rtol=1e-8)
    np.testing.assert_allclose(res["D.i"][reverse], GOFF * v[reverse], rtol=1e-7)
    # Passive everywhere, and no event: the characteristic is smooth.
    assert res["D.P_loss"].min() >= 0.0
    np.testing.assert_allclose(res["D.P_loss"], v * i, rtol=1e-8, atol=1e-12)
    assert res.stats["events"] == 0


T_END, R_LOAD, L_LOAD, U = 0.05, 2.0, 0.01, 12.0


class SwitchedRL(Component):
    """Source -- smooth switch -- resistor -- inductor -- ground."""

    def __init__(self):
        super().__init__("switched")
        self.ground = self.add(Ground("ground"))
        self.source = self.add(VoltageSource("source"))
        self.S = self.add(SmoothSwitch("S", Ron=RON, Goff=GOFF))
        self.R = self.add(Resistor("R", R_LOAD))
        self.L = self.add(Inductor("L", L_LOAD, fixed=True))
        self.connect(self.ground.p, self.source.n)
        self.connect(self.source.p, self.S.p)
        self.connect(self.S.n, self.R.p)
        self.connect(self.R.n, self.L.p)
        self.connect(self.L.n, self.ground.p)


@pytest.mark.parametrize("control", [1.0, 0.0, 0.5, 0.51, 0.49])
def test_smooth_switch_at_a_constant_control_is_a_resistance(control):
    # The switch is the resistance 1/G(c): an RL step response with R + 1/G.
    model = (
        bs.Model(SwitchedRL())
        .prescribe("source.v", Constant(U))
        .prescribe("S.control", Constant(control))
    )
    res = bs.build(model, T_END, output_step=1e-3, rtol=1e-11, atol=1e-13).run()
    G = conductance((control - 0.5) / 0.01)  # the default width c_smooth = 0.01
    r_total = R_LOAD + 1 / G
    t = res.time
    i = U / r_total * (1 - np.exp(-r_total * t / L_LOAD))
    np.testing.assert_allclose(res["S.i"], i, rtol=1e-7, atol=1e-9 * U / r_total)
    np.testing.assert_allclose(res["S.v"], i / G, rtol=1e-7, atol=1e-9 * U)
    if control in (0.0, 1.0):  # on and off to machine precision (x = +-50)
        assert G == pytest.approx(1 / RON if control else GOFF, rel=1e-8)


@pytest.mark.parametrize(
    "make",
    [
        lambda: SmoothDiode("D", V_smooth=0.0),
        lambda: SmoothDiode("D", Ron=10.0, Goff=0.2),
        lambda: SmoothSwitch("S", c_smooth=-0.1),
        lambda: SmoothSwitch("S", Ron=0.0),
    ],
)
def test_impossible_parameters_are_refused(make):
    with pytest.raises(ModelError):
        make()
