"""The canonical electromechanical case (examples/electromechanical_spindle/case.toml):
the library build against the same drive written as flat equations by hand, its energy
balance, and hand-derived checks of its operating points."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from backsim.studies.case import load_case
from backsim.studies.evaluate import evaluate
from conftest import ROOT

CASE = ROOT / "examples" / "electromechanical_spindle" / "case.toml"
FLAT = Path(__file__).parent / "models" / "flat_spindle.py"

#: Variables both builds have under the same name.
COMPARED = ("u", "i", "w", "x", "v", "F_f", "P_el", "E_el", "E_drawn", "E_regen")
ENERGIES = ("E_copper", "E_friction", "E_mech", "E_kinetic", "E_magnetic")

R, K, LEAD, M = 0.5, 0.2, 0.01, 50.0


def flat_case(tmp_path: Path, text: str | None = None) -> Path:
    """The canonical case with the flat model in place of the library build."""
    (tmp_path / FLAT.name).write_text(FLAT.read_text())
    text = (text or CASE.read_text()).replace('file = "spindle.py"', f'file = "{FLAT.name}"')
    text = text.replace('name = "DCSpindle"', 'name = "FlatSpindle"')
    path = tmp_path / "flat.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("spindle")
    library = evaluate(load_case(CASE)).runs[0]
    flat = evaluate(load_case(flat_case(tmp))).runs[0]
    return library, flat


def test_library_build_agrees_with_the_flat_equations(runs):
    library, flat = runs
    a, b = library.result, flat.result
    np.testing.assert_allclose(a.time, b.time, rtol=0.0, atol=1e-9)  # events located alike
    for name in COMPARED + ENERGIES:
        scale = max(float(np.max(np.abs(b[name]))), 1e-12)
        gap = float(np.max(np.abs(a[name] - b[name]))) / scale
        assert gap < 1e-6, f"{name}: library and flat builds differ by {gap:.2e} of its peak"
    for phase, balance in library.phases.items():
        other = flat.phases[phase]
        assert balance.energy_in == pytest.approx(other.energy_in, rel=1e-6, abs=1e-6)
        for kind, value in balance.losses.items():
            assert value == pytest.approx(other.losses[kind], rel=1e-6, abs=1e-6)


def test_energy_balance_closes(runs):
    library, _ = runs
    res = library.result
    stored = res["E_kinetic"] + res["E_magnetic"]
    booked = res["E_copper"] + res["E_friction"] + res["E_mech"] + stored
    scale = float(res["E_drawn"][-1])
    assert np.max(np.abs(res["E_el"] - booked)) < 1e-3 * scale  # 0.1 % of the energy drawn
    assert res["E_el"][-1] == pytest.approx(res["E_drawn"][-1] - res["E_regen"][-1], rel=1e-9)
    assert res["E_regen"][-1] > 0.0  # the slide brakes into the source on the return


def test_operating_points_by_hand(runs):
    """At the middle of the working stroke (0.6 s) the slide moves at the reference's
    0.23 m/s against 10 kN, steadily: the torque and the voltage follow by hand."""
    library, _ = runs
    res = library.result
    j = int(np.argmin(np.abs(res.time - 0.6)))
    v = res["v"][j]
    assert v == pytest.approx(0.23, rel=1e-3)
    S = 2.0 / math.pi * math.atan(800.0 * v)
    F_f = 1000.0 * v + S * (100.0 + 100.0 * math.exp(-v * S / 0.01))
    i = (10e3 + F_f) * LEAD / (2.0 * math.pi) / K  # steady: inertia forces vanish
    w = 2.0 * math.pi * v / LEAD
    assert res["i"][j] == pytest.approx(i, rel=1e-4)
    assert res["w"][j] == pytest.approx(w, rel=1e-4)
    assert res["u"][j] == pytest.approx(R * i + K * w, rel=1e-4)


def test_result_does_not_depend_on_output_step_or_tolerance(tmp_path):
    """The energies and the peaks at a 20 ms output step and rtol 1e-11 equal those of
    the case's 1 ms and 1e-9, within the looser tolerance. (Not the times of the peaks:
    the voltage has two maxima 1e-4 V apart, at 0.23 s and 1.06 s.)"""
    base = evaluate(load_case(CASE)).runs[0]
    text = CASE.read_text()
    text = text.replace('output_step = "1 ms"', 'output_step = "20 ms"')
    text = text.replace("rtol = 1e-9\natol = 1e-9", "rtol = 1e-11\natol = 1e-11")
    (tmp_path / "spindle.py").write_text((CASE.parent / "spindle.py").read_text())
    (tmp_path / "case.toml").write_text(text)
    fine = evaluate(load_case(tmp_path / "case.toml")).runs[0]
    # The case's rtol 1e-9 holds each step, not the sum over 6 kJ: abs, not rel.
    scale = float(fine.result["E_drawn"][-1])
    for phase, balance in base.phases.items():
        assert fine.phases[phase].energy_in == pytest.approx(balance.energy_in, abs=1e-5 * scale)
    for name in ("u", "i", "P_el"):
        a, b = base.result.extreme(name), fine.result.extreme(name)
        assert a.located and b.located
        for value in ("max", "min"):
            assert getattr(b, value) == pytest.approx(getattr(a, value), rel=1e-5)


# -- the variants: an H-bridge with losses and a current limit, a PMSM ------------------

INVERTER_CASE = CASE.parent / "inverter.toml"
PMSM_CASE = CASE.parent / "pmsm.toml"
U_DC, V_T0, R_T, E_SW, F_SW, I_REF, U_REF = 150.0, 0.7, 0.01, 1e-3, 16e3, 100.0, 150.0


@pytest.fixture(scope="module")
def variants():
    return {
        name: evaluate(load_case(path)).runs[0]
        for name, path in (("inverter", INVERTER_CASE), ("pmsm", PMSM_CASE))
    }


def steady_working_point(res) -> tuple[int, float, float, float]:
    """Index of t = 0.6 s, and there the slide speed [m/s], the motor torque [N.m]
    (load, friction; no inertia forces at constant speed) and speed [rad/s]."""
    j = int(np.argmin(np.abs(res.time - 0.6)))
    v = res["v"][j]
    S = 2.0 / math.pi * math.atan(800.0 * v)
    F_f = 1000.0 * v + S * (100.0 + 100.0 * math.exp(-v * S / 0.01))
    return j, v, (10e3 + F_f) * LEAD / (2.0 * math.pi), 2.0 * math.pi * v / LEAD


@pytest.mark.parametrize("name", ["inverter", "pmsm"])
def test_variant_energy_balance_closes(variants, name):
    res = variants[name].result
    losses = ("E_copper", "E_conduction", "E_switching", "E_friction")
    booked = sum(res[k] for k in (*losses, "E_mech", "E_kinetic", "E_magnetic"))
    scale = float(res["E_drawn"][-1])
    assert np.max(np.abs(res["E_drawn"] - res["E_regen"] - booked)) < 1e-3 * scale
    balance = variants[name].total
    assert balance.regenerated == pytest.approx(float(res["E_regen"][-1]))
    assert abs(balance.unaccounted) < 1e-6 * scale


def test_h_bridge_losses_and_current_limit_by_hand(variants, runs):
    run = variants["inverter"]
    res = run.result
    j, _, tau, w = steady_working_point(res)
    i = tau / K
    assert res["i"][j] == pytest.approx(i, rel=1e-4)
    assert res["d"][j] == pytest.approx((R * i + K * w) / U_DC, rel=1e-4)
    # Two devices conduct |i| at any instant; both legs switch |i| at U_dc.
    conduction = V_T0 * 2 * i + R_T * 2 * i**2
    switching = F_SW * E_SW * (2 * i / I_REF) * (U_DC / U_REF)
    assert res["P_el"][j] == pytest.approx(res["u"][j] * i + conduction + switching, rel=1e-4)
    # The motor side is the ideal case's: same current and voltage all along.
    ideal = runs[0].result
    np.testing.assert_allclose(
        np.interp(ideal.time, res.time, res["u"]), ideal["u"], rtol=0.0, atol=1e-3
    )
    # The 80 A limit is broken while the ideal case's current is above 80 A.
    (violation,) = [v for v in run.violations if v.bound.variable.endswith("i_abs")]
    above = ideal.time[ideal["i"] > 80.0]
    assert violation.t_start == pytest.approx(above[0], abs=2e-3)
    assert violation.t_end == pytest.approx(above[-1], abs=2e-3)
    assert violation.extreme == pytest.approx(float(np.max(ideal["i"])), rel=1e-4)


def test_pmsm_working_point_by_hand(variants):
    res = variants["pmsm"].result
    j, _, tau, w = steady_working_point(res)
    p, psi, R_s, L_s = 4.0, 0.2 / 6.0, 0.25, 0.5e-3
    i_q = tau / (1.5 * p * psi)
    assert res["i_q"][j] == pytest.approx(i_q, rel=1e-4)
    assert res["w"][j] == pytest.approx(w, rel=1e-4)
    v_q, v_d = R_s * i_q + p * w * psi, -p * w * L_s * i_q
    assert res["v_abs"][j] == pytest.approx(math.hypot(v_d, v_q), rel=1e-4)
    # Copper: 3/2 R i_q^2; the inverter's three legs carry the phase amplitude i_q.
    P_ac = tau * w + 1.5 * R_s * i_q**2
    conduction = V_T0 * 6 * i_q / math.pi + R_T * 1.5 * i_q**2
    switching = F_SW * E_SW * (6 * i_q / math.pi / I_REF) * (U_DC / U_REF)
    assert res["P_el"][j] == pytest.approx(P_ac + conduction + switching, rel=1e-4)
