"""Paper section 3.1: a valve run backward, Q prescribed, opening x_V computed.

The valve of paper eq. 2, ``Q = c_v * x_V * RegRoot(p_1 - p_2, dp_small)``, normally has
the opening as its input. Here the flow is prescribed (a step through a first-order
filter, as in the paper's Fig. 3) at fixed pressures, and an InverseBlockConstraints
block turns the opening into the unknown. The result is compared with eq. 3,
``x_V = Q / (c_v * RegRoot(p_1 - p_2))``.

This file is also the worked example of writing a new component (see ``Valve``).

Run:  python examples/paper_valve.py  [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import backsim as bs
from backsim.library.blocks import InverseBlockConstraints, Source
from backsim.library.signals import Constant, Filter, Step

C_V, DP_SMALL = 1e-6, 1e3  # m^3/(s*Pa^0.5), Pa
P_1, P_2 = 5e5, 1e5  # Pa


class Valve(bs.Component):
    """Turbulent valve, paper eq. 2: Q = c_v * x_V * RegRoot(p_1 - p_2, dp_small).

    Signal input ``x_V`` [-] (opening), inputs ``p1``, ``p2`` [Pa], output ``Q`` [m^3/s].
    """

    def __init__(self, name: str, c_v: float = C_V, dp_small: float = DP_SMALL):
        super().__init__(name, "turbulent valve")
        c_v_ = self.parameter("c_v", c_v, unit="m^3/(s*Pa^0.5)")
        dps = self.parameter("dp_small", dp_small, unit="Pa")
        self.x_V = self.input("x_V", unit="1", min=0.0, max=1.0)
        self.p1 = self.input("p1", unit="Pa", nominal=1e5)
        self.p2 = self.input("p2", unit="Pa", nominal=1e5)
        self.Q = self.output("Q", unit="m^3/s", nominal=1e-4)
        self.equations(
            (self.Q == c_v_ * self.x_V * bs.reg_root(self.p1 - self.p2, dps)).named("eq. 2")
        )


class ValveRig(bs.Component):
    """Paper Fig. 3: a prescribed flow, two pressures, the valve and the inversion block."""

    def __init__(self):
        super().__init__("rig")
        valve = self.add(Valve("valve"))
        flow = self.add(Source("flow", Filter(Step(1e-4, start_time=0.1), order=1, f_cut=10)))
        p1 = self.add(Source("p1", Constant(P_1), unit="Pa"))
        p2 = self.add(Source("p2", Constant(P_2), unit="Pa"))
        inverse = self.add(InverseBlockConstraints("inverse"))
        self.connect(flow.y, inverse.u1)  # the required flow ...
        self.connect(valve.Q, inverse.u2)  # ... is the valve's flow
        self.connect(inverse.y2, valve.x_V)  # and the opening becomes the unknown
        self.connect(p1.y, valve.p1)
        self.connect(p2.y, valve.p2)


def main(out: Path) -> float:
    sim = bs.build(bs.Model(ValveRig()), 1.0, output_step=1e-3)
    res = sim.run()
    dp = P_1 - P_2
    x_eq3 = res["valve.Q"] / (C_V * dp / (dp**2 + DP_SMALL**2) ** 0.25)
    rel = float(np.max(np.abs(res["valve.x_V"] - x_eq3)) / np.max(np.abs(x_eq3)))
    print(f"build {sim.build_s * 1e3:.1f} ms, backward run {res.simulate_s * 1e3:.1f} ms")
    print(f"max relative |x_V - eq. 3| = {rel:.2e}")
    print(f"final opening x_V = {res['valve.x_V'][-1]:.6f} (eq. 3: {x_eq3[-1]:.6f})")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    ax1.plot(res.time, res["valve.Q"] * 6e4, label="Q prescribed")
    ax1.set_ylabel("Q [l/min]")
    ax1.legend()
    ax2.plot(res.time, res["valve.x_V"] * 100, label="x_V, backward simulation")
    ax2.plot(res.time, x_eq3 * 100, "--", label="x_V, eq. 3")
    ax2.set_ylabel("opening [%]")
    ax2.set_xlabel("time [s]")
    ax2.legend()
    fig.suptitle("Valve run backward: opening for a prescribed flow (paper 3.1)")
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "paper_valve.png"
    fig.savefig(path, dpi=120)
    print(f"figure: {path}")
    return rel


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"), help="folder for the PNG")
    main(parser.parse_args().out)
