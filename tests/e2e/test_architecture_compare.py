"""``backsim compare A.toml B.toml``: the architecture comparison of the servo-hydraulic
case and an electromechanical spindle (a DC motor and ball screw from the libraries, in
a model file next to its case) on the servo's duty cycle.

Held against each case's own ``compare`` results (computed here with the evaluate
API), against the time series (the power drawn is u*i and p_S*Q_S; the energy sent
back is the integral of max(-u*i, 0)), against hand numbers (the 10 kN load needs
F*lead/(2*pi*k) = 79.6 A > the 60 A limit; the same work on the load for every drive)
and the paper's finding that Table 1's valve opens beyond 100 %.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from backsim.formatting import fixed
from backsim.studies.architecture import (
    ArchitectureError,
    ArchitectureOutcome,
    DutyCycleMismatch,
    architecture_figure,
    compare_architectures,
    load_cases,
    run_architectures,
)
from backsim.studies.case import load_case
from backsim.studies.evaluate import CompareOutcome, evaluate
from conftest import ROOT, SERVO_CASE, invoke
from spindle_case import CURRENT_LIMIT, write_spindle_case

P_S = 200e5  # Pa, the servo case's supply pressure
LOAD, LEAD, K_T = 10e3, 0.01, 0.2  # N, m per revolution, N.m/A: the spindle's numbers


@pytest.fixture(scope="module")
def spindle(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_spindle_case(tmp_path_factory.mktemp("spindle"))


@pytest.fixture(scope="module")
def outcome(spindle: Path) -> ArchitectureOutcome:
    return compare_architectures([SERVO_CASE, spindle], jit=False)


@pytest.fixture(scope="module")
def own(spindle: Path) -> dict[str, CompareOutcome]:
    """Each case's own compare results, by the existing evaluate API."""
    return {
        "servo": evaluate(load_case(SERVO_CASE), jit=False),
        "spindle": evaluate(load_case(spindle), jit=False),
    }


def row(outcome: ArchitectureOutcome, case: Path, variant: str) -> dict[str, Any]:
    found = [r for r in outcome.rows if r["case_file"] == str(case) and r["variant"] == variant]
    assert len(found) == 1
    return found[0]


ARCHITECTURES = [("servo", "table1"), ("servo", "table2"), ("spindle", "r050"), ("spindle", "r025")]


@pytest.mark.parametrize(("which", "variant"), ARCHITECTURES)
def test_the_table_holds_each_cases_own_compare_results(
    outcome: ArchitectureOutcome,
    own: dict[str, CompareOutcome],
    spindle: Path,
    which: str,
    variant: str,
) -> None:
    study = own[which]
    run = study.run(variant)
    r = row(outcome, SERVO_CASE if which == "servo" else spindle, variant)
    assert r["architecture"] == f"{study.case.title} / {run.variant.label}"
    assert r["energy_in_J"] == pytest.approx(run.total.energy_in, rel=1e-9)
    for p in study.case.phases:
        assert r[f"energy_in_{p.name}_J"] == pytest.approx(run.phases[p.name].energy_in, rel=1e-9)
    assert r["energy_mech_J"] == pytest.approx(run.total.energy_out, rel=1e-9)
    for kind, value in run.total.losses.items():
        assert r[f"loss_{kind}_J"] == pytest.approx(value, rel=1e-9, abs=1e-9)
    assert r["losses_total_J"] == pytest.approx(run.total.losses_total, rel=1e-9)
    sides: dict[str, set[str]] = {}
    for v in run.violations:
        sides.setdefault(v.bound.variable, set()).add(v.bound.side)
    named = [f"{n} ({', '.join(sorted(s))})" for n, s in sorted(sides.items())]
    assert r["limits_broken_names"] == ", ".join(named)
    assert r["limits_broken"] == len({(v.bound.variable, v.bound.side) for v in run.violations})
    if which == "spindle":
        assert r["regenerated_J"] == pytest.approx(run.total.regenerated, rel=1e-9)
    # The table is the rows, indexed by architecture.
    assert outcome.table.loc[r["architecture"], "energy_in_J"] == r["energy_in_J"]


def test_kinds_a_case_does_not_book_are_empty(outcome: ArchitectureOutcome, spindle: Path) -> None:
    servo, motor = row(outcome, SERVO_CASE, "table1"), row(outcome, spindle, "r050")
    assert set(outcome.loss_kinds) == {
        "friction", "throttle", "leakage", "tank", "compression", "kinetic", "copper"
    }  # fmt: skip
    assert math.isnan(servo["loss_copper_J"]) and math.isnan(motor["loss_throttle_J"])
    assert math.isnan(servo["regenerated_J"])  # a valve fed by a pump sends nothing back
    assert servo["loss_friction_J"] > 0 and motor["loss_friction_J"] > 0


def test_every_drive_does_the_same_work_on_the_load(outcome: ArchitectureOutcome) -> None:
    work = [r["energy_mech_J"] for r in outcome.rows]
    assert work == pytest.approx([work[0]] * len(work), rel=1e-5)


def test_the_peak_power_is_the_true_peak_between_output_points(
    outcome: ArchitectureOutcome, own: dict[str, CompareOutcome], spindle: Path
) -> None:
    for which, variant in ARCHITECTURES:
        result = own[which].run(variant).result
        # The power drawn at the output points, from other variables of the run.
        if which == "servo":
            power = P_S * result["Q_S"]
        else:
            power = result["u"] * result["i"]
        r = row(outcome, SERVO_CASE if which == "servo" else spindle, variant)
        peak, at = r["peak_power_in_W"], r["t_peak_power_in_s"]
        assert power.max() <= peak <= power.max() * (1 + 1e-2), (which, variant)
        # At the time it gives, the power is at its peak (a plateau may have many).
        assert np.interp(at, result.time, power) == pytest.approx(peak, rel=1e-3)


def test_the_energy_sent_back_is_the_negative_part_of_u_i(
    outcome: ArchitectureOutcome, own: dict[str, CompareOutcome], spindle: Path
) -> None:
    for variant in ("r050", "r025"):
        result = own["spindle"].run(variant).result
        back = np.trapezoid(np.maximum(-result["u"] * result["i"], 0.0), result.time)
        r = row(outcome, spindle, variant)
        assert back > 10.0  # the slide brakes at the end of the return stroke
        assert r["regenerated_J"] == pytest.approx(back, rel=1e-2)
        # drawn - sent back = work + losses (the slide and rotor are at rest at the end)
        out = r["energy_mech_J"] + r["losses_total_J"]
        assert r["energy_in_J"] - r["regenerated_J"] == pytest.approx(out, rel=1e-3)


def test_limits_broken(outcome: ArchitectureOutcome, spindle: Path) -> None:
    # The paper: Table 1's valve opens beyond 100 %, Table 2's does not.
    assert row(outcome, SERVO_CASE, "table1")["limits_broken_names"] == "x_V (lower, upper)"
    assert row(outcome, SERVO_CASE, "table2")["limits_broken"] == 0
    # The 10 kN load alone takes F*lead/(2*pi*k_t) of current: beyond the 60 A limit.
    assert LOAD * LEAD / (2 * math.pi * K_T) > CURRENT_LIMIT
    for variant in ("r050", "r025"):
        r = row(outcome, spindle, variant)
        assert r["limits_broken"] == 1 and r["limits_broken_names"] == "i (upper)"


def test_the_figure_shows_the_energies_and_the_power_of_each(
    outcome: ArchitectureOutcome, own: dict[str, CompareOutcome]
) -> None:
    fig = architecture_figure(outcome.architectures, outcome.rows)
    ax_e, ax_p = fig.axes
    drawn = next(c for c in ax_e.containers if c.get_label() == "energy drawn")
    heights = [b.get_height() for b in drawn]
    assert heights == pytest.approx([r["energy_in_J"] for r in outcome.rows])
    lines = {line.get_label(): line for line in ax_p.get_lines() if line.get_label()[0] != "_"}
    assert set(lines) == {a.short_label for a in outcome.architectures}
    spindle_run = own["spindle"].run("r050")
    label = next(a.short_label for a in outcome.architectures if a.run.name == "r050")
    t, p = spindle_run.result.dense("P")
    np.testing.assert_allclose(lines[label].get_xdata(), t)
    np.testing.assert_allclose(lines[label].get_ydata(), p, rtol=1e-9)
    assert ax_p.get_ylabel().startswith("power drawn [W]")


def test_run_writes_the_table_the_figure_and_each_cases_files(
    outcome: ArchitectureOutcome, spindle: Path, tmp_path: Path
) -> None:
    out = tmp_path / "o"
    again, written = run_architectures([SERVO_CASE, spindle], out, jit=False)
    assert (out / "architecture.png").stat().st_size > 0
    assert written[-1] == out / "architecture.json"
    csv = pd.read_csv(out / "architecture.csv")
    assert list(csv["architecture"]) == [r["architecture"] for r in outcome.rows]
    np.testing.assert_allclose(csv["energy_in_J"], [r["energy_in_J"] for r in outcome.rows])
    assert csv["regenerated_J"].isna().tolist() == [True, True, False, False]
    data = json.loads((out / "architecture.json").read_text(encoding="utf-8"))
    assert set(data["cases"]) == {"case", "spindle"}  # the case files' names
    assert data["architectures"][0]["regenerated_J"] is None
    assert data["cases"]["case"]["power_in"] == "der(E_in)"  # E_in is a state: its integrand
    assert data["duty_cycle"]["prescribed"] == {"case": ["x_p", "F_ext"], "spindle": ["x", "F"]}
    # Each case's usual files, in its subfolder.
    for sub, variant, figure in (("case", "table1", "valve.png"), ("spindle", "r025", "drive.png")):
        assert (out / sub / variant / "timeseries.parquet").is_file()
        assert (out / sub / variant / figure).stat().st_size > 0
        assert (out / sub / "summary.json").is_file()
    assert again.rows[0]["energy_in_J"] == pytest.approx(outcome.rows[0]["energy_in_J"], rel=1e-9)


def test_the_cli_prints_the_table(
    own: dict[str, CompareOutcome], spindle: Path, tmp_path: Path
) -> None:
    out = tmp_path / "o"
    code, stdout, stderr = invoke(
        "compare", str(SERVO_CASE), str(spindle), "--out", str(out), "--no-jit", "--no-figures"
    )
    assert code == 0, stderr
    assert "architectures on one duty cycle" in stdout
    lines = {line.split("  ")[0].strip(): line.split() for line in stdout.splitlines()}
    runs = [own["servo"].run("table1"), own["servo"].run("table2")]
    runs += [own["spindle"].run("r050"), own["spindle"].run("r025")]
    assert lines["energy in [J]"][-4:] == [fixed(r.total.energy_in) for r in runs]
    assert lines["regenerated [J]"][-4:-2] == ["-", "-"]
    assert lines["loss: copper [J]"][-4:-2] == ["-", "-"]
    assert lines["limits broken"][-4:] == ["2", "0", "1", "1"]
    assert "case 1 of 2" in stderr and "case 2 of 2" in stderr
    assert (out / "architecture.csv").is_file() and not list(out.rglob("*.png"))
    code, _, stderr = invoke(
        "compare", str(SERVO_CASE), str(spindle), "--out", str(out), "--no-figures", "--quiet"
    )
    assert code == 0 and "case 1 of 2" not in stderr


def test_a_changed_duty_cycle_is_refused_naming_both_files(spindle: Path, tmp_path: Path) -> None:
    changed = write_spindle_case(tmp_path, replace={'"10 kN"]': '"12 kN"]'})
    with pytest.raises(DutyCycleMismatch) as info:
        load_cases([SERVO_CASE, changed])
    text = str(info.value)
    assert str(changed) in text and str(SERVO_CASE) in text
    assert "load reference F" in text and "values" in text
    code, _, stderr = invoke("compare", str(SERVO_CASE), str(changed), "--out", str(tmp_path / "o"))
    assert code == 2 and str(changed) in stderr and "Traceback" not in stderr
    assert not (tmp_path / "o").exists()


def test_bad_input_names_the_file(
    spindle: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "o"
    missing = tmp_path / "nothere.toml"
    code, _, stderr = invoke("compare", str(SERVO_CASE), str(missing), "--out", str(out))
    assert code == 2 and str(missing) in stderr and "no such file" in stderr
    assert stderr.count("\n") == 1 and not out.exists()
    # A model file whose class fails while it is built (a raw ModelError).
    broken = write_spindle_case(tmp_path / "broken")
    drive = broken.parent / "drive.py"
    text = drive.read_text(encoding="utf-8")
    drive.write_text(
        text.replace("self.equations(meter.P == power)", "self.connect(power, meter.P)")
    )
    code, _, stderr = invoke("compare", str(SERVO_CASE), str(broken), "--out", str(out))
    assert code == 2 and str(broken) in stderr and "connect" in stderr
    assert "Traceback" not in stderr and not out.exists()
    # --baseline chooses a variant of one case.
    code, _, stderr = invoke("compare", str(SERVO_CASE), str(spindle), "--baseline", "table1")
    assert code == 2 and "--baseline" in stderr
    # A failing simulation names the case it belongs to.
    import backsim.studies.evaluate as ev
    from backsim.simulate.errors import SimulationError

    def fail(case: Any, *args: Any, **kwargs: Any) -> None:
        raise SimulationError("variant 'r050': the integrator failed at t = 0.5 s", time=0.5)

    monkeypatch.setattr(ev, "evaluate", fail)
    with pytest.raises(ArchitectureError) as info:
        compare_architectures([spindle, SERVO_CASE])
    assert str(info.value).startswith(f"{spindle}: ") and "t = 0.5 s" in str(info.value)
    code, _, stderr = invoke("compare", str(spindle), str(SERVO_CASE), "--out", str(out))
    assert code == 2 and str(spindle) in stderr and "t = 0.5 s" in stderr
    assert not out.exists()


@pytest.mark.slow
def test_the_shipped_servo_and_spindle_cases_compare(tmp_path: Path) -> None:
    """The issue's command on the shipped cases: the table printed, its numbers each
    case's own, the figure written, the DC drive's regenerated energy booked."""
    spindle = ROOT / "examples" / "electromechanical_spindle" / "case.toml"
    out = tmp_path / "arch"
    code, stdout, stderr = invoke("compare", str(SERVO_CASE), str(spindle), "--out", str(out))
    assert code == 0, stderr
    lines = {line.split("  ")[0].strip(): line.split() for line in stdout.splitlines()}
    runs = [*evaluate(load_case(SERVO_CASE)).runs, *evaluate(load_case(spindle)).runs]
    assert lines["energy in [J]"][-3:] == [fixed(r.total.energy_in) for r in runs]
    assert lines["regenerated [J]"][-3:] == ["-", "-", fixed(runs[2].total.regenerated)]
    assert lines["loss: copper [J]"][-3:] == ["-", "-", fixed(runs[2].total.losses["copper"])]
    assert lines["limits broken"][-3:] == ["2", "0", "0"]
    assert (out / "architecture.png").stat().st_size > 0
    table = pd.read_csv(out / "architecture.csv")
    assert table["energy_in_J"].tolist() == pytest.approx([r.total.energy_in for r in runs])
    assert json.loads((out / "architecture.json").read_text())
