"""Case files of drives built from the libraries: what the figures show, the power an
architecture comparison reads, and how the command line reports a model's mistakes."""

from __future__ import annotations

from pathlib import Path

import pytest

from backsim.studies.architecture import ArchitectureError, load_cases
from backsim.studies.case import load_case
from conftest import ROOT, SERVO_CASE, invoke

SPINDLE = ROOT / "examples" / "electromechanical_spindle"


def test_a_limited_quantity_is_shown_once_under_its_top_level_name():
    """The H-bridge's current limit is on bridge.i_abs, aliased as i_abs at the top
    (Component.alias copies the limit): one panel, not two."""
    case = load_case(SPINDLE / "inverter.toml")
    limited = case.figures.limited
    assert "i_abs" in limited and "bridge.i_abs" not in limited
    assert "d" not in limited and "bridge.d" not in limited  # the freed input's panel
    assert case.figures.inputs == ("d",)
    assert "x" in limited  # the case's own [limits]


def test_the_power_drawn_is_found_behind_an_alias_of_the_energy_meter():
    """The composed servo's E_in is an alias of the supply meter's state: its power is
    that state's derivative, as for the flat servo's E_in."""
    text = SERVO_CASE.read_text().replace('name = "servo-flat"', 'name = "servo"')
    path = Path(__file__).parent / "_composed_servo_case.toml"
    try:
        path.write_text(text)
        case = load_case(path)
    finally:
        path.unlink(missing_ok=True)
    assert case.report.power_in == "der(meter_in.E)"
    assert load_case(SERVO_CASE).report.power_in == "der(E_in)"


def test_the_same_case_file_twice_is_refused():
    with pytest.raises(ArchitectureError, match="is named twice"):
        load_cases([SERVO_CASE, SPINDLE / "case.toml", SERVO_CASE])


def test_a_units_error_keeps_its_lines_on_the_command_line(tmp_path):
    """A list of clashing equations is printed as a list, each item on its line."""
    model = (SPINDLE / "spindle.py").read_text()
    wrong = "slide.E_kinetic + rotor_energy * slide.v)"  # J + J*m/s
    model = model.replace("slide.E_kinetic + rotor_energy)", wrong)
    assert wrong in model
    (tmp_path / "spindle.py").write_text(model)
    (tmp_path / "case.toml").write_text((SPINDLE / "case.toml").read_text())
    code, _, stderr = invoke("check", str(tmp_path / "case.toml"))
    assert code == 2
    lines = stderr.splitlines()
    assert lines[0].startswith("backsim: error:") and "Units do not match" in stderr
    # The case and the model file it names come first.
    assert lines[0].startswith(f"backsim: error: {tmp_path / 'case.toml'}: model ")
    assert "spindle.py:DCSpindle: Units do not match" in lines[0]
    assert any(line.startswith("  - [") and "kinetic energy" in line for line in lines[1:])
    assert "Traceback" not in stderr
