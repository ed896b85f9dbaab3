"""``backsim track`` on the servo drive (Table 2, a shorter duty cycle): the LQR position
controller of the case's ``[control]`` table with the feedforward from its own backward
run tracks the prescribed trajectory to 1e-5 m and draws the backward run's energy to
0.5 %; feedback only is printed beside it; the robustness study runs and its table is in
the report.

The truths are the backward run's own files: its prescribed position (the duty cycle's
filtered reference) and its energy drawn, read back from ``backward/timeseries.parquet``.
"""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT, SERVO_CASE, invoke

#: The servo's cycle, shortened: extend 46 mm at 0.23 m/s against 10 kN, dwell 0.1 s,
#: retract at 0.8 m/s, dwell; the design point in the extension.
SHORT = {
    r"points = \[\[0\.0, 0\.0\].*\]": "points = [[0.0, 0.0], [0.05, 0.0], [0.25, 0.046], "
    "[0.35, 0.046], [0.4075, 0.0], [0.55, 0.0]]",
    r'steps = \[\[0\.1, "10 kN"\], \[1\.1, "0 kN"\]\]': 'steps = [[0.05, "10 kN"], [0.25, "0 kN"]]',
    r"working = \{ start = 0\.0, end = 1\.2,": "working = { start = 0.0, end = 0.35,",
    r"return = \{ start = 1\.2, end = 1\.6,": "return = { start = 0.35, end = 0.55,",
    r't_end = "1\.6 s"': 't_end = "0.55 s"',
    r'time = "0\.5 s"': 'time = "0.15 s"',
}


def short_case(folder: Path) -> Path:
    text = SERVO_CASE.read_text()
    for pattern, replacement in SHORT.items():
        text, n = re.subn(pattern, replacement, text)
        assert n == 1, pattern
    path = folder / "short.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def tracked(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    folder = tmp_path_factory.mktemp("track")
    out = folder / "out"
    code, stdout, stderr = invoke(
        "track", str(short_case(folder)), "--variant", "table2", "--out", str(out), "--no-jit"
    )
    assert code == 0, stderr
    return out, stdout


def series(out: Path, run: str) -> pd.DataFrame:
    return pd.read_parquet(out / run / "timeseries.parquet")


@pytest.mark.slow  # the study of the fixture takes about 20 s
def test_feedforward_and_the_designed_controller_track_the_backward_trajectory(
    tracked: tuple[Path, str],
) -> None:
    out, _ = tracked
    backward, closed = series(out, "backward"), series(out, "closed_loop")
    prescribed = np.interp(closed["time"], backward["time"], backward["x_p"])
    assert np.max(np.abs(closed["x_p"] - prescribed)) < 1e-5  # m
    e_in, e_closed = backward["E_in"].iloc[-1], closed["E_in"].iloc[-1]
    assert abs(e_closed - e_in) < 0.005 * e_in
    # The loop starts where the backward run starts: at rest, its pressures.
    for name in ("x_p", "v_p", "p_A", "p_B", "x_V"):
        assert closed[name].iloc[0] == backward[name].iloc[0]
    summary = json.loads((out / "summary.json").read_text())
    whole = summary["tracking"]["runs"]["closed_loop"]["tracking"]["total"]
    # The study's own measure: against the setpoint signal, not the interpolated samples.
    assert whole["max_error"] == pytest.approx(np.max(np.abs(closed["x_p"] - prescribed)), rel=1e-3)
    assert summary["tracking"]["controller"]["method"] == "lqr"


@pytest.mark.slow  # the study of the fixture takes about 20 s
def test_feedback_only_is_printed_beside_it(tracked: tuple[Path, str]) -> None:
    out, stdout = tracked
    tracking = stdout.split("== tracking of x_p ==")[1]
    for run in ("closed_loop", "feedback_only"):
        assert f"{run}: max |error| [mm]" in tracking and f"{run}: RMS error [mm]" in tracking
    against = stdout.split("== against the backward run (perfect control) ==")[1]
    assert against.splitlines()[1].split() == ["backward", "closed_loop", "feedback_only"]
    energy = next(line for line in against.splitlines() if line.startswith("energy in [J]"))
    printed = [float(x) for x in energy.split()[3:]]
    drawn = [series(out, run)["E_in"].iloc[-1] for run in ("backward", "closed_loop")]
    feedback = series(out, "feedback_only")
    assert printed == pytest.approx([*drawn, feedback["E_in"].iloc[-1]], abs=0.05)
    # Without the feedforward the controller lags: millimetres, not micrometres.
    backward = series(out, "backward")
    prescribed = np.interp(feedback["time"], backward["time"], backward["x_p"])
    assert np.max(np.abs(feedback["x_p"] - prescribed)) > 1e-4


@pytest.mark.slow  # the study of the fixture takes about 20 s
def test_robustness_table_in_the_output_and_the_report(tracked: tuple[Path, str]) -> None:
    out, stdout = tracked
    assert "== robustness: the same controller on changed plants ==" in stdout
    table = pd.read_csv(out / "robustness.csv")
    assert list(table["change"]) == ["m +20 %", "E_max -30 %", "omega_V -50 %"]
    assert table["value"].tolist() == pytest.approx([60.0, 1.19e9, 628.0])
    code, _, stderr = invoke("report", str(out))
    assert code == 0, stderr
    page = (out / "report.html").read_text()
    assert "Robustness: the same controller on changed plants" in page
    for change in ("m +20 %", "E_max -30 %", "omega_V -50 %"):
        assert f"<td>{change}</td>" in page
    assert (out / "closed_loop" / "tracking.png").stat().st_size > 0


def test_a_case_without_control_is_refused(tmp_path: Path) -> None:
    text = SERVO_CASE.read_text()
    plain = tmp_path / "plain.toml"
    plain.write_text(text[: text.index("\n[control]")] + text[text.index("\n[simulation]") :])
    code, _, stderr = invoke("track", str(plain), "--out", str(tmp_path / "out"))
    assert code == 2
    assert "no [control] table" in stderr and "docs/forward-stage.md" in stderr


@pytest.mark.slow  # the full Table 2 cycle, without the robustness study: about 15 s
def test_forward_stage_guide_code_runs() -> None:
    """docs/forward-stage.md's Python, as written: the LQR gain designed by hand on the
    linearization is the one backsim track designs, and on the full cycle the nominal
    plant tracks the backward run's trajectory to 1e-5 m with its energy to 0.5 %."""
    doc = ROOT / "docs" / "forward-stage.md"
    blocks = re.findall(r"```python\n(.*?)```", doc.read_text(), re.S)
    assert len(blocks) == 2
    scope: dict[str, object] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for block in blocks:
            exec(compile(block, str(doc), "exec"), scope)
    outcome: Any = scope["outcome"]
    np.testing.assert_allclose(outcome.law.K, scope["K"], rtol=1e-9)
    closed = outcome.loop("closed_loop").run.result
    backward: Any = scope["backward"]
    prescribed = np.interp(closed.time, backward.time, backward["x_p"])
    assert np.max(np.abs(closed["x_p"] - prescribed)) < 1e-5
    assert abs(closed["E_in"][-1] - backward["E_in"][-1]) < 0.005 * backward["E_in"][-1]
