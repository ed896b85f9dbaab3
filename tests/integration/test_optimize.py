"""``backsim optimize``: constrained sizing of the servo drive, derivative-free.

The acceptance run of the issue (five design parameters, target <= 3500 J) takes a few
minutes; here a shorter version: three design parameters, few starts and simulations,
which must still find a design that breaks no limit and draws less than Table 2.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pytest

from backsim.studies.case import CaseError, load_case
from backsim.studies.optimize import (
    parse_constraint,
    parse_design_option,
    parse_figure,
    settings_from_case,
)
from conftest import SERVO_CASE, invoke

CASE = SERVO_CASE
TABLE2_J = 4341.3  # energy drawn by the Table 2 design (README, test_servo_study)
OPTIMUM_KEYS = {
    "design", "energy_in_J", "violations", "active_constraints", "method", "evaluations",
    "comparison", "feasible", "constraints", "bounds", "objective", "starts",
}  # fmt: skip


@pytest.fixture(scope="module")
def case():  # type: ignore[no-untyped-def]
    return load_case(CASE)


# -- the problem as written --------------------------------------------------------------


def test_design_bounds_take_units(case) -> None:  # type: ignore[no-untyped-def]
    a = parse_design_option(case, "A_p=3cm^2:10cm^2")
    assert (a.name, a.unit, a.display_unit) == ("A_p", "m^2", "cm^2")
    assert a.lower == pytest.approx(3e-4) and a.upper == pytest.approx(1e-3)
    assert not a.log
    assert a.shown(6.08e-4) == pytest.approx(6.08)
    p = parse_design_option(case, "p_S=100bar:300bar")
    assert (p.lower, p.upper, p.display_unit) == (pytest.approx(1e7), pytest.approx(3e7), "bar")
    c = parse_design_option(case, "c_V=2e-8:5e-7")  # bare numbers: the model's unit
    assert c.unit == "m^3/(s*Pa^0.5)" and c.log  # a span of 25: searched on a log scale
    assert c.to_value(0.0) == pytest.approx(2e-8) and c.to_value(1.0) == pytest.approx(5e-7)
    assert c.to_coordinate(c.to_value(0.37)) == pytest.approx(0.37)


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("A_p", "got 'A_p'"),
        ("A_p=3cm^2", "got 'A_p=3cm^2'"),
        ("Ap=3cm^2:10cm^2", "no parameter 'Ap'; did you mean A_p?"),
        ("A_p=3bar:10bar", "dimension"),
        ("A_p=10cm^2:3cm^2", "lower bound is not below"),
        ("omega_V=50Hz:300Hz", "Hz and rad/s differ by 2*pi"),
    ],
)
def test_bad_design_bounds_are_case_errors(case, text: str, problem: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(CaseError) as info:
        parse_design_option(case, text)
    assert info.value.key == "--design"
    assert problem in str(info.value)


def test_figures_and_constraints(case) -> None:  # type: ignore[no-untyped-def]
    f = parse_figure(case, "energy_in")
    assert (f.kind, f.unit, f.phase) == ("energy_in", "J", "")
    assert parse_figure(case, "energy_in(return)").phase == "return"
    g = parse_figure(case, "max(abs(x_V))")
    assert (g.kind, g.variable, g.absolute) == ("max", "x_V", True)
    c = parse_constraint(case, "max(p_A) <= 180 bar")
    assert (c.op, c.value, c.scale) == ("<=", pytest.approx(1.8e7), pytest.approx(1.8e7))
    d = parse_constraint(case, "min(p_B) >= 5e5")  # a bare number: the variable's unit
    assert (d.op, d.value) == (">=", 5e5)
    for text, key_problem in [
        ("max(p_Q) <= 1 bar", "no variable 'p_Q'"),
        ("max(p_A) < 180 bar", "cannot read"),
        ("max(p_A) <= 180 kg", "dimension"),
        ("energy_in(dwell) <= 1 kJ", "no phase 'dwell'"),
        ("median(p_A) <= 1 bar", "unknown figure"),
    ]:
        with pytest.raises(CaseError) as info:
            parse_constraint(case, text)
        assert info.value.key == "--constraint"
        assert key_problem in str(info.value), text


def test_study_table_of_the_case_file(tmp_path: Path) -> None:
    text = CASE.read_text(encoding="utf-8") + (
        '\n[study.optimize]\nstarts = 3\nmax_evals = 90\nvariant = "table2"\n'
        'constraints = ["max(p_A) <= 190 bar"]\n'
        '[study.optimize.design]\nA_p = ["5 cm^2", "9 cm^2"]\np_S = ["150 bar", "250 bar"]\n'
    )
    path = tmp_path / "case.toml"
    path.write_text(text, encoding="utf-8")
    case = load_case(path)
    s = settings_from_case(case)
    assert [d.name for d in s.design] == ["A_p", "p_S"]
    assert (s.starts, s.max_evals, s.variant, s.method) == (3, 90, "table2", "cobyqa")
    assert [c.text for c in s.constraints] == ["max(p_A) <= 190 bar"]
    # The command line replaces entries of the table.
    t = settings_from_case(case, starts=5, design=(parse_design_option(case, "alpha=0.4:1"),))
    assert t.starts == 5 and [d.name for d in t.design] == ["alpha"]

    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("max_evals = 90", "max_evalz = 90"), encoding="utf-8")
    with pytest.raises(CaseError) as info:
        settings_from_case(load_case(bad))
    assert info.value.key == "study.optimize.max_evalz"


def test_the_study_type_takes_the_options_of_the_command_line(case) -> None:  # type: ignore[no-untyped-def]
    from backsim.studies.study import study_type

    study = study_type("optimize", case)
    plan = study.read_settings(
        case,
        {},
        {"design": ["A_p=3cm^2:10cm^2"], "starts": 2, "max_evals": 10, "workers": 1,
         "pareto": "A_p:max", "jit": False, "objective": None},
    )  # fmt: skip
    assert (plan.problem.starts, plan.problem.max_evals, plan.problem.jit) == (2, 10, False)
    assert plan.workers == 1 and plan.pareto == ("A_p", True)
    assert plan.problem.objective.text == "energy_in"
    for overrides, key in [
        ({"workers": 0}, "--workers"),
        ({"method": "nelder-mead"}, "--method"),
        ({"time_limit_s": -1.0}, "--time-limit"),
        ({"seed": -1}, "--seed"),
        ({"pareto": "alpha"}, "--pareto"),
    ]:
        with pytest.raises(CaseError) as info:
            study.read_settings(case, {}, {"design": ["A_p=3cm^2:10cm^2"], **overrides})
        assert info.value.key == key


@pytest.mark.parametrize(
    "argv",
    [
        ["--design", "A_p=3cm^2"],
        ["--design", "A_p=3bar:10bar"],
        ["--design", "A_p=3cm^2:10cm^2", "--design", "A_p=4cm^2:9cm^2"],
        [],  # no design at all
        ["--design", "A_p=3cm^2:10cm^2", "--starts", "0"],
        ["--design", "A_p=3cm^2:10cm^2", "--pareto", "alpha"],
    ],
)
def test_cli_bad_arguments_exit_2_in_one_paragraph(argv: list[str], tmp_path: Path) -> None:
    code, stdout, err = invoke("optimize", str(CASE), *argv, "--out", str(tmp_path))
    assert code == 2, err
    assert stdout == ""
    assert err.startswith("backsim: error: ") and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "optimum.json").exists()


# -- a short optimization ----------------------------------------------------------------

SHORT = [
    "--design", "A_p=4cm^2:9cm^2",
    "--design", "alpha=0.4:1",
    "--design", "p_S=120bar:250bar",
    "--variant", "table2",
    "--starts", "2",
    "--max-evals", "70",
    "--constraint", "max(p_A) <= 190 bar",
    "--pareto", "A_p",
    "--jit",  # compiled model code, as a user with a C compiler gets it
    "--quiet",
]  # fmt: skip


@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int, str, dict]:
    out = tmp_path_factory.mktemp("optimize")
    code, stdout, err = invoke("optimize", str(CASE), *SHORT, "--out", str(out))
    assert code == 0, err
    data = json.loads((out / "optimum.json").read_text(encoding="utf-8"))
    return out, code, stdout, data


@pytest.mark.slow
def test_short_optimization_beats_table2_without_violation(short_run) -> None:  # type: ignore[no-untyped-def]
    _, _, _, data = short_run
    assert OPTIMUM_KEYS <= set(data)
    assert data["feasible"] is True
    assert data["violations"] == []
    assert data["energy_in_J"] < TABLE2_J - 100
    assert data["method"]["name"] == "COBYQA" and data["method"]["derivative_free"]
    assert data["method"]["starts"] == 2 and data["method"]["seed"] == 0
    assert isinstance(data["method"]["compiled_code"], bool)  # what ran
    assert 0 < data["evaluations"] <= 70
    assert set(data["design"]) == {"A_p", "alpha", "p_S"}
    for name, (lo, hi) in data["bounds"].items():
        assert lo <= data["design"][name] <= hi
    # The other parameters come from the variant named: c_V and omega_V of Table 2.
    t2 = load_case(CASE).variant("table2").parameters
    assert data["parameters"]["c_V"] == t2["c_V"] and data["parameters"]["omega_V"] == t2["omega_V"]


def test_short_optimization_constraints_and_active_set(short_run) -> None:  # type: ignore[no-untyped-def]
    _, _, _, data = short_run
    cons = data["constraints"]
    for name in ("x_V >= -1", "x_V <= 1", "p_A <= p_S", "p_B >= p_T", "x_p <= s"):
        assert name in cons
    assert all(c["value"] <= 1e-9 for c in cons.values())  # every limit holds
    active = data["active_constraints"]
    # A converged optimum of this problem sits on a limit or a bound; the short run may
    # stop at its evaluation budget before it gets there.
    assert active or data["evaluations"] >= 70
    for name in active:
        assert name in cons or name.endswith("bound)")
        if name in cons:
            assert abs(cons[name]["value"]) <= data["method"]["active_tolerance"]
    assert "x_p >= 0 m" not in active  # prescribed: the same for every design
    # The extra constraint holds over the optimum's whole cycle.
    assert data["extra_constraints"] == ["max(p_A) <= 190 bar"]
    assert cons["max(p_A) <= 190 bar"]["value"] <= 0
    series = pd.read_parquet(short_run[0] / "optimum" / "timeseries.parquet")
    assert series["p_A"].max() <= 190e5
    assert series["x_V"].abs().max() <= 1 + 1e-9


def test_constraint_values_of_a_simulated_design(case) -> None:  # type: ignore[no-untyped-def]
    from backsim.studies.evaluate import evaluate
    from backsim.studies.optimize import Settings, measure

    design = (parse_design_option(case, "A_p=3cm^2:10cm^2"),)
    settings = Settings(
        design=design,
        objective=parse_figure(case, "energy_in"),
        constraints=(parse_constraint(case, "max(p_A) <= 150 bar"),),
    )
    study = evaluate(case)
    t1, t2 = study.run("table1"), study.run("table2")
    objective, values, feasible = measure(t2, settings)
    assert objective == pytest.approx(t2.total.energy_in)
    peak = t2.result.extreme("p_A").max  # located between output points
    assert peak >= float(t2.result["p_A"].max())
    assert values["max(p_A) <= 150 bar"] == pytest.approx((peak - 150e5) / 150e5)
    assert not feasible  # only the extra constraint is broken
    assert all(v <= 1e-9 for k, v in values.items() if k != "max(p_A) <= 150 bar")
    # Table 1 opens its valve to 137 % and -223 %: normalized by the limit 1.
    _, v1, f1 = measure(t1, settings)
    x_v = t1.result.extreme("x_V")
    assert v1["x_V <= 1"] == pytest.approx(x_v.max - 1.0)
    assert v1["x_V >= -1"] == pytest.approx(-1.0 - x_v.min)
    assert x_v.max > float(t1.result["x_V"].max())  # the peak lies between output points
    assert not f1
    # Pressure bounds follow p_S: divided by the supply pressure.
    p_s = t2.variant.parameters["p_S"]
    assert values["p_A <= p_S"] == pytest.approx((peak - p_s) / p_s)


def test_short_optimization_compares_every_variant(short_run) -> None:  # type: ignore[no-untyped-def]
    _, _, stdout, data = short_run
    comp = data["comparison"]
    assert set(comp) == {"table1", "table2"}
    assert comp["table1"]["violations"] == 2 and comp["table1"]["feasible"] is False
    assert comp["table2"]["violations"] == 0
    assert comp["table2"]["energy_in_J"] == pytest.approx(TABLE2_J, abs=0.5)
    assert comp["table2"]["optimum_change_pct"] < 0
    for word in ("COBYQA", "optimum", "table1", "table2", "active constraints", "energy in"):
        assert word in stdout


def test_short_optimization_files(short_run) -> None:  # type: ignore[no-untyped-def]
    out, _, _, data = short_run
    evals = pd.read_csv(out / "evaluations.csv")
    assert len(evals) == data["evaluations"]
    assert {"evaluation", "start", "A_p", "alpha", "p_S", "objective", "feasible"} <= set(
        evals.columns
    )
    best = evals[evals["evaluation"] == data["best_evaluation"]].iloc[0]
    assert best["objective"] == pytest.approx(data["objective_value"])
    assert math.isclose(evals[evals["feasible"]]["objective"].min(), data["objective_value"])
    for name in ("optimum", "table1", "table2"):
        assert (out / name / "timeseries.parquet").stat().st_size > 0
    pareto = json.loads((out / "pareto.json").read_text(encoding="utf-8"))
    assert pareto["x"]["name"] == "A_p" and pareto["front"]
    xs = [p["x"] for p in pareto["front"]]
    ys = [p["y"] for p in pareto["front"]]
    assert xs == sorted(xs) and ys == sorted(ys, reverse=True)  # a front of two minima
    assert (out / "pareto.png").stat().st_size > 0


def test_report_of_an_optimize_folder(short_run) -> None:  # type: ignore[no-untyped-def]
    out = short_run[0]
    code, _, err = invoke("report", str(out))
    assert code == 0, err
    page = (out / "report.html").read_text(encoding="utf-8")
    for needle in ('id="optimum"', 'id="pareto-plot"', 'id="series-select"', "COBYQA"):
        assert needle in page, needle


def test_no_figures_leaves_out_the_pareto_figure(tmp_path: Path) -> None:
    argv = [
        "--design", "A_p=5cm^2:8cm^2", "--variant", "table2", "--starts", "1",
        "--max-evals", "3", "--workers", "1", "--pareto", "A_p", "--no-figures", "--jit",
    ]  # fmt: skip
    code, stdout, err = invoke("optimize", str(CASE), *argv, "--out", str(tmp_path))
    assert code == 0, err
    assert "backsim: start 1/1: 3 simulations" in err  # progress without --quiet
    assert (tmp_path / "pareto.json").is_file() and not (tmp_path / "pareto.png").exists()
    assert f"wrote 9 files to {tmp_path}:" in stdout
    assert json.loads((tmp_path / "optimum.json").read_text(encoding="utf-8"))["pareto"]


def _without_timing(data: object) -> object:
    """``data`` with every wall-time figure left out (``seconds``, keys ending in ``_s``)."""
    if isinstance(data, dict):
        return {
            k: _without_timing(v)
            for k, v in data.items()
            if not (str(k).endswith("_s") or k == "seconds")
        }
    if isinstance(data, list):
        return [_without_timing(v) for v in data]
    return data


def test_the_same_command_gives_the_same_optimum(tmp_path: Path) -> None:
    # No wall-clock limit decides anything: two runs of one command agree to the bit.
    argv = [
        "--design", "A_p=5cm^2:8cm^2", "--design", "alpha=0.5:1", "--variant", "table2",
        "--starts", "2", "--max-evals", "12", "--workers", "1", "--jit", "--quiet",
    ]  # fmt: skip
    results = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        code, _, err = invoke("optimize", str(CASE), *argv, "--out", str(out))
        assert code == 0, err
        results.append(json.loads((out / "optimum.json").read_text(encoding="utf-8")))
    assert _without_timing(results[0]) == _without_timing(results[1])
