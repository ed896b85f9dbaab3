"""DC link: the supply's energy is what the drive takes plus what the braking resistor
burns, against hand integrals of a drive current that reverses."""

from __future__ import annotations

import math

import numpy as np
import pytest

import backsim as bs
from backsim.library.electrical import CurrentSource, DCLink, Ground
from backsim.library.energy import EnergyMeter
from backsim.library.signals import Sine
from backsim.model import Component

U_DC, R_BRAKE = 48.0, 60.0
I0, I1, F = 1.0, 2.0, 2.0  # drive current I0 + I1 sin(2 pi F t), into the drive [A]


class LinkFeedingADrive(Component):
    """DC link -- a current source standing for the drive; meters for the energies."""

    def __init__(self):
        super().__init__("link")
        self.ground = self.add(Ground("ground"))
        self.dc = self.add(DCLink("dc", U_dc=U_DC, R_brake=R_BRAKE))
        self.drive = self.add(CurrentSource("drive"))
        self.connect(self.ground.p, self.dc.n)
        self.connect(self.dc.p, self.drive.p)
        self.connect(self.drive.n, self.ground.p)
        self.meters = {
            k: self.add(EnergyMeter(f"meter_{k}", nominal=10.0))
            for k in ("supply", "brake", "drive")
        }
        self.equations(
            self.meters["supply"].P == self.dc.P_supply,
            self.meters["brake"].P == self.dc.P_brake,
            # The drive absorbs v*i (its current flows p -> n): the power it takes.
            self.meters["drive"].P == -self.drive.P,
        )


def test_supply_energy_is_the_drive_energy_plus_the_braking_energy():
    periods = 2
    T = periods / F
    model = bs.Model(LinkFeedingADrive()).prescribe("drive.i", Sine(I1, F, offset=I0))
    res = bs.build(model, T, output_step=T / 100, rtol=1e-11, atol=1e-12).run()
    omega = 2 * math.pi * F
    # Per period (theta = omega t), the current is negative (regenerating) for theta in
    # (pi + a, 2 pi - a), a = asin(I0/I1), where it integrates to I0 (pi - 2a) - 2 I1 cos(a).
    a = math.asin(I0 / I1)
    returned = -(I0 * (math.pi - 2 * a) - 2 * I1 * math.cos(a))
    assert returned > 0
    drive = U_DC * periods * 2 * math.pi * I0 / omega
    brake = U_DC * periods * returned / omega
    supply = drive + brake
    assert res["meter_drive.E"][-1] == pytest.approx(drive, rel=1e-8)
    assert res["meter_brake.E"][-1] == pytest.approx(brake, rel=1e-7)
    assert res["meter_supply.E"][-1] == pytest.approx(supply, rel=1e-7)
    # The balance holds all along, to the integrator's tolerance.
    balance = res["meter_drive.E"] + res["meter_brake.E"] - res["meter_supply.E"]
    np.testing.assert_allclose(balance, 0.0, atol=1e-9 * supply)
    # The returned current beyond U_dc/R_brake = 0.8 A is beyond the resistor (d_brake > 1):
    # where -(I0 + I1 sin) > 0.8, i.e. sin(theta) < -0.9, once per period.
    b = math.asin((U_DC / R_BRAKE + I0) / I1)
    windows = [v for v in res.violations() if v.variable == "dc.d_brake"]
    assert len(windows) == periods
    for k, v in enumerate(windows):
        start = (k * 2 * math.pi + math.pi + b) / omega
        end = (k * 2 * math.pi + 2 * math.pi - b) / omega
        assert (v.t_start, v.t_end) == pytest.approx((start, end), abs=1e-8)
        assert v.extreme == pytest.approx(R_BRAKE * (I1 - I0) / U_DC, rel=1e-8)
