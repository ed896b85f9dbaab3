"""backsim.formatting: numbers for people, written one way on the command line and in
the report."""

from __future__ import annotations

import math

import pytest

from backsim.formatting import fixed, is_noise, scale_of, significant, with_unit


@pytest.mark.parametrize(
    ("value", "digits", "text"),
    [
        (7060.987, 1, "7061.0"),
        (-0.04, 1, "0.0"),
        (-0.0, 3, "0.000"),
        (None, 1, "-"),
        (math.nan, 1, "-"),
        (math.inf, 1, "-"),
        (-1.25, 2, "-1.25"),
    ],
)
def test_fixed(value: float | None, digits: int, text: str) -> None:
    assert fixed(value, digits) == text


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (0.0, "0"),
        (-0.0, "0"),
        (1.0, "1"),
        (1.88474, "1.8847"),
        (1.8e7, "1.8000e+07"),
        (2.5e-4, "2.5000e-04"),
        (None, "-"),
        (math.nan, "-"),
    ],
)
def test_significant(value: float | None, text: str) -> None:
    assert significant(value) == text


def test_noise_is_zero_against_its_scale_only() -> None:
    energies = [7060.99, 4341.29, -4.32465e-10]
    scale = scale_of(energies)
    assert scale == 7060.99
    assert is_noise(-4.32465e-10, scale) and not is_noise(1e-3, scale)
    assert significant(-4.32465e-10, scale) == "0"
    assert fixed(-1.229e-11, 3, scale=100.0) == "0.000"
    assert significant(-4.32465e-10) == "-4.3247e-10"  # no scale: written as it is
    assert not is_noise(1e-12, 0.0) and not is_noise(1e-12, None)


def test_a_dimensionless_unit_is_not_written() -> None:
    assert with_unit("1", "1") == "1" and with_unit("1", "") == "1"
    assert with_unit("180", "bar") == "180 bar"
    assert with_unit("-", "bar") == "-"
