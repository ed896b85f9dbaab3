"""The canonical servo-hydraulic case through the product (``backsim compare``), held
against every row of the targets table of the case page (paper sections 4-5):

| figure                                         | paper         | tolerance             |
|------------------------------------------------|---------------|-----------------------|
| E_in, Table 1, whole cycle                     | 7029 J        | +-3 %                 |
| E_in, Table 1, working stroke                  | 3487 J        | +-3 %                 |
| E_in, Table 1, return vs working stroke        | "equal"       | within 3 %            |
| E_in, Table 2, whole cycle                     | 4323 J        | +-3 %                 |
| reduction Table 1 -> Table 2                   | 38 %          | +-2 points            |
| peak p_A at the load impact, Table 1           | 185 bar       | +-5 bar               |
| p_A / p_B at t = 0.8 s, Table 1                | 167 / 34 bar  | +-5 bar               |
| valve opening, Table 1                         | exceeds 100 % | reported as violation |
| valve opening, Table 2                         | within 100 %  | no valve violation    |

plus the energy balance E_in = E_mech + E_friction + E_throttle + E_leakage + E_tank +
E_kinetic + E_compression to 0.1 % of E_in.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from backsim.cli import main
from conftest import SERVO_CASE

CASE = SERVO_CASE
BAR = 1e5


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """``backsim compare`` on the canonical case, once for this module."""
    out = tmp_path_factory.mktemp("servo")
    assert main(["compare", str(CASE), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    series = {v: pd.read_csv(out / v / "timeseries.csv") for v in summary["variants"]}
    return {"summary": summary, "series": series, "out": out}


def variant(study: dict[str, Any], name: str) -> dict[str, Any]:
    return study["summary"]["variants"][name]


def column(study: dict[str, Any], name: str, var: str, unit: str) -> tuple[np.ndarray, np.ndarray]:
    frame = study["series"][name]
    return frame["time [s]"].to_numpy(), frame[f"{var} [{unit}]"].to_numpy()


def test_energy_in_table1_whole_cycle(study: dict[str, Any]) -> None:
    assert variant(study, "table1")["energy_in_J"] == pytest.approx(7029.0, rel=0.03)


def test_energy_in_table1_working_stroke(study: dict[str, Any]) -> None:
    working = variant(study, "table1")["phases"]["working"]
    assert (working["start_s"], working["end_s"]) == (0.0, 1.2)
    assert working["energy_in_J"] == pytest.approx(3487.0, rel=0.03)


def test_return_stroke_draws_as_much_as_the_working_stroke(study: dict[str, Any]) -> None:
    phases = variant(study, "table1")["phases"]
    work, ret = phases["working"]["energy_in_J"], phases["return"]["energy_in_J"]
    assert abs(ret - work) <= 0.03 * max(work, ret)
    assert work + ret == pytest.approx(variant(study, "table1")["energy_in_J"], rel=1e-9)


def test_energy_in_table2_whole_cycle(study: dict[str, Any]) -> None:
    assert variant(study, "table2")["energy_in_J"] == pytest.approx(4323.0, rel=0.03)


def test_reduction_table1_to_table2(study: dict[str, Any]) -> None:
    comparison = study["summary"]["comparison"]
    assert comparison["baseline"] == "table1"
    assert comparison["reduction_pct"]["table2"] == pytest.approx(38.0, abs=2.0)
    e1, e2 = (variant(study, v)["energy_in_J"] for v in ("table1", "table2"))
    assert comparison["reduction_pct"]["table2"] == pytest.approx(100 * (e1 - e2) / e1)


def test_peak_pressure_at_the_load_impact(study: dict[str, Any]) -> None:
    peak = variant(study, "table1")["peaks"]["p_A"]
    assert peak["unit"] == "Pa"
    assert peak["max"] / BAR == pytest.approx(185.0, abs=5.0)
    assert 0.1 < peak["t_max_s"] < 0.2  # just after the load sets in at 0.1 s


def test_pressures_during_the_working_stroke(study: dict[str, Any]) -> None:
    t, p_a = column(study, "table1", "p_A", "Pa")
    _, p_b = column(study, "table1", "p_B", "Pa")
    assert np.interp(0.8, t, p_a) / BAR == pytest.approx(167.0, abs=5.0)
    assert np.interp(0.8, t, p_b) / BAR == pytest.approx(34.0, abs=5.0)


def valve_violations(study: dict[str, Any], name: str) -> list[dict[str, Any]]:
    return [v for v in variant(study, name)["violations"] if v["variable"] == "x_V"]


def test_valve_opening_beyond_100_percent_is_reported_for_table1(study: dict[str, Any]) -> None:
    found = valve_violations(study, "table1")
    assert found, "Table 1 opens the valve beyond 100 %: a violation must be reported"
    for v in found:
        assert abs(v["extreme"]) > 1.0
        assert v["t_end_s"] > v["t_start_s"]
        assert v["limit"] == (1.0 if v["bound"] == "upper" else -1.0)
        assert "case" in v["sources"]
    assert {v["bound"] for v in found} == {"upper", "lower"}
    assert max(abs(v["extreme"]) for v in found) == pytest.approx(2.23, abs=0.05)


def test_no_valve_violation_for_table2(study: dict[str, Any]) -> None:
    assert valve_violations(study, "table2") == []
    assert abs(variant(study, "table2")["peaks"]["x_V"]["min"]) <= 1.0


def test_limits_are_reported_once_with_both_sources(study: dict[str, Any]) -> None:
    for name in ("table1", "table2"):
        keys = [
            (v["variable"], v["bound"], v["t_start_s"]) for v in variant(study, name)["violations"]
        ]
        assert len(keys) == len(set(keys))
    assert all(v["sources"] == ["case", "model"] for v in valve_violations(study, "table1"))


def test_the_summary_says_whether_compiled_code_ran(study: dict[str, Any]) -> None:
    assert isinstance(study["summary"]["compiled_code"], bool)


@pytest.mark.parametrize("name", ["table1", "table2"])
def test_energy_balance_closes(study: dict[str, Any], name: str) -> None:
    kinds = ["E_mech", "E_friction", "E_throttle", "E_leakage", "E_tank", "E_kinetic",
             "E_compression"]  # fmt: skip
    frame = study["series"][name]
    final = {k: frame[f"{k} [J]"].iloc[-1] - frame[f"{k} [J]"].iloc[0] for k in ["E_in", *kinds]}
    assert sum(final[k] for k in kinds) == pytest.approx(final["E_in"], rel=1e-3)
    v = variant(study, name)
    assert abs(v["unaccounted_J"]) <= 1e-3 * v["energy_in_J"]
    assert v["energy_mech_J"] + v["losses_total_J"] == pytest.approx(v["energy_in_J"], rel=1e-3)


def test_one_build_for_all_variants(study: dict[str, Any]) -> None:
    t1, t2 = variant(study, "table1"), variant(study, "table2")
    assert t1["build_s"] == t2["build_s"] == study["summary"]["build_s"]
    assert t1["simulate_s"] > 0 and t2["simulate_s"] > 0


@pytest.mark.filterwarnings("ignore::backsim.compiler.smoothness.NonSmoothWarning")
def test_the_composed_drive_gives_the_same_study(tmp_path: Path) -> None:
    """The case may name the drive built from library components instead."""
    from backsim.studies.case import load_case
    from backsim.studies.evaluate import evaluate

    text = CASE.read_text(encoding="utf-8").replace('name = "servo-flat"', 'name = "servo"')
    path = tmp_path / "composed.toml"
    path.write_text(text, encoding="utf-8")
    run = evaluate(load_case(path), ["table1"]).runs[0]
    assert run.total.energy_in == pytest.approx(7061.0, rel=1e-3)
    assert [v.variable for v in run.violations] == ["x_V", "x_V"]
