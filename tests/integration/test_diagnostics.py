"""Each diagnostic of issue 5 has a model that triggers it and a test on its message."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import backsim as bs
from backsim.compiler.errors import DerivativeError, StructuralError
from backsim.compiler.smoothness import NonSmoothError, NonSmoothWarning
from backsim.library.blocks import TransferFunction
from backsim.library.servo import FlatServoDrive
from backsim.library.signals import Constant, Filter, PiecewiseLinear, Step
from backsim.simulate.errors import InverseUnstableError


class Detached(bs.Component):
    """u drives x1; the output y follows its own dynamics: u cannot reach y."""

    def __init__(self):
        super().__init__("plant")
        self.u = self.input("u")
        self.y = self.output("y")
        x1 = self.variable("x1")
        self.equations(
            (bs.der(x1) == -x1 + self.u).named("actuator"),
            (bs.der(self.y) == -self.y).named("free decay of y"),
        )


def test_unreachable_output():
    model = bs.Model(Detached()).prescribe("y", Filter(Step(1.0, start_time=0.1), 2, 1.0))
    with pytest.raises(StructuralError) as err:
        bs.build(model, 1.0)
    text = str(err.value)
    assert "free decay of y" in text
    assert "The prescribed y cannot be influenced" in text
    assert "u" in err.value.variables


def test_too_short_filter():
    model = bs.Model(TransferFunction("G", b=[1.0], a=[1.0, 3.0, 3.0, 1.0])).prescribe(
        "y", Filter(Step(1.0, start_time=0.1), order=2, f_cut=1.0)
    )
    with pytest.raises(DerivativeError, match=r"y is differentiated 3 times.*supplies 2.*>= 3"):
        bs.build(model, 1.0)


class CoulombMass(bs.Component):
    """A mass with Coulomb friction sign(v), driven through an actuator lag.

    The lag puts the friction law on the differentiation path: the actuator force F is a
    state, so the force balance must be differentiated once to reach the command u.
    """

    def __init__(self, smooth: bool):
        super().__init__("slider")
        self.x = self.variable("x", unit="m", fixed=True)
        self.v = self.variable("v", unit="m/s")
        self.F = self.variable("F", unit="N")
        self.u = self.input("u", unit="N")
        m, fc = self.parameter("m", 2.0, unit="kg"), self.parameter("F_c", 10.0, unit="N")
        tau = self.parameter("tau", 0.01, unit="s")
        s = bs.smooth_sign(self.v, 800.0) if smooth else bs.sign(self.v)
        self.equations(
            bs.der(self.x) == self.v,
            (m * bs.der(self.v) == self.F - fc * s).named("friction"),
            (tau * bs.der(self.F) + self.F == self.u).named("actuator lag"),
        )


def test_coulomb_friction_on_the_differentiation_path_is_refused():
    ref = Filter(Step(0.1, start_time=0.1), order=3, f_cut=2.0)
    with pytest.raises(NonSmoothError) as err:
        bs.build(bs.Model(CoulombMass(smooth=False)).prescribe("x", ref), 1.0)
    text = str(err.value)
    assert "sign(v)" in text and "friction" in text and "smooth_sign" in text
    # The paper's arctan replacement (eq. 23) builds and runs.
    res = bs.simulate(bs.Model(CoulombMass(smooth=True)).prescribe("x", ref), 1.0)
    assert np.all(np.isfinite(res["u"]))


def test_non_minimum_phase_plant_is_refused_with_its_eigenvalue():
    plant = TransferFunction("P", b=[-1.0, 1.0], a=[1.0, 2.0, 1.0])  # (1 - s)/(s + 1)^2
    model = bs.Model(plant).prescribe("y", Filter(Step(1.0, start_time=0.1), 1, 1.0))
    with pytest.raises(InverseUnstableError) as err:
        bs.simulate(model, 2.0)
    text = str(err.value)
    assert "+1+0j" in text and "non-minimum phase from u to y" in text


def test_overlapped_valve_crossing_its_dead_band():
    drive = FlatServoDrive(x_o=0.01)  # 1 % overlap: no flow while |x_V| < 0.01
    ref = Filter(
        PiecewiseLinear([0, 0.1, 1.1, 1.2, 1.4875, 1.6], [0, 0, 0.23, 0.23, 0, 0]), 5, 20.0
    )
    model = bs.Model(drive).prescribe("F_ext", Constant(5e3)).prescribe("x_p", ref)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NonSmoothWarning)
        sim = bs.build(model, 1.6, output_step=1e-3, rtol=1e-6, atol=1e-8)
    with pytest.raises(bs.SimulationError) as err:
        sim.run()
    text = str(err.value)
    assert "ceases to exist" in text and "x_V" in text
    assert "max((x_V-x_o),0)" in text  # the switch that closed
    partial = err.value.partial
    assert partial is not None and not partial.complete
    assert 1.1 < partial.time[-1] < 1.2  # the retraction starts after 1.1 s
    assert np.all(np.isfinite(partial.table.to_numpy()))
    assert partial["x_V"][-1] == pytest.approx(0.01, abs=1e-6)  # at the dead band's edge


def test_kinks_on_the_differentiation_path_warn():
    ref = Filter(PiecewiseLinear([0, 0.1, 0.3], [0, 0, 0.046]), order=5, f_cut=20.0)
    model = bs.Model(FlatServoDrive()).prescribe("F_ext", Constant(0.0)).prescribe("x_p", ref)
    with pytest.warns(NonSmoothWarning, match=r"max\(\(x_V-x_o\),0\).*eq\. 16"):
        sim = bs.build(model, 0.3, output_step=1e-3, rtol=1e-6, atol=1e-8)
    assert any("max" in w for w in sim.compilation.report()["warnings"])
    assert math.isfinite(sim.run()["E_in"][-1])
