"""The EMF on its own: a generator turned at a given speed into a resistor."""

from __future__ import annotations

import numpy as np

import backsim as bs
from backsim.library.converters import EMF
from backsim.library.electrical import Ground, Resistor
from backsim.library.rotational import SpeedSource
from backsim.library.signals import Constant, Sine
from backsim.model import Component

K, R = 0.2, 4.0


class Generator(Component):
    """Speed source -- EMF -- resistor (the EMF's pins across it, n grounded)."""

    def __init__(self):
        super().__init__("generator")
        self.drive = self.add(SpeedSource("drive"))
        self.emf = self.add(EMF("emf", K))
        self.R = self.add(Resistor("R", R))
        self.ground = self.add(Ground("ground"))
        self.connect(self.drive.flange, self.emf.flange)
        self.connect(self.emf.p, self.R.p)
        self.connect(self.R.n, self.emf.n)
        self.connect(self.emf.n, self.ground.p)


def check_generator(res: bs.Result, w: np.ndarray) -> None:
    """v = k w; the resistor's current k w/R leaves the EMF at p (i = -k w/R); the
    shaft torque k i brakes; the drive delivers k^2 w^2/R, all of it burnt in R."""
    peak = np.max(np.abs(w))
    tol = dict(rtol=1e-9, atol=1e-12 * K**2 * peak**2 / R)
    np.testing.assert_allclose(res["emf.w"], w, rtol=1e-9, atol=1e-12 * peak)
    np.testing.assert_allclose(res["emf.v"], K * w, rtol=1e-9, atol=1e-12 * K * peak)
    np.testing.assert_allclose(res["emf.i"], -K * w / R, rtol=1e-9, atol=1e-12 * K * peak / R)
    np.testing.assert_allclose(res["emf.tau"], -(K**2) * w / R, rtol=1e-9, atol=1e-12 * peak)
    np.testing.assert_allclose(res["drive.tau"], K**2 * w / R, rtol=1e-9, atol=1e-12 * peak)
    np.testing.assert_allclose(res["drive.P"], K**2 * w**2 / R, **tol)
    np.testing.assert_allclose(res["R.P_loss"], res["drive.P"], **tol)


def test_emf_at_a_constant_speed():
    w = 150.0
    res = bs.build(bs.Model(Generator()).prescribe("drive.w", Constant(w)), 0.1).run()
    check_generator(res, np.full_like(res.time, w))


def test_emf_at_a_reversing_speed():
    # The EMF has no inductance: v follows w at once, both ways.
    res = bs.build(
        bs.Model(Generator()).prescribe("drive.w", Sine(100.0, 3.0)),
        1.0,
        output_step=1e-2,
        rtol=1e-11,
        atol=1e-12,
    ).run()
    check_generator(res, 100.0 * np.sin(2 * np.pi * 3.0 * res.time))
