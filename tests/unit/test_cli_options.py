"""The options the commands share: times with units, one reading for every command."""

from __future__ import annotations

import argparse

import pytest

from backsim.cli.options import seconds_argument


@pytest.mark.parametrize(
    ("text", "seconds"),
    [("10", 10.0), ("1e1", 10.0), ("0", 0.0), ("2 min", 120.0), ("500 ms", 0.5), ("1 h", 3600.0)],
)
def test_a_time_limit_takes_seconds_or_a_time_with_a_unit(text: str, seconds: float) -> None:
    assert seconds_argument(text) == pytest.approx(seconds, rel=1e-15)


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("-1", "negative"),
        ("3 kg", "[mass]"),
        ("abc", "not a number"),
        ("nan", "not a finite number"),
        ("inf", "not a finite number"),
    ],
)
def test_a_wrong_time_limit_says_what_is_wrong(text: str, says: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError, match=r"seconds|>= 0 s") as info:
        seconds_argument(text)
    assert says in str(info.value)


def test_the_command_line_reads_a_time_limit_with_a_unit() -> None:
    from backsim.cli.main import parser

    args = parser().parse_args(["optimize", "case.toml", "--time-limit", "2 min"])
    assert args.time_limit == 120.0
    args = parser().parse_args(["sweep", "case.toml", "--time-limit", "90"])
    assert args.time_limit == 90.0
