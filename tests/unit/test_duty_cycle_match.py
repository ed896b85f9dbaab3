"""Whether two cases share a duty cycle (the condition of an architecture comparison):
the same references, phases and interval, whatever the prescribed variables are called,
the order of the references or the unit their points are written in."""

from __future__ import annotations

from pathlib import Path

import pytest

from backsim.studies.architecture import (
    DutyCycleMismatch,
    case_folders,
    check_same_duty_cycle,
    duty_cycle_difference,
    load_cases,
)
from backsim.studies.case import load_case
from conftest import SERVO_CASE
from spindle_case import write_spindle_case

POSITION = "points = [[0.0, 0.0], [0.1, 0.0], [1.1, 0.23], [1.2, 0.23], [1.4875, 0.0], [1.6, 0.0]]"
#: The filter of the position reference (the load's follows another header).
FILTER_X = (
    'filter = { kind = "CriticalDamping", order = 5, f_cut = "20 Hz", normalized = true }'
    "\n\n[duty_cycle.F]"
)


def test_the_servo_and_the_spindle_share_the_duty_cycle(tmp_path: Path) -> None:
    servo, spindle = load_case(SERVO_CASE), load_case(write_spindle_case(tmp_path))
    assert [s.variable for s in servo.duty_cycle] != [s.variable for s in spindle.duty_cycle]
    assert duty_cycle_difference(servo, spindle) is None
    check_same_duty_cycle([servo, spindle, servo])


def test_points_in_another_unit_are_the_same_reference(tmp_path: Path) -> None:
    in_mm = POSITION.replace("0.23", "230")
    path = write_spindle_case(tmp_path, replace={POSITION: in_mm, 'unit = "m"': 'unit = "mm"'})
    assert duty_cycle_difference(load_case(SERVO_CASE), load_case(path)) is None


def test_the_order_of_the_references_does_not_count(tmp_path: Path) -> None:
    spindle = write_spindle_case(tmp_path)
    text = spindle.read_text(encoding="utf-8")
    start, mid = text.index("[duty_cycle.x]"), text.index("[duty_cycle.F]")
    end = text.index("[phases]")
    swapped = text[:start] + text[mid:end] + "\n" + text[start:mid] + text[end:]
    spindle.write_text(swapped, encoding="utf-8")
    case = load_case(spindle)
    assert [s.variable for s in case.duty_cycle] == ["F", "x"]
    assert duty_cycle_difference(load_case(SERVO_CASE), case) is None


CHANGES = [
    ({"[1.1, 0.23]": "[1.1, 0.25]"}, "position reference x", "values"),
    ({"[1.1, 0.23]": "[1.05, 0.23]"}, "position reference x", "times"),
    ({'"10 kN"]': '"12 kN"]'}, "load reference F", "values"),
    ({FILTER_X: FILTER_X.replace('"20 Hz"', '"25 Hz"')}, "position reference x", "filter"),
    ({FILTER_X: FILTER_X.replace("order = 5", "order = 6")}, "position reference x", "filter"),
    ({"end = 1.2, label": "end = 1.1, label"}, "phases", "working 0-1.1 s"),
    ({'t_end = "1.6 s"': 't_end = "1.7 s"'}, "simulates 0-1.7 s", "the other 0-1.6 s"),
    (
        {
            "[duty_cycle.F]": "[duty_cycle.u]\nvalue = 0\n\n[duty_cycle.F]",
            'free = ["u"]': "free = []",
        },
        "prescribes 3 references",
        "the other 2",
    ),
]


@pytest.mark.parametrize(("replace", "what", "how"), CHANGES)
def test_a_changed_duty_cycle_is_refused(
    tmp_path: Path, replace: dict[str, str], what: str, how: str
) -> None:
    changed = write_spindle_case(tmp_path, replace=replace)
    with pytest.raises(DutyCycleMismatch) as info:
        load_cases([SERVO_CASE, changed])
    text = str(info.value)
    assert text.startswith(f"{changed}: its duty cycle is not the one of {SERVO_CASE}")
    assert what in text and how in text, text
    assert info.value.path == str(changed) and info.value.other == str(SERVO_CASE)


def test_case_folders_are_the_file_names_else_the_folder_names(tmp_path: Path) -> None:
    a = load_case(write_spindle_case(tmp_path / "a", "case.toml"))
    b = load_case(write_spindle_case(tmp_path / "b", "other.toml"))
    assert case_folders([a, b]) == ("case", "other")
    c = load_case(write_spindle_case(tmp_path / "c", "case.toml"))
    assert case_folders([a, c]) == ("a", "c")  # the same file names: their folders
    assert case_folders([a, a]) == ("case1", "case2")
