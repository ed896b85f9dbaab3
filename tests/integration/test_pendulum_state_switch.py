"""Index-3 pendulum in Cartesian coordinates on paths where one state set cannot serve.

(a) released at rest at 120 degrees from the downward vertical: it swings between +-120
degrees, through the horizontal (y = 0, where y cannot determine x) four times a period;
(b) started at the bottom with 1.2 times the speed 2 sqrt(g L) that just reaches the top: it
loops, through every angle, so neither x nor y serves as a state throughout.

Truth: the minimal-coordinate equation theta'' = -(g/L) sin(theta), integrated by SciPy's
DOP853 at rtol = atol = 1e-12; x = L sin(theta), y = -L cos(theta). The reference is checked
by its energy and against a looser tolerance.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import backsim as bs
from backsim.simulate import jit
from conftest import CartesianPendulum, assert_output_step_does_not_matter

L, G, M = 1.0, 9.81, 1.0
T_END = 10.0
THETA_SWING = math.radians(120)
V_LOOP = 1.2 * 2 * math.sqrt(G * L)
#: name -> (theta0 [rad], theta'0 [rad/s])
CASES = {"swing": (THETA_SWING, 0.0), "loop": (0.0, V_LOOP / L), "small": (math.radians(40), 0.0)}


def Pendulum(
    theta0: float, omega0: float, name: str = "pendulum", y_select: str = "default"
) -> CartesianPendulum:
    """The pendulum of conftest with this module's L, G, M."""
    return CartesianPendulum(theta0, omega0, name, y_select, L=L, g=G, m=M)


def pendulum_reference(
    t: np.ndarray, theta0: float, omega0: float, rtol: float = 1e-12
) -> tuple[np.ndarray, np.ndarray]:
    """theta and theta' at times ``t`` (sorted, repeats allowed)."""
    grid, back = np.unique(t, return_inverse=True)
    sol = solve_ivp(
        lambda _, s: [s[1], -G / L * math.sin(s[0])],
        (0.0, grid[-1]),
        [theta0, omega0],
        t_eval=grid,
        rtol=rtol,
        atol=rtol,
        method="DOP853",
    )
    assert sol.success, sol.message
    return sol.y[0][back], sol.y[1][back]


@pytest.mark.parametrize("case", ["swing", "loop"])
def test_reference_is_accurate(case: str):
    t = np.linspace(0.0, T_END, 2001)
    theta, omega = pendulum_reference(t, *CASES[case])
    energy = 0.5 * L**2 * omega**2 - G * L * np.cos(theta)  # per unit mass
    assert np.max(np.abs(energy - energy[0])) < 1e-9 * abs(energy[0])
    loose, _ = pendulum_reference(t, *CASES[case], rtol=1e-10)
    assert np.max(np.abs(loose - theta)) < 1e-7
    x, y = L * np.sin(theta), -L * np.cos(theta)
    if case == "swing":  # between +-120 degrees, above the horizontal on both sides
        assert abs(np.max(np.abs(theta)) - THETA_SWING) < 1e-9
        assert np.max(y) > 0.49 and np.sum(np.diff(np.sign(y)) != 0) >= 8
        assert np.sum(np.diff(np.sign(x)) != 0) >= 4
    else:  # monotonic, through 9 full turns
        assert np.all(np.diff(theta) > 0) and theta[-1] > 8 * 2 * math.pi


@functools.cache
def _run(case: str, output_step: float) -> bs.Result:
    sim = bs.build(
        bs.Model(Pendulum(*CASES[case])),
        T_END,
        output_step=output_step,
        rtol=1e-10,
        atol=1e-12,
        init="start",
    )
    assert len(sim.compilation.report()["states"]) == 2
    return sim.run()


@pytest.mark.parametrize("case", ["swing", "loop", "small"])
def test_pendulum_matches_minimal_coordinates(case: str):
    res = _run(case, 1e-2)
    assert res.complete, res.message
    assert abs(res.time[-1] - T_END) < 1e-12
    theta, _ = pendulum_reference(res.time, *CASES[case])
    x_ref, y_ref = L * np.sin(theta), -L * np.cos(theta)
    err_x, err_y = np.max(np.abs(res["x"] - x_ref)), np.max(np.abs(res["y"] - y_ref))
    assert err_x < 1e-6 and err_y < 1e-6, f"max error x {err_x:.3g}, y {err_y:.3g}"
    assert np.max(np.abs(res["x"] ** 2 + res["y"] ** 2 - L**2)) < 1e-8
    if case == "loop":  # the angle of the result itself rises through many turns
        angle = np.unwrap(np.arctan2(res["x"], -res["y"]))
        assert np.all(np.diff(angle) >= 0) and angle[-1] > 8 * 2 * math.pi


@pytest.mark.parametrize("case", ["swing", "loop"])
def test_state_switches_are_reported(case: str):
    res = _run(case, 1e-2)
    switches = res.stats.get("state_switches")
    assert switches, f"no state switches reported (stats keys: {sorted(res.stats)})"
    assert isinstance(switches, list | tuple)
    assert all(isinstance(s, Mapping) and "time" in s for s in switches), switches
    times = [float(s["time"]) for s in switches]
    assert all(0.0 <= t <= T_END for t in times) and times == sorted(times)
    # The swing passes the horizontal 4 times a period (~2.7 s): at least 4 switches in 10 s.
    assert len(times) >= 4


def test_small_swing_needs_no_state_switch():
    res = _run("small", 1e-2)
    assert res.complete, res.message
    assert not res.stats.get("state_switches")


@pytest.mark.parametrize("case", ["swing", "loop"])
def test_coarse_output_step_agrees_with_fine(case: str):
    fine, coarse = _run(case, 1e-2), _run(case, 0.5)
    assert_output_step_does_not_matter(fine, coarse, ("x", "y"), T_END, 1e-6)


@pytest.mark.skipif(jit.compiler() is None, reason="no C compiler")
def test_state_switches_in_compiled_code_match_the_interpreted_run() -> None:
    sim = bs.build(
        bs.Model(Pendulum(*CASES["loop"])),
        T_END,
        output_step=1e-2,
        rtol=1e-10,
        atol=1e-12,
        init="start",
        jit=True,
    )
    assert sim.compiled_code
    res = sim.run()
    theta, _ = pendulum_reference(res.time, *CASES["loop"])
    assert np.max(np.abs(res["x"] - L * np.sin(theta))) < 1e-6
    assert len(res.stats["state_switches"]) == len(_run("loop", 1e-2).stats["state_switches"])
    again = sim.run()  # a rerun starts from the built state set and repeats the switches
    assert np.array_equal(again["x"], res["x"])


@pytest.mark.parametrize("y_select", ["prefer", "avoid"])
def test_a_state_preference_yields_where_it_becomes_singular(y_select: str) -> None:
    # state_select is a preference for the choice, not a promise: the preferred state
    # must give way where it cannot determine the other coordinate.
    sim = bs.build(
        bs.Model(Pendulum(*CASES["swing"], y_select=y_select)),
        T_END,
        output_step=1e-2,
        rtol=1e-10,
        atol=1e-12,
        init="start",
    )
    res = sim.run()
    theta, _ = pendulum_reference(res.time, *CASES["swing"])
    assert res.complete and not res.warnings
    assert np.max(np.abs(res["x"] - L * np.sin(theta))) < 1e-6
    assert len(res.stats["state_switches"]) >= 4
