"""What a case shows by default, read from its model (``[figures]`` keys left out), and
the ``[report]`` keys of the architecture comparison (``regenerated``, ``power_in``)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from backsim.studies.case import CaseError, load_case
from conftest import SERVO_CASE
from spindle_case import write_spindle_case

SERVO_LOSSES = ("E_friction", "E_throttle", "E_leakage", "E_tank", "E_compression", "E_kinetic")


def servo_without(tmp_path: Path, *sections: str, add: str = "") -> Path:
    """The servo case without the tables ``sections`` (each up to the next table), plus
    ``add`` at the end."""
    text = SERVO_CASE.read_text(encoding="utf-8")
    for header in sections:
        start = text.index(f"\n{header}\n")
        end = text.index("\n[", start + 1)
        text = text[:start] + text[end:]
    path = tmp_path / "servo.toml"
    path.write_text(text + add, encoding="utf-8")
    return path


def test_a_motor_case_without_figures_takes_them_from_its_model(tmp_path: Path) -> None:
    case = load_case(write_spindle_case(tmp_path))
    spec = case.figures
    assert not spec.hydraulic and spec.valve is None and spec.pressures == ()
    assert spec.duty_cycle == ("x", "F")  # the prescribed variables
    assert spec.inputs == ("u",)  # the freed input
    assert spec.limited == ("i",)  # the case's [limits] (the model declares no min/max)
    assert spec.energies == (
        ("E_drawn",),
        ("E_mech",),
        ("E_copper",),
        ("E_friction",),
        ("E_regen",),
    )
    assert case.report.regenerated == "E_regen" and case.report.power_in == "P"


def test_the_servo_case_keeps_its_figures_and_derives_its_power() -> None:
    case = load_case(SERVO_CASE)
    spec = case.figures
    assert (spec.valve, spec.pressures) == ("x_V", ("p_A", "p_B"))
    assert spec.energies == (("E_in",), ("E_mech",), ("E_mech", "E_friction"))
    assert spec.inputs == () and spec.limited == ()  # the valve panels take their place
    # E_in is a state (der(E_in) = p_S*Q_S): its derivative is the power drawn.
    assert case.report.power_in == "der(E_in)" and case.report.regenerated is None


def test_the_servo_without_figures_shows_its_input_limits_and_meters(tmp_path: Path) -> None:
    case = load_case(servo_without(tmp_path, "[figures]"))
    spec = case.figures
    assert spec.inputs == ("u",)
    # The case's [limits] first, then the model's own min/max (the same variables).
    assert spec.limited == ("x_V", "p_A", "p_B", "x_p")
    assert spec.energies == tuple((n,) for n in ("E_in", "E_mech", *SERVO_LOSSES))


def test_the_energies_the_model_declares_are_shown_too(tmp_path: Path) -> None:
    """A report that names only the energy drawn: the model's declared flows (the
    servo's ENERGY_FLOWS) fill in the rest of the energies panel."""
    text = SERVO_CASE.read_text(encoding="utf-8")
    report = re.search(r"\n\[report\]\n(.*?)\n\n", text, re.S)
    assert report is not None
    short = text.replace(report.group(1), 'energy_in = "E_in"')
    path = tmp_path / "short.toml"
    path.write_text(short.replace("\nenergies = [", "\n# energies = ["), encoding="utf-8")
    case = load_case(path)
    assert case.report.losses == {} and case.report.energy_mech is None
    assert case.figures.energies == tuple((n,) for n in ("E_in", "E_mech", *SERVO_LOSSES))


def test_figure_keys_for_inputs_and_limited_variables(tmp_path: Path) -> None:
    path = write_spindle_case(
        tmp_path,
        replace={"[simulation]": '[figures]\ninputs = []\nlimited = ["x"]\n\n[simulation]'},
    )
    spec = load_case(path).figures
    assert spec.inputs == () and spec.limited == ("x",)
    assert spec.duty_cycle == ("x", "F")  # the keys left out: from the model


@pytest.mark.parametrize(
    ("old", "new", "key", "words"),
    [
        ('power_in = "P"', 'power_in = "E_mech"', "report.power_in", "not a power"),
        ('power_in = "P"', 'power_in = "nope"', "report.power_in", "nope"),
        ('regenerated = "E_regen"', 'regenerated = "P"', "report.regenerated", "not an energy"),
        (
            "[simulation]",
            '[figures]\nlimited = ["nope"]\n\n[simulation]',
            "figures.limited",
            "nope",
        ),
        ("[simulation]", "[figures]\ninputs = 1\n\n[simulation]", "figures.inputs", ""),
    ],
)
def test_mistakes_in_the_new_keys_name_the_key(
    tmp_path: Path, old: str, new: str, key: str, words: str
) -> None:
    path = write_spindle_case(tmp_path, replace={old: new})
    with pytest.raises(CaseError) as info:
        load_case(path)
    assert info.value.key.startswith(key) and str(path) in str(info.value)
    assert words in str(info.value)
