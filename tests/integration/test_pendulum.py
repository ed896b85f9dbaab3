"""Index-3 forward problem: the pendulum in Cartesian coordinates.

Truth: the minimal-coordinate equation theta'' = -(g/L) sin(theta), integrated by SciPy's
DOP853 at tolerance 1e-12; x = L sin(theta), y = -L cos(theta).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

import backsim as bs
from conftest import CartesianPendulum

L, G, M = 1.0, 9.81, 1.0
THETA0 = math.radians(40)


def Pendulum() -> CartesianPendulum:
    """Released at rest at THETA0, x and vx fixed (conftest.CartesianPendulum)."""
    return CartesianPendulum(THETA0, 0.0, L=L, g=G, m=M)


def test_pendulum_index3_matches_minimal_coordinates():
    t_end = 10.0  # about five swings
    sim = bs.build(bs.Model(Pendulum()), t_end, output_step=1e-2, rtol=1e-10, atol=1e-12)
    report = sim.compilation.report()
    assert len(report["states"]) == 2  # two degrees of freedom remain of four
    res = sim.run()
    sol = solve_ivp(
        lambda t, s: [s[1], -G / L * math.sin(s[0])],
        (0, t_end),
        [THETA0, 0.0],
        t_eval=res.time,
        rtol=1e-12,
        atol=1e-12,
        method="DOP853",
    )
    x_ref, y_ref = L * np.sin(sol.y[0]), -L * np.cos(sol.y[0])
    assert np.max(np.abs(res["x"] - x_ref)) < 1e-6
    assert np.max(np.abs(res["y"] - y_ref)) < 1e-6
    assert np.max(np.abs(res["x"] ** 2 + res["y"] ** 2 - L**2)) < 1e-8
    # Several swings: x changes sign at least 8 times.
    assert np.sum(np.diff(np.sign(res["x"])) != 0) >= 8


def test_pendulum_rerun_with_other_length():
    sim = bs.build(bs.Model(Pendulum()), 2.0, output_step=1e-2, rtol=1e-10, atol=1e-12)
    res = sim.run(parameters={"L": 2.0}, start={"x": 2.0 * math.sin(THETA0)})
    assert np.max(np.abs(res["x"] ** 2 + res["y"] ** 2 - 4.0)) < 1e-8
    # Small-angle period 2*pi*sqrt(L/g) grows with sqrt(L): first zero crossing later.
    t_cross = res.time[np.argmax(res["x"] < 0)]
    sol = solve_ivp(
        lambda t, s: [s[1], -G / 2.0 * math.sin(s[0])],
        (0, 2.0),
        [THETA0, 0],
        dense_output=True,
        rtol=1e-12,
        atol=1e-12,
    )
    grid = np.linspace(0, 2, 20001)
    t_ref = grid[np.argmax(sol.sol(grid)[0] < 0)]
    assert abs(t_cross - t_ref) < 0.011
