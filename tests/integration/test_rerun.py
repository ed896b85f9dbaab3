"""A second run with other parameters does no symbolic work and no compilation."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import backsim as bs
from backsim.library.signals import Filter, Step


class FirstOrder(bs.Component):
    def __init__(self):
        super().__init__("lag")
        self.tau = self.parameter("tau", 0.5, unit="s")
        self.u = self.input("u")
        self.y = self.output("y")
        self.equations(self.tau * bs.der(self.y) + self.y == self.u)


def test_rerun_builds_nothing(monkeypatch):
    ref = Filter(Step(1.0, start_time=0.1), order=2, f_cut=2.0)
    sim = bs.build(bs.Model(FirstOrder()).prescribe("y", ref), 2.0, output_step=1e-2)
    first = sim.run()

    def forbidden(*args, **kwargs):
        raise AssertionError("symbolic work or compilation during a re-run")

    monkeypatch.setattr(ca.Function, "map", forbidden)
    for name in (
        "Function",
        "integrator",
        "jacobian",
        "substitute",
        "substitute_inplace",
        "interpolant",
        "rootfinder",
        "nlpsol",
    ):
        monkeypatch.setattr(ca, name, forbidden)
    monkeypatch.setattr(ca.SX, "sym", staticmethod(forbidden))
    second = sim.run(parameters={"tau": 0.25})
    # u = tau*y' + y: the inverse depends on tau linearly (hand derivation).
    np.testing.assert_allclose(
        second["u"] - second["y"], 0.5 * (first["u"] - first["y"]), atol=1e-8
    )
    assert second.parameters["tau"] == 0.25


def test_unknown_parameter_name_is_refused():
    sim = bs.build(bs.Model(FirstOrder()).prescribe("u", Step(1.0)), 1.0)
    with pytest.raises(KeyError, match="did you mean tau"):
        sim.run(parameters={"tua": 1.0})
