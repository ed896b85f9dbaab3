"""``backsim export CASE --fmu [--closed-loop]``: the servo case as an FMU, from the
command line.

The FMU's contents and its simulation are checked in tests/integration/test_fmu.py; here
the command: what it writes and prints, and every mistake ends in one paragraph with
exit code 2, no traceback, and nothing written.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from backsim.simulate.jit import compiler
from conftest import SERVO_CASE, invoke

needs_gcc = pytest.mark.skipif(compiler() is None, reason="no C compiler (gcc) to build FMUs")


def assert_user_error(code: int, stderr: str, *words: str) -> None:
    assert code == 2
    assert stderr.startswith("backsim: error: ") or "error:" in stderr, stderr
    assert "Traceback" not in stderr
    for w in words:
        assert w in stderr, (w, stderr)


@needs_gcc
@pytest.mark.parametrize(
    ("options", "name", "inputs", "outputs"),
    [
        (["--kind", "me"], "servo_flat_table1_forward.fmu", "u, F_ext", "x_p"),
        (
            ["--kind", "cs", "--direction", "backward", "--variant", "table2"],
            "servo_flat_table2_backward.fmu",
            "F_ext, der(F_ext), der(F_ext,2), der(F_ext,3), x_p, der(x_p)",
            "u",
        ),
    ],
)
def test_export_writes_a_valid_fmu(
    tmp_path: Path, options: list[str], name: str, inputs: str, outputs: str
) -> None:
    validation = pytest.importorskip("fmpy.validation", reason="FMPy checks the FMU")
    out = tmp_path / "out"
    code, stdout, stderr = invoke("export", str(SERVO_CASE), "--fmu", "--out", str(out), *options)
    assert code == 0, stderr
    path = out / name
    assert validation.validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as zf:
        description = zf.read("modelDescription.xml").decode()
    root = ET.fromstring(description)
    kinds = {"me": "ModelExchange", "cs": "CoSimulation"}
    chosen = kinds[options[1]]
    assert root.find(chosen) is not None
    assert all(root.find(k) is None for k in kinds.values() if k != chosen)
    # the variant's values are the defaults of the tunable parameters (Table 1, Table 2)
    area = next(v for v in root.iter("ScalarVariable") if v.get("name") == "A_p")
    assert (area.get("causality"), area.get("variability")) == ("parameter", "tunable")
    expected = 6.08e-4 if "table2" in options else 7.6e-4
    assert float(area.find("Real").get("start")) == expected
    assert str(path) in stdout
    assert "inputs" in stdout and inputs in stdout and f"outputs (1): {outputs}" in stdout


def test_export_needs_fmu(tmp_path: Path) -> None:
    code, _, stderr = invoke("export", str(SERVO_CASE), "--out", str(tmp_path / "o"))
    assert_user_error(code, stderr, "--fmu")
    assert not (tmp_path / "o").exists()


def test_no_c_compiler_is_one_paragraph(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("backsim.fmi.archive.compiler", lambda: None)
    code, _, stderr = invoke("export", str(SERVO_CASE), "--fmu", "--out", str(tmp_path / "o"))
    assert_user_error(code, stderr, "no C compiler found", "Install gcc")
    assert stderr.count("backsim: error:") == 1
    assert not (tmp_path / "o").exists()


def test_an_output_folder_in_the_way(tmp_path: Path) -> None:
    blocked = tmp_path / "file"
    blocked.write_text("not a folder", encoding="utf-8")
    code, _, stderr = invoke("export", str(SERVO_CASE), "--fmu", "--out", str(blocked))
    assert_user_error(code, stderr, "is a file, not a folder")
    in_the_way = tmp_path / "o" / "servo_flat_table1_forward.fmu"
    in_the_way.mkdir(parents=True)
    code, _, stderr = invoke("export", str(SERVO_CASE), "--fmu", "--out", str(tmp_path / "o"))
    assert_user_error(code, stderr, "a folder is in the way", str(in_the_way))


def test_a_case_that_fails(tmp_path: Path) -> None:
    """A position reference without its filter cannot be differentiated 5 times."""
    text = SERVO_CASE.read_text(encoding="utf-8")
    old = 'unit = "m"\nfilter = { kind = "CriticalDamping", order = 5, f_cut = "20 Hz", '
    old += "normalized = true }"
    assert old in text
    path = tmp_path / "broken.toml"
    path.write_text(text.replace(old, 'unit = "m"', 1), encoding="utf-8")
    code, _, stderr = invoke("export", str(path), "--fmu", "--out", str(tmp_path / "o"))
    assert_user_error(code, stderr, "x_p is differentiated 5 times")
    assert not (tmp_path / "o").exists()


# -- --closed-loop: the loop of backsim track (its simulation: tests/integration/test_fmu.py)


@needs_gcc
def test_export_closed_loop_writes_the_loop_with_its_known_signals_as_inputs(
    tmp_path: Path,
) -> None:
    validation = pytest.importorskip("fmpy.validation", reason="FMPy checks the FMU")
    out = tmp_path / "out"
    code, stdout, stderr = invoke(
        "export", str(SERVO_CASE), "--fmu", "--closed-loop", "--variant", "table2",
        "--kind", "cs", "--out", str(out),
    )  # fmt: skip
    assert code == 0, stderr
    path = out / "servo_flat_table2_closed_loop.fmu"
    assert validation.validate_fmu(str(path)) == []
    assert f"of the closed-loop model: {path}" in stdout
    refs = ", ".join(f"{s}_ref" for s in ("x_p", "v_p", "p_A", "p_B", "x_V", "w_V"))
    assert f"inputs (8): F_ext, u_ff, {refs}" in stdout
    assert "outputs (3): x_p, u, x_p_error" in stdout
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml").decode())
    found = {v.get("name"): v for v in root.iter("ScalarVariable")}
    gains = [n for n in found if n.startswith("controller.K_1_")]
    assert len(gains) == 6
    assert all(found[n].get("variability") == "tunable" for n in gains)
    assert float(found["HSS.A_p"].find("Real").get("start")) == 6.08e-4  # Table 2


def test_export_closed_loop_needs_a_control_table(tmp_path: Path) -> None:
    case = SERVO_CASE.parents[1] / "electromechanical_spindle" / "case.toml"
    out = tmp_path / "o"
    code, _, stderr = invoke("export", str(case), "--fmu", "--closed-loop", "--out", str(out))
    assert_user_error(code, stderr, "no [control] table", "docs/forward-stage.md")
    assert not out.exists()


def test_export_closed_loop_is_forward_only(tmp_path: Path) -> None:
    code, _, stderr = invoke(
        "export", str(SERVO_CASE), "--fmu", "--closed-loop", "--direction", "backward",
        "--out", str(tmp_path / "o"),
    )  # fmt: skip
    assert_user_error(code, stderr, "--closed-loop", "--direction backward")
    assert not (tmp_path / "o").exists()


def test_export_closed_loop_without_a_c_compiler(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("backsim.fmi.archive.compiler", lambda: None)
    code, _, stderr = invoke(
        "export", str(SERVO_CASE), "--fmu", "--closed-loop", "--variant", "table2",
        "--out", str(tmp_path / "o"),
    )  # fmt: skip
    assert_user_error(code, stderr, "no C compiler found", "Install gcc")
    assert not (tmp_path / "o").exists()
