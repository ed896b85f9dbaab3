"""Paper section 3.2: the inverse of G(s) = 1/(s^2 + 2s + 1), backward and forward.

The output y is prescribed as a unit step through the filter 25/(s^2 + 10s + 25); the
backward simulation computes the input u that produces it. Feeding that u into a forward
simulation of the same block reproduces the filtered reference (the paper's Fig. 4).

Run:  python examples/paper_linear_inverse.py  [--out DIR]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import backsim as bs
from backsim.library.blocks import TransferFunction
from backsim.library.signals import Filter, Spline, Step

T_STEP, T_END = 0.5, 4.0


def main(out: Path) -> float:
    plant = TransferFunction("G", b=[1.0], a=[1.0, 2.0, 1.0])
    # 25/(s^2+10s+25): critical damping, order 2, w = 5 rad/s per section, not normalized.
    reference = Filter(
        Step(1.0, start_time=T_STEP), order=2, f_cut=5 / (2 * math.pi), normalized=False
    )
    backward = bs.Model(plant).prescribe("y", reference)
    sim = bs.build(backward, T_END, output_step=1e-3, rtol=1e-10, atol=1e-12)
    res = sim.run()

    # Closed form (eqs. 9-11): u = y'' + 2y' + y = 1 + e^{-5s}(24 - 80s), s = t - T_STEP.
    t = res.time
    s = t - T_STEP
    after = np.flatnonzero(t >= T_STEP)[1:]  # after the right limit at the step
    u_exact = 1 + np.exp(-5 * s[after]) * (24 - 80 * s[after])
    err_u = float(np.max(np.abs(res["u"][after] - u_exact)))

    forward = bs.Model(TransferFunction("G", b=[1.0], a=[1.0, 2.0, 1.0])).prescribe(
        "u", Spline.from_result(res, "u")
    )
    fwd = bs.simulate(forward, T_END, output_step=1e-3, rtol=1e-10, atol=1e-12, init="start")
    err_y = float(np.max(np.abs(fwd["y"] - res["y"])))

    print(f"build {sim.build_s * 1e3:.1f} ms, backward run {res.simulate_s * 1e3:.1f} ms")
    print(f"max |u - closed form (eqs. 9-11)| = {err_u:.2e}")
    print(f"max |y forward(u backward) - y reference| = {err_y:.2e}")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    ax1.plot(t, res["u"], label="u, backward simulation")
    ax1.plot(t[after], u_exact, "--", label="u, closed form (eq. 11)")
    ax1.set_ylabel("u [-]")
    ax1.legend()
    ax2.plot(t, res["y"], label="y prescribed (filtered step)")
    ax2.plot(fwd.time, fwd["y"], "--", label="y, forward simulation with backward u")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("y [-]")
    ax2.legend()
    fig.suptitle("Backward and forward simulation of G(s) = 1/(s+1)^2 (paper Fig. 4)")
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "paper_fig4_linear_inverse.png"
    fig.savefig(path, dpi=120)
    print(f"figure: {path}")
    return max(err_u, err_y)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"), help="folder for the PNG")
    main(parser.parse_args().out)
