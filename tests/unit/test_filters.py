"""Tests of backsim.library.filters against closed forms and published coefficient tables."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backsim.library.filters import (
    HALF_POWER,
    MSL_FILTER_3DB,
    FirstOrderSection,
    SecondOrderSection,
    bessel_polynomial,
    design_lowpass,
)

KINDS = ("CriticalDamping", "Bessel", "Butterworth")
ORDERS = range(1, 9)

# Reverse Bessel polynomials theta_n(s), highest power first (standard table, e.g.
# Thomson 1949; Wikipedia "Bessel polynomial": theta_3 = s^3 + 6s^2 + 15s + 15, ...).
THETA = {
    1: [1, 1],
    2: [1, 3, 3],
    3: [1, 6, 15, 15],
    4: [1, 10, 45, 105, 105],
    5: [1, 15, 105, 420, 945, 945],
    6: [1, 21, 210, 1260, 4725, 10395, 10395],
}

# Modelica Standard Library, Modelica.Blocks.Continuous.Internal.Filter.Utilities.
# BesselBaseCoefficients (MSL 3.2/4.0): -3 dB (= 10^(-3/20)) normalized Bessel prototype
# with w_cut = 1 rad/s, as (alpha, first-order [a] of a*p + 1, second-order [(b2, b1)] of
# b2*p^2 + b1*p + 1). alpha is the factor for the unnormalized filter (p -> alpha*p).
MSL_BESSEL = {
    1: (1.002377293007601, [0.9976283451109835], []),
    2: (0.7356641785819585, [], [(0.6159132201783791, 1.359315879600889)]),
    3: (0.5704770156982642, [0.7548574865985343], [(0.4756958028827457, 0.9980615136104388)]),
    4: (
        0.4737978580281427,
        [],
        [(0.4873729247240677, 1.337564170455762), (0.3877724315741958, 0.7730405590839861)],
    ),
    5: (
        0.4126226974763408,
        [0.6645723262620757],
        [(0.4115231900614016, 1.138349926728708), (0.3234938702877912, 0.6205992985771313)],
    ),
    8: (
        0.3150267393795002,
        [],
        [
            (0.3151115975207653, 1.109403015460190),
            (0.2969344839572762, 0.9737455812222699),
            (0.2612545921889538, 0.7190394712068573),
            (0.2080523342974281, 0.3721456473047434),
        ],
    ),
}


def _sections_in_w_cut_units(d):
    """First-order poles and second-order (b2, b1) of the design, in p = s/w_cut."""
    wc = d.w_cut
    first = sorted(wc / s.w for s in d.sections if isinstance(s, FirstOrderSection))
    second = sorted(
        (wc**2 / s.a0, wc * s.a1 / s.a0) for s in d.sections if isinstance(s, SecondOrderSection)
    )
    return first, second


# -- amplitude at the cut-off ----------------------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("order", ORDERS)
def test_normalized_amplitude_at_cutoff_is_half_power(kind, order):
    d = design_lowpass(kind, order, 7.5, normalized=True)
    assert abs(d.frequency_response(7.5)) == pytest.approx(1 / math.sqrt(2), rel=1e-12)
    assert abs(d.response(0.0)) == pytest.approx(1.0, rel=1e-14)


@pytest.mark.parametrize("kind", ["CriticalDamping", "Bessel"])
@pytest.mark.parametrize("order", ORDERS)
def test_modelica_filter_level_is_minus_3_db(kind, order):
    d = design_lowpass(kind, order, 2.0, cutoff_gain=MSL_FILTER_3DB)
    assert 20 * math.log10(abs(d.frequency_response(2.0))) == pytest.approx(-3.0, abs=1e-11)


@pytest.mark.parametrize("order", ORDERS)
def test_gain_scales_the_response(order):
    d = design_lowpass("Bessel", order, 3.0, gain=2.5)
    assert d.response(0.0) == pytest.approx(2.5, rel=1e-14)
    assert abs(d.frequency_response(3.0)) == pytest.approx(2.5 * HALF_POWER, rel=1e-12)
    # H(s) = numerator / denominator(s)
    s = 1j * 17.0
    assert d.numerator() / np.polyval(d.denominator(), s) == pytest.approx(d.response(s), 1e-12)


# -- CriticalDamping -------------------------------------------------------------------


@pytest.mark.parametrize("order", ORDERS)
def test_critical_damping_poles(order):
    wc = 2 * math.pi * 20.0
    norm = design_lowpass("CriticalDamping", order, 20.0, normalized=True)
    raw = design_lowpass("CriticalDamping", order, 20.0, normalized=False)
    msl = design_lowpass("CriticalDamping", order, 20.0, cutoff_gain=MSL_FILTER_3DB)
    for d, w in [
        (norm, wc / math.sqrt(2 ** (1 / order) - 1)),  # Modelica CriticalDamping block
        (raw, wc),
        (msl, wc / math.sqrt(10 ** (3 / (10 * order)) - 1)),  # Internal.Filter.base
    ]:
        assert len(d.sections) == order
        assert all(isinstance(s, FirstOrderSection) for s in d.sections)
        assert [s.w for s in d.sections] == pytest.approx([w] * order, rel=1e-14)
    # unnormalized: |H(j w_cut)| = 2^(-n/2)
    assert abs(raw.frequency_response(20.0)) == pytest.approx(2 ** (-order / 2), rel=1e-12)


def test_critical_damping_second_order_denominator():
    d = design_lowpass("CriticalDamping", 2, 5 / (2 * math.pi), normalized=False)
    np.testing.assert_allclose(d.denominator(), [1.0, 10.0, 25.0], rtol=1e-14)
    assert d.numerator() == pytest.approx(25.0, rel=1e-14)


# -- Butterworth -----------------------------------------------------------------------


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("normalized", [True, False])
def test_butterworth_poles_on_circle(order, normalized):
    d = design_lowpass("Butterworth", order, 4.0, normalized=normalized)
    wc = 2 * math.pi * 4.0
    p = d.poles()
    assert len(p) == order
    np.testing.assert_allclose(np.abs(p), wc, rtol=1e-13)
    assert np.all(p.real < 0)
    # angles pi/2 + (2k-1)*pi/(2n), k = 1..n
    ang = np.sort(np.mod(np.angle(p), 2 * math.pi))
    expected = np.sort(math.pi / 2 + (2 * np.arange(1, order + 1) - 1) * math.pi / (2 * order))
    np.testing.assert_allclose(ang, expected, atol=1e-12)
    # maximally flat: |H|^2 = 1/(1 + (f/f_cut)^(2n))
    f = np.array([0.3, 1.0, 4.0, 9.0, 40.0])
    np.testing.assert_allclose(
        np.abs(d.frequency_response(f)) ** 2, 1 / (1 + (f / 4.0) ** (2 * order)), rtol=1e-11
    )


def test_butterworth_known_denominators():
    # normalized Butterworth polynomials (w_cut = 1): n = 2, 3, 4
    table = {
        2: [1, math.sqrt(2), 1],
        3: [1, 2, 2, 1],
        4: [1, 2.613125929752753, 3.414213562373095, 2.613125929752753, 1],
    }
    for n, den in table.items():
        d = design_lowpass("Butterworth", n, 1 / (2 * math.pi))
        np.testing.assert_allclose(d.denominator(), den, rtol=1e-13)


# -- Bessel ----------------------------------------------------------------------------


def test_bessel_polynomial_table():
    for n, coeffs in THETA.items():
        assert bessel_polynomial(n) == coeffs


@pytest.mark.parametrize("order", sorted(THETA))
def test_unnormalized_bessel_is_theta_n(order):
    # H(s) = theta_n(0)/theta_n(s/w_cut): monic denominator sum_k c_k s^k w_cut^(n-k)
    f_cut = 3.0
    wc = 2 * math.pi * f_cut
    d = design_lowpass("Bessel", order, f_cut, normalized=False)
    c = np.array(THETA[order], dtype=float)
    expected = c * wc ** np.arange(order + 1)
    np.testing.assert_allclose(d.denominator(), expected, rtol=1e-11)
    # group delay at DC = 1/w_cut (Bessel filters are delay-normalized)
    assert -np.sum((1 / d.poles()).real) == pytest.approx(1 / wc, rel=1e-12)


@pytest.mark.parametrize("order", sorted(MSL_BESSEL))
def test_bessel_matches_modelica_table(order):
    alpha, first, second = MSL_BESSEL[order]
    d = design_lowpass("Bessel", order, 1.0, normalized=True, cutoff_gain=MSL_FILTER_3DB)
    got_first, got_second = _sections_in_w_cut_units(d)
    np.testing.assert_allclose(got_first, sorted(first), rtol=1e-12)
    np.testing.assert_allclose(np.array(got_second).ravel(), np.ravel(sorted(second)), rtol=1e-12)
    # unnormalized = table with p -> alpha*p
    u = design_lowpass("Bessel", order, 1.0, normalized=False)
    u_first, u_second = _sections_in_w_cut_units(u)
    np.testing.assert_allclose(u_first, sorted(a * alpha for a in first), rtol=1e-12)
    np.testing.assert_allclose(
        np.array(u_second).ravel(),
        np.ravel(sorted((b2 * alpha**2, b1 * alpha) for b2, b1 in second)),
        rtol=1e-12,
    )


def test_bessel_high_order_matches_modelica_table():
    # order 20, last second-order row and alpha of BesselBaseCoefficients
    d = design_lowpass("Bessel", 20, 1.0, cutoff_gain=MSL_FILTER_3DB)
    _, second = _sections_in_w_cut_units(d)
    assert second[0] == pytest.approx((0.8028211612831444e-1, 0.1265329974009533), rel=1e-10)
    u = design_lowpass("Bessel", 20, 1.0, normalized=False)
    ratio = np.sort(np.abs(u.poles())) / np.sort(np.abs(d.poles()))
    np.testing.assert_allclose(ratio, 1 / 0.1935761760416219, rtol=1e-10)


# -- structure and validation ----------------------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("order", ORDERS)
def test_sections_structure(kind, order):
    d = design_lowpass(kind, order, 1.0)
    assert sum(s.order for s in d.sections) == order == len(d.denominator()) - 1
    n_first = sum(isinstance(s, FirstOrderSection) for s in d.sections)
    assert n_first == (order if kind == "CriticalDamping" else order % 2)
    for s in d.sections:
        if isinstance(s, SecondOrderSection):
            assert 0 < s.zeta < 1 and s.a0 > 0
        else:
            assert s.w > 0
    assert np.all(d.poles().real < 0)
    # every pole is a root of the denominator (relative to the size of its terms)
    den = d.denominator()
    for p in d.poles():
        assert abs(np.polyval(den, p)) <= 1e-12 * np.polyval(np.abs(den), abs(p))


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"kind": "Chebyshev", "order": 2, "f_cut": 1.0}, "kind"),
        ({"kind": "Bessel", "order": 0, "f_cut": 1.0}, "order"),
        ({"kind": "Bessel", "order": 2.5, "f_cut": 1.0}, "order"),
        ({"kind": "Bessel", "order": True, "f_cut": 1.0}, "order"),
        ({"kind": "Bessel", "order": 2, "f_cut": 0.0}, "f_cut"),
        ({"kind": "Bessel", "order": 2, "f_cut": float("nan")}, "f_cut"),
        ({"kind": "Bessel", "order": 2, "f_cut": "1"}, "f_cut"),
        ({"kind": "Bessel", "order": 2, "f_cut": 1.0, "gain": float("inf")}, "gain"),
        ({"kind": "Bessel", "order": 2, "f_cut": 1.0, "normalized": "yes"}, "normalized"),
        ({"kind": "Bessel", "order": 2, "f_cut": 1.0, "cutoff_gain": 1.0}, "cutoff_gain"),
    ],
)
def test_bad_arguments(kwargs, word):
    with pytest.raises(ValueError, match=word):
        design_lowpass(**kwargs)


def test_kind_is_case_insensitive():
    assert design_lowpass("butterworth", 3, 1.0).kind == "Butterworth"


# -- quantities ------------------------------------------------------------------------


@pytest.mark.parametrize("f_cut", ["1 kHz", "1000 Hz", "1000/s"])
def test_f_cut_takes_a_quantity(f_cut):
    from backsim.units import registry

    number = design_lowpass("Bessel", 4, 1000.0)
    for given in (f_cut, 1.0 * registry().kHz):
        d = design_lowpass("Bessel", 4, given)
        assert d.f_cut == 1000.0
        assert d.sections == number.sections  # the same numbers, not just close ones


@pytest.mark.parametrize(
    ("f_cut", "words"),
    [
        ("20 m", ("f_cut", "'20 m'", "[length]", "Hz")),
        ("125.66 rad/s", ("f_cut", "'125.66 rad/s'", "Hz and rad/s differ by 2*pi")),
        ("-20 Hz", ("f_cut must be > 0 Hz", "-20.0")),
    ],
)
def test_f_cut_of_another_dimension_is_refused(f_cut, words):
    from backsim.model.errors import ModelError

    with pytest.raises(ModelError) as err:
        design_lowpass("Butterworth", 2, f_cut)
    for word in words:
        assert word in str(err.value)
