"""The ``backsim`` command line: run, compare, check; files, exit codes, messages."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow.parquet as pq
import pytest

from backsim.io import atomic_write
from conftest import SERVO_CASE, invoke

CASE = SERVO_CASE

VARIANT_KEYS = {
    "energy_in_J", "energy_mech_J", "losses_J", "efficiency", "phases", "peaks",
    "violations", "build_s", "simulate_s",
}  # fmt: skip


@pytest.fixture(scope="module")
def run_out(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int, str]:
    out = tmp_path_factory.mktemp("run")
    code, stdout, _ = invoke("run", str(CASE), "--variant", "table2", "--out", str(out))
    return out, code, stdout


@pytest.fixture(scope="module")
def compare_out(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int, str]:
    out = tmp_path_factory.mktemp("compare")
    code, stdout, _ = invoke("compare", str(CASE), "--out", str(out))
    return out, code, stdout


def test_run_writes_summary_series_and_figures(run_out: tuple[Path, int, str]) -> None:
    out, code, _ = run_out
    assert code == 0
    for name in ("timeseries.csv", "timeseries.parquet", "duty_cycle.png", "valve.png"):
        assert (out / "table2" / name).stat().st_size > 0, name
    assert (out / "friction.png").stat().st_size > 0
    assert not (out / "table1").exists()
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert list(summary["variants"]) == ["table2"]
    t2 = summary["variants"]["table2"]
    assert VARIANT_KEYS <= set(t2)
    assert set(t2["losses_J"]) == {
        "friction",
        "throttle",
        "leakage",
        "tank",
        "compression",
        "kinetic",
    }
    assert set(t2["phases"]) == {"working", "return"}
    assert {"energy_in_J", "energy_mech_J", "losses_J"} <= set(t2["phases"]["working"])
    assert not list(out.rglob("*.tmp")), "temporary files left behind"


def test_run_prints_a_summary_table(run_out: tuple[Path, int, str]) -> None:
    _, _, stdout = run_out
    for text in (
        "energy in [J]",
        "mechanical out [J]",
        "loss: throttle [J]",
        "efficiency [%]",
        "working stroke",
        "return stroke",
        "total",
        "violations (0)",
    ):
        assert text in stdout, text


def test_time_series_files_agree(run_out: tuple[Path, int, str]) -> None:
    out, _, _ = run_out
    csv = pd.read_csv(out / "table2" / "timeseries.csv")
    table = pq.read_table(out / "table2" / "timeseries.parquet")
    assert "p_A [Pa]" in csv.columns and "time [s]" in csv.columns
    assert table.schema.field("p_A").metadata == {b"unit": b"Pa"}
    assert table.num_rows == len(csv)
    assert table.column("E_in").to_numpy()[-1] == pytest.approx(csv["E_in [J]"].iloc[-1])


def test_compare_prints_variants_side_by_side(compare_out: tuple[Path, int, str]) -> None:
    out, code, stdout = compare_out
    assert code == 0
    assert "== comparison (baseline: table1) ==" in stdout
    assert "reduction vs table1 [%]" in stdout
    row = next(line for line in stdout.splitlines() if line.startswith("reduction vs"))
    assert float(row.split()[-1]) == pytest.approx(38.5, abs=1.0)
    assert "x_V       upper" in stdout  # the violation, with its window and extreme
    assert (out / "comparison.png").stat().st_size > 0
    for v in ("table1", "table2"):
        assert (out / v / "timeseries.parquet").exists()
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert set(summary["comparison"]["reduction_pct"]) == {"table1", "table2"}
    for v in summary["variants"].values():
        assert VARIANT_KEYS <= set(v)


def test_check_shows_the_structure_without_simulating(tmp_path: Path) -> None:
    code, stdout, _ = invoke("check", str(CASE))
    assert code == 0
    assert "states of the inverse model" in stdout
    lines = {line.split()[0]: line.split() for line in stdout.splitlines() if line.strip()}
    # differentiated 5 times, relative degree 5 (paper: spool 2, pressure 1, mass 2), the
    # filter supplies 6; the load force is a given input (no relative degree).
    assert lines["x_p"][1:4] == ["5", "5", "6"]
    assert lines["F_ext"][1:4] == ["3", "-", "5"]
    assert "algebraic loops (3)" in stdout
    assert "x_V" in stdout and "tear variables" in stdout


def broken(tmp_path: Path, old: str, new: str) -> Path:
    text = CASE.read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "broken.toml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize("command", ["run", "compare", "check"])
def test_a_broken_case_exits_2_with_one_paragraph(tmp_path: Path, command: str) -> None:
    path = broken(tmp_path, 'A_p = "6.08e-4 m^2"', 'A_p = "6.08 bar"')
    code, _, stderr = invoke(
        command, str(path), *(["--out", str(tmp_path / "o")] if command != "check" else [])
    )
    assert code == 2
    assert stderr.startswith("backsim: error: ") and stderr.count("\n") == 1
    assert str(path) in stderr and "variants.table2.A_p" in stderr
    assert "Traceback" not in stderr
    assert not (tmp_path / "o").exists()


def test_missing_case_file_exits_2(tmp_path: Path) -> None:
    code, _, stderr = invoke("run", str(tmp_path / "nothere.toml"))
    assert code == 2 and "no such file" in stderr


def test_unknown_variant_exits_2(tmp_path: Path) -> None:
    code, _, stderr = invoke("run", str(CASE), "--variant", "table3", "--out", str(tmp_path))
    assert code == 2 and "no variant 'table3'" in stderr and "table2" in stderr


def test_build_error_exits_2(tmp_path: Path) -> None:
    """A position reference without its filter cannot be differentiated 5 times."""
    path = broken(
        tmp_path,
        'unit = "m"\nfilter = { kind = "CriticalDamping", order = 5, f_cut = "20 Hz", '
        "normalized = true }",
        'unit = "m"',
    )
    code, _, stderr = invoke("check", str(path))
    assert code == 2
    assert stderr.startswith("backsim: error: ") and "Traceback" not in stderr
    assert "x_p" in stderr


def test_simulation_error_exits_2(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import backsim.studies.evaluate as ev
    from backsim.simulate.errors import SimulationError

    def fail(*args: Any, **kwargs: Any) -> None:
        raise SimulationError("variant 'table1': the integrator failed at t = 0.5 s", time=0.5)

    monkeypatch.setattr(ev, "evaluate", fail)
    code, _, stderr = invoke("compare", str(CASE), "--out", str(tmp_path / "o"))
    assert code == 2 and "t = 0.5 s" in stderr
    assert not (tmp_path / "o").exists()


def test_help_and_usage(tmp_path: Path) -> None:
    for command in ("run", "compare", "check"):
        code, stdout, _ = invoke(command, "--help")
        assert code == 0 and "CASE" in stdout
    code, _, _ = invoke()
    assert code == 2


def test_atomic_write_leaves_old_file_or_nothing(tmp_path: Path) -> None:
    target = tmp_path / "a.txt"

    def broken_writer(tmp: Path) -> None:
        tmp.write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_write(target, broken_writer)
    assert not target.exists() and list(tmp_path.iterdir()) == []
    atomic_write(target, lambda tmp: tmp.write_text("one"))
    with pytest.raises(RuntimeError):
        atomic_write(target, broken_writer)
    assert target.read_text() == "one" and list(tmp_path.iterdir()) == [target]


def test_a_run_that_fails_keeps_its_results_up_to_the_failure(tmp_path: Path) -> None:
    # An overlapped valve (x_o = +1 %) with a steady 5 kN load: when the piston reverses,
    # the spool must cross its dead band, where no opening gives the required flow.
    path = broken(tmp_path, 'x_o = "-1 %"', 'x_o = "1 %"')
    text = path.read_text(encoding="utf-8").replace(
        'steps = [[0.1, "10 kN"], [1.1, "0 kN"]]', 'value = "5 kN"'
    )
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "o"
    code, _, stderr = invoke("run", str(path), "--out", str(out))
    assert code == 2, stderr
    assert "ceases to exist" in stderr and "x_V" in stderr
    partial = out / "table1" / "partial_timeseries.csv"
    assert str(partial) in " ".join(stderr.split())
    import pandas as pd

    frame = pd.read_csv(partial)
    assert 1.1 < frame["time [s]"].iloc[-1] < 1.2
    assert frame.drop(columns="jump").notna().all().all()  # jump: empty but at jumps


def test_check_reports_the_relative_degree_found_after_a_cancellation(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # u cancels in y' of x1' = x2 + u, x2' = -x1 - u, y = x1 + x2: relative degree 2,
    # not the 1 the structure suggests (hand derivation: y'' = -y - 2u).
    (tmp_path / "cancel_plant.py").write_text(
        "import backsim as bs\n"
        "class Cancelling(bs.Component):\n"
        "    def __init__(self):\n"
        "        super().__init__('plant')\n"
        "        self.u = self.input('u')\n"
        "        self.y = self.output('y')\n"
        "        x1, x2 = self.variable('x1'), self.variable('x2')\n"
        "        e = self.variable('E', unit='J', fixed=True)\n"
        "        self.equations(bs.der(x1) == x2 + self.u, bs.der(x2) == -x1 - self.u,\n"
        "                       self.y == x1 + x2, bs.der(e) == self.u * self.y)\n",
        encoding="utf-8",
    )
    case = tmp_path / "case.toml"
    case.write_text(
        'title = "cancelling plant"\n'
        '[model]\nname = "Cancelling"\nfile = "cancel_plant.py"\nfree = ["u"]\n[parameters]\n'
        "[duty_cycle.y]\n"
        "steps = [[0.1, 1.0]]\n"
        'filter = { kind = "CriticalDamping", order = 3, f_cut = "2 Hz" }\n'
        '[report]\nenergy_in = "E"\n'
        '[simulation]\nt_end = "1 s"\noutput_step = "10 ms"\ninit = "start"\n',
        encoding="utf-8",
    )
    code, stdout, stderr = invoke("check", str(case))
    assert code == 0, stderr
    row = next(line.split() for line in stdout.splitlines() if line.startswith("y "))
    assert row[1:3] == ["2", "2"]  # differentiated twice, relative degree 2
    assert "cancellation: u, der(x1), der(x2) cancel in" in stderr


def test_run_and_compare_share_their_options() -> None:
    for command, chosen in (("run", "--variant NAME"), ("compare", "--baseline NAME")):
        code, stdout, _ = invoke(command, "--help")
        assert code == 0
        for flag in (chosen, "--jit, --no-jit", "--no-figures", "--out DIR"):
            assert flag in stdout, (command, flag)
        assert stdout.count("(default") >= 4, stdout  # each option says its default


def test_every_option_of_every_command_says_its_default_and_unit() -> None:
    from backsim.cli.main import parser

    commands = next(
        a for a in parser()._actions if isinstance(a, argparse._SubParsersAction)
    ).choices
    assert set(commands) >= {"run", "compare", "check", "sweep", "optimize", "report"}
    words: dict[str, set[str]] = {}
    for name, sub in commands.items():
        for action in sub._actions:
            if not action.option_strings or action.dest == "help":
                continue
            text = " ".join((action.help or "").split())
            assert "default" in text, (name, action.option_strings, text)
            if action.metavar == "S":  # a time: in seconds
                assert "second" in text or "[s]" in text or " in s" in text, (name, text)
            words.setdefault(action.option_strings[0], set()).add(action.dest)
    # The same flag means the same setting in every command.
    assert all(len(dests) == 1 for dests in words.values()), words
    for flag in ("--time-limit", "--jit", "--quiet", "--workers", "--out", "--no-figures"):
        assert flag in words, flag


def test_compare_against_another_baseline(tmp_path: Path) -> None:
    out = tmp_path / "o"
    code, stdout, stderr = invoke(
        "compare", str(CASE), "--baseline", "table2", "--no-figures", "--no-jit", "--out", str(out)
    )
    assert code == 0, stderr
    assert "== comparison (baseline: table2) ==" in stdout
    row = next(line for line in stdout.splitlines() if line.startswith("reduction vs table2"))
    # Table 1 draws 7060.99 J, Table 2 4341.29 J: (4341.29 - 7060.99) / 4341.29 = -62.6 %.
    assert [float(x) for x in row.split()[-2:]] == pytest.approx([-62.65, 0.0], abs=0.1)
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["comparison"]["baseline"] == "table2"
    assert not list(out.rglob("*.png"))


def test_a_study_compare_table_is_refused(tmp_path: Path) -> None:
    path = broken(tmp_path, "[report]", '[study.compare]\nvariants = ["table1"]\n\n[report]')
    code, _, stderr = invoke("run", str(path), "--out", str(tmp_path / "o"))
    assert code == 2 and "study.compare.variants" in stderr and "--variant" in stderr
    assert not (tmp_path / "o").exists()
