"""The code in docs/modeling.md runs as written."""

from __future__ import annotations

import re
import warnings

import numpy as np

from conftest import ROOT

ROOT = ROOT
DOC = ROOT / "docs" / "modeling.md"


def test_readme_code_runs():
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    scope: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), scope)
    res = scope["res"]
    # u = y'' + 2y' + y for G = 1/(s+1)^2; at the end y has settled at 1, so u -> 1.
    assert abs(res["u"][-1] - 1.0) < 1e-3
    assert abs(res["y"][-1] - 1.0) < 1e-3


def test_modeling_guide_code_runs():
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert len(blocks) >= 2
    scope: dict = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for block in blocks:
            exec(compile(block, str(DOC), "exec"), scope)
    # The simulator section: u = y'' + 2y' + y for the filtered step peaks between the
    # 0.5 s output points; the located extreme is at least the largest output value and
    # the limit crossings are among the dense points.
    run = scope["run"]
    peak = run.extreme("u")
    assert peak.max >= run["u"].max() and peak.min < run["u"].min()
    t, u = scope["t"], scope["y"]
    assert len(t) > len(run.time) and np.any(np.isclose(u, 1.02, atol=1e-9))
    # The servo example: Table 1 energy near the paper's 7029 J (case tolerance 3 %).
    assert abs(scope["res"]["E_in"][-1] - 7029) < 0.03 * 7029
    # The valve of the worked example against paper eq. 2 with hand numbers.
    bs = scope["bs"]
    from backsim.library.hydraulics import PressureSource, Tank
    from backsim.library.signals import Constant

    class Rig(bs.Component):
        def __init__(self):
            super().__init__("rig")
            valve = self.add(scope["Valve"]("valve"))
            supply, tank = self.add(PressureSource("s", 5e5)), self.add(Tank("t", 1e5))
            self.connect(supply.port, valve.a)
            self.connect(valve.b, tank.port)

    res = bs.simulate(bs.Model(Rig()).prescribe("valve.x_V", Constant(0.5)), 0.1, n_points=3)
    dp = 4e5
    np.testing.assert_allclose(res["valve.Q"], 1e-6 * 0.5 * dp / (dp**2 + 1e6) ** 0.25)
