"""The composed servo drive equals the flat one (paper eqs. 12-24) on the case's duty cycle.

Independent truth: :class:`FlatServoDrive` writes the paper's equations by hand as one
list; :class:`ServoDrive` gets the same equations only through components and
connections. Both are run backward with the same prescriptions and parameters.
"""

from __future__ import annotations

import numpy as np
import pytest

import backsim as bs
from backsim.compiler.flatten import flatten
from backsim.library.servo import COMMON, TABLE_1, TABLE_2, FlatServoDrive
from backsim.library.servo_composed import ServoDrive
from backsim.library.signals import Filter, PiecewiseLinear, Step, Sum

T_END, STEP = 1.6, 1e-3
# rtol/atol (atol on states scaled by their nominal values). The computed input u is an
# algebraic variable, so its accuracy follows the integrator's tolerance loosely: at
# rtol=1e-6 both models miss u by ~1e-2 (relative to its range) just before the valve-edge
# events, while rtol=1e-7, atol=1e-7 resolves it; tighter settings currently fail for the
# flat model too (IDACalcIC after the event near t = 1.2 s).
TOLERANCES = {"rtol": 1e-7, "atol": 1e-7}
COMPARED = ("u", "x_V", "p_A", "p_B", "E_in")
ENERGIES = (
    "E_in",
    "E_mech",
    "E_friction",
    "E_throttle",
    "E_leakage",
    "E_tank",
    "E_compression",
    "E_kinetic",
)


def duty_cycle(model: bs.Model) -> bs.Model:
    ref = Filter(
        PiecewiseLinear((0.0, 0.1, 1.1, 1.2, 1.4875, 1.6), (0.0, 0.0, 0.23, 0.23, 0.0, 0.0)),
        order=5,
        f_cut=20,
    )
    load = Filter(Sum(Step(1e4, start_time=0.1), Step(-1e4, start_time=1.1)), order=5, f_cut=20)
    return model.prescribe("F_ext", load).prescribe("x_p", ref)


@pytest.fixture(scope="module")
def simulators() -> dict[str, bs.Simulator]:
    out = {}
    for name, cls in (("flat", FlatServoDrive), ("composed", ServoDrive)):
        out[name] = bs.build(duty_cycle(bs.Model(cls())), T_END, output_step=STEP, **TOLERANCES)
    return out


@pytest.fixture(scope="module")
def results(simulators) -> dict[tuple[str, str], bs.Result]:
    return {
        (name, label): sim.run(parameters=table)
        for name, sim in simulators.items()
        for label, table in (("table1", TABLE_1), ("table2", TABLE_2))
    }


def on_grid(res: bs.Result) -> np.ndarray:
    """Indices of the regular output grid (event times differ by ~1e-9 s between runs and
    are left out; at a source discontinuity the left value is taken)."""
    grid = np.round(np.arange(round(T_END / STEP) + 1) * STEP, 9)
    times, first = np.unique(np.round(res.time, 9), return_index=True)
    idx = first[np.isin(times, grid)]
    assert len(idx) == len(grid)
    return idx


def relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| relative to the range max |a| of the signal."""
    return float(np.max(np.abs(a - b)) / np.max(np.abs(a)))


def test_same_parameters_by_name(simulators):
    flat, composed = simulators["flat"].parameters(), simulators["composed"].parameters()
    assert flat == composed
    assert flat == {**COMMON, **TABLE_1}


@pytest.mark.parametrize("label", ["table1", "table2"])
def test_duty_cycle_flat_and_composed_agree(results, label):
    flat, comp = results["flat", label], results["composed", label]
    assert flat.complete and comp.complete
    i, j = on_grid(flat), on_grid(comp)
    np.testing.assert_allclose(flat.time[i], comp.time[j], rtol=0, atol=1e-12)
    diffs = {k: relative_difference(flat[k][i], comp[k][j]) for k in COMPARED}
    assert max(diffs.values()) < 1e-6, diffs
    # Every energy flow agrees too.
    for k in ENERGIES:
        assert relative_difference(flat[k][i], comp[k][j]) < 1e-6, k
    # The same valve-edge events, at the same times.
    assert len(flat.events) == len(comp.events)
    for (ta, _), (tb, _) in zip(flat.events, comp.events):
        assert ta == pytest.approx(tb, abs=1e-6)


def test_case_energy_and_balance(results):
    comp = results["composed", "table1"]
    # The case page: about 7061 J from the supply for Table 1.
    assert comp["E_in"][-1] == pytest.approx(7061.0, rel=1e-3)
    assert results["composed", "table2"]["E_in"][-1] < 0.7 * comp["E_in"][-1]
    # E_in = sum of the other energies, to the integrator's tolerance.
    for label in ("table1", "table2"):
        r = results["composed", label]
        rest = sum(r[k] for k in ENERGIES[1:])
        np.testing.assert_allclose(r["E_in"], rest, atol=1e-4 * r["E_in"][-1])


def test_composed_exposes_the_flat_names(results):
    flat, comp = results["flat", "table1"], results["composed", "table1"]
    names = [
        "u", "F_ext", "x_p", "v_p", "p_A", "p_B", "x_V", "w_V", "Q_A", "Q_B", "Q_S", "Q_T",
        "Q_Li", "F_f", "C_hA", "C_hB", "P_throttle", *ENERGIES,
    ]  # fmt: skip
    for name in names:
        assert name in flat and name in comp, name
    # The component variables are there as well, equal to their top-level aliases.
    np.testing.assert_array_equal(comp["cylinder.p_A"], comp["p_A"])
    np.testing.assert_array_equal(comp["valve.x_V"], comp["x_V"])
    np.testing.assert_array_equal(comp["supply.Q"], comp["Q_S"])


def test_limits_follow_the_shared_parameters():
    info = {v.name: v for v in flatten(bs.Model(ServoDrive())).variables}
    for name in ("cylinder.p_A", "cylinder.p_B", "p_A", "p_B"):
        assert (info[name].min, info[name].max) == ("p_T", "p_S"), name
    assert (info["cylinder.x_p"].min, info["cylinder.x_p"].max) == (0.0, "s")
    assert (info["valve.x_V"].min, info["valve.x_V"].max) == (-1.0, 1.0)


def test_constructor_overrides_and_refuses_unknown_names():
    drive = ServoDrive(**TABLE_2)
    assert drive.find("A_p").value == TABLE_2["A_p"]  # type: ignore[union-attr]
    assert drive.cylinder.A_p is drive.find("A_p")
    with pytest.raises(ValueError, match="unknown parameters"):
        ServoDrive(A_q=1.0)
