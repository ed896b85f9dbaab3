"""Case files: the canonical case loads as the case page fixes it; each kind of mistake
gives a CaseError that names the file, the key and what is expected."""

from __future__ import annotations

from pathlib import Path

import pytest

from backsim.studies.case import CaseError, load_case
from conftest import SERVO_CASE

CANONICAL = SERVO_CASE
TEXT = CANONICAL.read_text(encoding="utf-8")


def write_variant(tmp_path: Path, old: str, new: str, name: str = "case.toml") -> Path:
    """A copy of the canonical case with ``old`` replaced by ``new`` (once)."""
    assert old in TEXT, f"the canonical case no longer contains {old!r}"
    path = tmp_path / name
    path.write_text(TEXT.replace(old, new, 1), encoding="utf-8")
    return path


def test_canonical_case_holds_the_case_page_numbers() -> None:
    case = load_case(CANONICAL)
    assert [v.name for v in case.variants] == ["table1", "table2"]
    t1, t2 = (v.parameters for v in case.variants)
    assert t1["A_p"] == pytest.approx(7.6e-4) and t2["A_p"] == pytest.approx(6.08e-4)
    assert (t1["alpha"], t2["alpha"]) == (1.0, 0.5)
    assert t1["c_V"] == pytest.approx(8.9e-8) and t2["c_V"] == pytest.approx(17.8e-8)
    assert (t1["omega_V"], t2["omega_V"]) == (628.0, 1256.0)
    common = {
        "C_Li": 1.6e-13, "c_s": 0.01, "D_V": 0.9, "E_max": 1.7e9, "F_c0": 100.0,
        "F_s0": 100.0, "m": 50.0, "p_S": 200e5, "p_T": 2e5, "s": 0.8, "x_o": -0.01,
        "gamma": 800.0, "sigma": 1000.0, "V_0A": 1e-4, "V_0B": 1e-4, "dp_small": 1e3,
    }  # fmt: skip
    for name, value in common.items():
        assert t1[name] == pytest.approx(value, rel=1e-12), name
        assert t2[name] == pytest.approx(value, rel=1e-12), name
    assert case.variants[1].overrides == ("A_p", "alpha", "c_V", "omega_V")

    x, f = case.duty_cycle
    assert x.variable == "x_p" and x.source == "points"
    assert x.times == (0.0, 0.1, 1.1, 1.2, 1.4875, 1.6)
    assert x.values == (0.0, 0.0, 0.23, 0.23, 0.0, 0.0)
    assert f.variable == "F_ext" and f.source == "steps"
    assert (f.initial, f.times, f.values) == (0.0, (0.1, 1.1), (1e4, 0.0))
    for sig in (x, f):
        assert sig.filter is not None
        assert (sig.filter.kind, sig.filter.order, sig.filter.f_cut) == ("CriticalDamping", 5, 20)
        assert sig.filter.normalized
    assert case.free == ("u",)
    assert [(p.name, p.start, p.end) for p in case.phases] == [
        ("working", 0.0, 1.2),
        ("return", 1.2, 1.6),
    ]
    limits = {lim.variable: (lim.lower, lim.upper) for lim in case.limits}
    assert limits == {
        "x_V": (-1.0, 1.0),
        "p_A": ("p_T", "p_S"),
        "p_B": ("p_T", "p_S"),
        "x_p": (0.0, "s"),
    }
    assert case.simulation.t_end == 1.6 and case.simulation.output_step == pytest.approx(1e-3)
    assert case.simulation.rtol == 1e-7
    assert case.report.energy_in == "E_in" and case.report.energy_mech == "E_mech"


def test_steps_become_a_filtered_pulse() -> None:
    import numpy as np

    case = load_case(CANONICAL)
    raw = case.duty_cycle[1].raw_signal()
    assert raw.evaluate(np.array([0.05, 0.1, 0.5, 1.1, 1.5])).tolist() == [0, 1e4, 1e4, 0, 0]


# Each row: (old text, new text, key named in the message, further parts of the message).
MISTAKES = {
    "unknown key, did you mean": (
        't_end = "1.6 s"', 't_ned = "1.6 s"',
        "simulation.t_ned", ["did you mean t_end", "expected one of"],
    ),
    "wrong unit dimension": (
        'A_p = "6.08e-4 m^2"', 'A_p = "6.08 bar"',
        "variants.table2.A_p", ["m^2", "[length]^2", "expected"],
    ),
    "missing parameter": (
        'dp_small = "1e3 Pa"', "",
        "parameters.dp_small", ["has no value", "expected a value in [parameters]"],
    ),
    "missing required key": (
        't_end = "1.6 s"', "",
        "simulation.t_end", ["missing", "expected a value for t_end"],
    ),
    "unknown variable": (
        "[duty_cycle.x_p]", "[duty_cycle.x_q]",
        "duty_cycle.x_q", ["no variable 'x_q'", "did you mean x_p", "expected the name"],
    ),
    "bad number": (
        "rtol = 1e-7", 'rtol = "fast"',
        "simulation.rtol", ["'fast'", "expected a positive number"],
    ),
    "negative tolerance": (
        "rtol = 1e-7", "rtol = -1e-7",
        "simulation.rtol", ["expected a positive number"],
    ),
    "phase outside the interval": (
        'end = 1.6, label = "return stroke"', 'end = 2.0, label = "return stroke"',
        "phases.return.end", ["after the simulated interval [0, 1.6] s", "expected an end"],
    ),
    "limit parameter of the wrong dimension": (
        'x_p = { lower = 0, upper = "s"', 'x_p = { lower = 0, upper = "p_S"',
        "limits.x_p.upper", ["p_S is in Pa", "x_p is in m", "expected"],
    ),
    "input neither prescribed nor freed": (
        'free = ["u"]', "free = []",
        "model.free", ["input u is neither prescribed", "expected u in model.free"],
    ),
    "unknown model": (
        'name = "servo-flat"', 'name = "servo-flta"',
        "model.name", ["did you mean servo-flat", "expected a registered model"],
    ),
    "filter kind misspelled": (
        'filter = { kind = "CriticalDamping"', 'filter = { kind = "Butterwort"',
        "duty_cycle.x_p.filter.kind", ["did you mean Butterworth", "expected one of"],
    ),
    "filter order not an integer": (
        'order = 5, f_cut = "20 Hz"', 'order = 2.5, f_cut = "20 Hz"',
        "duty_cycle.x_p.filter.order", ["2.5", "expected an integer >= 1"],
    ),
    "times not increasing": (
        '[1.1, "0 kN"]', '[0.1, "0 kN"]',
        "duty_cycle.F_ext.steps[1][0]", ["does not follow", "strictly increasing"],
    ),
    "Hz for an angular frequency": (
        'omega_V = "628 rad/s"', 'omega_V = "100 Hz"',
        "variants.table1.omega_V", ["2*pi", "expected a value in rad/s"],
    ),
    "unknown parameter in a variant": (
        "alpha = 0.5", "alpah = 0.5",
        "variants.table2.alpah", ["did you mean alpha", "expected a parameter"],
    ),
    "energy variable that is no energy": (
        'energy_in = "E_in"', 'energy_in = "p_A"',
        "report.energy_in", ["p_A is in Pa", "expected a cumulated energy"],
    ),
    "input both prescribed and freed": (
        'free = ["u"]', 'free = ["u", "F_ext"]',
        "model.free[1]", ["also prescribed", "expected an input either"],
    ),
    "missing CSV file": (
        "points = [[0.0, 0.0], [0.1, 0.0]",
        'csv = "missing.csv"\ntime_column = "t"\nvalue_column = "x"\n#',
        "duty_cycle.x_p.csv", ["missing.csv", "no such file", "expected a CSV file"],
    ),
}  # fmt: skip


@pytest.mark.parametrize("mistake", list(MISTAKES))
def test_mistakes_name_file_key_and_expectation(tmp_path: Path, mistake: str) -> None:
    old, new, key, parts = MISTAKES[mistake]
    path = write_variant(tmp_path, old, new)
    with pytest.raises(CaseError) as info:
        load_case(path)
    err = info.value
    message = str(err)
    assert err.key == key
    assert message.startswith(f"{path}: {key}: "), message
    for part in parts:
        assert part.lower() in message.lower(), f"{part!r} not in {message!r}"
    assert "Traceback" not in message and "\n" not in message


def test_toml_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    path = write_variant(tmp_path, "[phases]", "[phases")
    with pytest.raises(CaseError, match=r"is not valid TOML: .*line \d+") as info:
        load_case(path)
    assert str(path) in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(CaseError, match="no such file; expected the path of a case file"):
        load_case(tmp_path / "nothere.toml")


def test_csv_reference_with_units_in_the_header(tmp_path: Path) -> None:
    (tmp_path / "cycle.csv").write_text(
        "t [s],x [mm]\n0,0\n0.1,0\n1.1,230\n1.2,230\n1.4875,0\n1.6,0\n", encoding="utf-8"
    )
    path = write_variant(
        tmp_path,
        "points = [[0.0, 0.0], [0.1, 0.0], [1.1, 0.23], [1.2, 0.23], [1.4875, 0.0], [1.6, 0.0]]",
        'csv = "cycle.csv"\ntime_column = "t"\nvalue_column = "x"',
    )
    sig = load_case(path).duty_cycle[0]
    assert sig.source == "csv" and sig.csv == (tmp_path / "cycle.csv").resolve()
    assert sig.values == pytest.approx((0.0, 0.0, 0.23, 0.23, 0.0, 0.0))
    inline = load_case(CANONICAL).duty_cycle[0]
    assert sig.times == inline.times


def test_plain_si_numbers_equal_strings_with_units(tmp_path: Path) -> None:
    path = write_variant(tmp_path, 'p_S = "200 bar"', "p_S = 2e7")
    assert load_case(path).parameters["p_S"] == load_case(CANONICAL).parameters["p_S"]


def test_phases_as_arrays(tmp_path: Path) -> None:
    path = write_variant(
        tmp_path,
        'working = { start = 0.0, end = 1.2, label = "working stroke" }',
        "working = [0, 1.2]",
    )
    assert load_case(path).phases[0].end == 1.2


def test_study_tables_are_read_once_into_case_studies(tmp_path: Path) -> None:
    assert dict(load_case(CANONICAL).studies) == {}
    text = TEXT + '\n[study.sweep]\nmethod = "lhs"\n[study.sweep.parameters]\nalpha = [0.5, 1]\n'
    path = tmp_path / "case.toml"
    path.write_text(text, encoding="utf-8")
    studies = load_case(path).studies
    assert list(studies) == ["sweep"]
    assert studies["sweep"]["method"] == "lhs"
    assert studies["sweep"]["parameters"] == {"alpha": [0.5, 1]}
    for body, key in (("study = 3\n", "study"), ("[study]\nsweep = 1\n", "study.sweep")):
        path.write_text(body + TEXT, encoding="utf-8")
        with pytest.raises(CaseError) as err:
            load_case(path)
        assert err.value.key == key and "a table" in str(err.value)


def test_parameter_value_takes_units_and_command_line_text() -> None:
    from backsim.studies.case import parameter_value, text_number, written_unit

    case = load_case(CANONICAL)
    area, omega = case.model.parameters["A_p"], case.model.parameters["omega_V"]
    assert parameter_value(case, "7.6 cm^2", "--design", area) == pytest.approx(7.6e-4)
    assert parameter_value(case, text_number("7.6e-4"), "--design", area) == 7.6e-4
    assert text_number("3 cm^2") == "3 cm^2" and text_number(2) == 2
    assert (written_unit("3cm^2", "m^2"), written_unit("3", "m^2")) == ("cm^2", "m^2")
    for value, words in (("7.6 bar", "dimension"), ("100 Hz", "2*pi"), (True, "boolean")):
        with pytest.raises(CaseError) as err:
            parameter_value(case, value, "--design", area if words != "2*pi" else omega)
        assert err.value.key == "--design" and words in str(err.value)
        assert err.value.path == str(CANONICAL)
