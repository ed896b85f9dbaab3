"""The electromechanical spindle cases (examples/electromechanical_spindle: DC motor on
an ideal source, DC motor behind an H-bridge, PMSM behind a three-phase inverter) against
an independent truth: benchmarks/peer_spindle_scipy.py, the same backward computation
derived by hand and solved with numpy and scipy only (the filters as a linear ODE, the
slide, screw, motor and inverter equations written out, the energies by Gauss-Legendre
quadrature cut at every root of the supply power).

Reached (backsim at the cases' rtol = atol = 1e-9): every energy within 1e-6 of the
peer (the regenerated energy; the others within 1e-7), the peaks within 4e-6 (the
minimum of P_el; the others within 6e-7), the current limit's violation window within
1e-9 s; at rtol = atol = 1e-12 (DC case) the energies agree to 1e-8 and the peaks to 5e-9. The
tests hold 1e-5 relative.
"""

from __future__ import annotations

import functools
import importlib.util
import math
import sys

import numpy as np
import pytest

from backsim.library.filters import FirstOrderSection, design_lowpass
from backsim.studies.case import load_case
from backsim.studies.evaluate import evaluate
from conftest import EXAMPLES, ROOT

FOLDER = EXAMPLES / "electromechanical_spindle"
CASES = {"dc": "case.toml", "dc_inverter": "inverter.toml", "pmsm": "pmsm.toml"}
#: Relative agreement held for the peaks and the energies (what is reached: docstring).
RTOL = 1e-5


def _load_peer():
    """benchmarks/peer_spindle_scipy.py as a module (benchmarks/ is not a package)."""
    path = ROOT / "benchmarks" / "peer_spindle_scipy.py"
    spec = importlib.util.spec_from_file_location("peer_spindle_scipy", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


peer = _load_peer()


@functools.cache
def refs():
    """The peer's filter solutions (shared by the three cases)."""
    return peer.filter_references()


@functools.cache
def backsim_run(name: str):
    """backsim's run of the case ``name`` (a key of CASES), interpreted."""
    return evaluate(load_case(FOLDER / CASES[name])).runs[0]


@pytest.fixture(scope="module", params=list(CASES))
def pair(request):
    """(name, backsim's run of the case, the peer's figures)."""
    name = request.param
    return name, backsim_run(name), peer.run(name, refs=refs())


def test_filter_pole_is_the_half_power_normalization():
    """|H(j*w_c)| = 1/sqrt(2) for H = (w/(s + w))^5 gives w = w_c/sqrt(2^(1/5) - 1);
    backsim's design has five first-order sections with that pole."""
    w_c = 2.0 * math.pi * 20.0
    w = peer.W_FILTER
    assert abs((w / (1j * w_c + w)) ** 5) == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-14)
    design = design_lowpass("CriticalDamping", 5, 20.0, normalized=True)
    assert len(design.sections) == 5
    for section in design.sections:
        assert isinstance(section, FirstOrderSection)
        assert section.w == pytest.approx(w, rel=1e-13)


def test_peer_filter_ode_matches_the_erlang_closed_form():
    """The peer's integrated filter states against the cascade's closed form: a unit
    step at t_k gives 1 - sum_(j<5) p_j(x), a unit ramp its integral (its velocity the
    step's, its acceleration w*p_4(x)), with x = w*(t - t_k) and p_j(x) = exp(-x)*x^j/j!
    (the Erlang distribution)."""
    w, t = peer.W_FILTER, np.array([0.13, 0.6, 1.15, 1.3, 1.55])

    def poisson(x, j):
        return np.exp(-x) * x**j / math.factorial(j)

    def step(t_k):
        x = w * np.clip(t - t_k, 0.0, None)
        return 1.0 - sum(poisson(x, j) for j in range(5)), w * poisson(x, 4)

    def ramp(t_k):
        x = w * np.clip(t - t_k, 0.0, None)
        cdf = [1.0 - sum(poisson(x, j) for j in range(m)) for m in range(1, 6)]
        return np.clip(t - t_k, 0.0, None) - sum(cdf) / w, cdf[-1], w * poisson(x, 4)

    knots = [(0.1, 0.23), (1.1, -0.23), (1.2, -0.23 / 0.2875), (1.4875, 0.23 / 0.2875)]
    x = sum(s * ramp(t_k)[0] for t_k, s in knots)
    v = sum(s * ramp(t_k)[1] for t_k, s in knots)
    a = sum(s * ramp(t_k)[2] for t_k, s in knots)
    F = 1e4 * (step(0.1)[0] - step(1.1)[0])
    dF = 1e4 * (step(0.1)[1] - step(1.1)[1])
    mo = refs().motion(t)
    np.testing.assert_allclose(mo.x, x, rtol=0.0, atol=1e-13)
    np.testing.assert_allclose(mo.v, v, rtol=0.0, atol=1e-11)
    np.testing.assert_allclose(mo.a, a, rtol=0.0, atol=1e-7)
    np.testing.assert_allclose(mo.F, F, rtol=0.0, atol=1e-8)
    np.testing.assert_allclose(mo.dF, dF, rtol=0.0, atol=1e-5)


def test_peaks_agree(pair):
    name, run, figures = pair
    for variable, (high, _, low, _) in figures["peaks"].items():
        extreme = run.result.extreme(variable)
        assert extreme.located, f"{name}: {variable}'s extremes are not located"
        # the minimum of a magnitude is 0 (at rest): compare it in its own unit
        scale = max(abs(high), abs(low))
        assert extreme.max == pytest.approx(high, rel=RTOL), f"{name}: max {variable}"
        assert extreme.min == pytest.approx(low, rel=RTOL, abs=RTOL * scale), (
            f"{name}: min {variable}"
        )


def test_energies_over_the_cycle_agree(pair):
    name, run, figures = pair
    res = run.result
    for key, value in figures["energies"].items():
        if key in ("E_kinetic", "E_magnetic"):  # stored, back to 0 at rest
            assert float(res[key][-1]) == pytest.approx(value, abs=1e-9), f"{name}: {key}"
        else:
            assert float(res[key][-1]) == pytest.approx(value, rel=RTOL), f"{name}: {key}"


def test_energies_by_phase_agree(pair):
    """The summary's books per phase: energy in, regenerated, each loss kind."""
    name, run, figures = pair
    for phase, books in figures["phases"].items():
        balance = run.phases[phase]
        scale = figures["energies"]["E_drawn"]
        assert balance.energy_in == pytest.approx(books["E_drawn"], rel=RTOL)
        assert balance.regenerated == pytest.approx(books["E_regen"], rel=RTOL, abs=1e-9)
        for kind, value in balance.losses.items():
            expected = books.get(f"E_{kind}", 0.0)  # kinetic, magnetic: stored, no flow
            assert value == pytest.approx(expected, rel=RTOL, abs=1e-9 * scale), (
                f"{name}, {phase}: {kind}"
            )


@pytest.mark.parametrize("name", ["dc_inverter", "pmsm"])
def test_current_limit_window_agrees(name):
    """The 80 A limit on i_abs is broken exactly while the peer's i_abs exceeds it."""
    from scipy.optimize import brentq

    run = backsim_run(name)
    drive = peer.VARIANTS[name][0]

    def over(t):
        return drive(refs().motion(np.atleast_1d(t)))["i_abs"] - peer.INVERTER["I_max"]

    t = np.linspace(0.0, 1.6, 16001)
    y = over(t)
    crossings = [
        brentq(lambda s: float(over(s)[0]), t[k], t[k + 1], xtol=1e-14)
        for k in np.nonzero(y[:-1] * y[1:] < 0.0)[0]
    ]
    (violation,) = [v for v in run.violations if v.bound.variable.endswith("i_abs")]
    assert [violation.t_start, violation.t_end] == pytest.approx(crossings, abs=1e-7)
    assert violation.extreme == pytest.approx(float(np.max(y)) + 80.0, rel=RTOL)
