"""What a result's columns say: units of derivatives, and the rows of a repeated time.

Hand truths: the derivative of a velocity in m/s is in m/s^2; a time that appears twice
holds the values just before and just after a jump, and the files say which is which.
"""

from __future__ import annotations

import numpy as np
import pytest

from backsim.simulate.result import Result, per_second_power
from backsim.studies.outputs import JUMP, result_frame


@pytest.mark.parametrize(
    ("unit", "k", "expected"),
    [
        ("m", 1, "m/s"),
        ("m", 2, "m/s^2"),
        ("m/s", 1, "m/s^2"),
        ("m/s^2", 3, "m/s^5"),
        ("rad/s", 1, "rad/s^2"),
        ("m^3/s", 1, "m^3/s^2"),
        ("1", 1, "1/s"),
        ("", 2, "1/s^2"),
        ("Pa", 1, "Pa/s"),
        ("N*s/m", 1, "N*s/m/s"),
        ("m^3/(s*Pa)", 1, "m^3/(s*Pa)/s"),
    ],
)
def test_a_derivative_is_in_the_unit_per_second_power(unit: str, k: int, expected: str) -> None:
    assert per_second_power(unit, k) == expected


def _result() -> Result:
    t = np.array([0.0, 0.5, 1.0, 1.0, 1.5, 2.0])
    v = np.array([0.0, 0.5, 1.0, 0.0, 0.0, 0.0])  # a jump of v at t = 1 s
    return Result(t, {"v": v, "der(v)": np.ones_like(t)}, units={"v": "m/s"})


def test_repeated_times_are_marked_before_and_after() -> None:
    res = _result()
    assert list(res.jumps) == ["", "", "before", "after", "", ""]
    assert res.unit("der(v)") == "m/s^2" and res.unit("time") == "s" and res.unit("x") == ""


def test_the_time_series_file_says_which_row_is_which() -> None:
    frame = result_frame(_result())
    assert list(frame.columns) == ["time [s]", "v [m/s]", "der(v) [m/s^2]", JUMP]
    rows = frame[frame[JUMP] != ""]
    assert list(rows["time [s]"]) == [1.0, 1.0]
    assert list(rows["v [m/s]"]) == [1.0, 0.0]  # the value before the jump, then after
