"""Large measured tables: sampled Tables (CasADi interpolants), fast CSV reading, the
size guard, and the servo case driven by a 1e6-sample duty cycle read from a CSV file."""

from __future__ import annotations

import csv
import re
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from backsim.compiler.errors import BuildError
from backsim.library import signals
from backsim.library.signals import SAMPLED_ABOVE, Filter, Table, TableError, TableTooLarge
from backsim.simulate import jit
from backsim.studies.case import CaseError, load_case
from backsim.studies.evaluate import build_simulator, evaluate
from conftest import ROOT

ROOT = ROOT
CASE = ROOT / "examples" / "servo_hydraulic" / "case.toml"
#: The canonical case's position reference [s, m] (its [duty_cycle.x_p] points).
REFERENCE = np.array([[0.0, 0.0], [0.1, 0.0], [1.1, 0.23], [1.2, 0.23], [1.4875, 0.0], [1.6, 0.0]])
POINTS_LINE = re.compile(r"^points = \[\[0\.0, 0\.0\].*$", re.M)


def _functions(table: Table) -> ca.Function:
    """``t -> (y, y', y'')`` of ``table`` as one CasADi function (the SX graph the
    compiler gets), mapped over a row of times; ``t_seg = t`` (no breakpoint is hit)."""
    t = ca.SX.sym("t")
    none = ca.SX(0, 1)
    outs = [table.derivative(k, t, t, none) for k in range(3)]
    return ca.Function("table", [t], outs)


def _slopes(q: np.ndarray, times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The slope of numpy.interp's polyline at ``q`` (no knot), 0 outside."""
    j = np.clip(np.searchsorted(times, q, side="right"), 1, times.size - 1)
    s = (values[j] - values[j - 1]) / (times[j] - times[j - 1])
    return np.where((q < times[0]) | (q > times[-1]), 0.0, s)


# -- the sampled table: closed form ------------------------------------------------------


def test_sampled_table_equals_numpy_interp_and_its_slope() -> None:
    rng = np.random.default_rng(7)
    times = np.cumsum(rng.uniform(1e-4, 2e-3, 20_000))  # non-uniform, as measured
    values = np.cumsum(rng.normal(size=times.size)) * 1e-3
    table = Table(times, values)
    assert table.sampled and table.supplies == 0 and table.breakpoints() == ()
    # random times inside, and beyond both ends (constant extrapolation)
    q = rng.uniform(times[0] - 1.0, times[-1] + 1.0, 5_000)
    y, dy, d2y = (np.asarray(r).ravel() for r in _functions(table).map(q.size)(q[None, :]))
    scale = np.max(np.abs(values))
    np.testing.assert_allclose(y, np.interp(q, times, values), rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(dy, _slopes(q, times, values), rtol=1e-12, atol=1e-12)
    assert np.all(d2y == 0.0)
    # at the points themselves, the stored numbers come back
    at_knots = np.asarray(_functions(table).map(100)(times[None, :100])[0]).ravel()
    np.testing.assert_allclose(at_knots, values[:100], rtol=0, atol=1e-15 * scale)


def test_exact_and_sampled_tables_give_the_same_values() -> None:
    rng = np.random.default_rng(3)
    times = np.sort(rng.uniform(0.0, 10.0, 200))
    values = rng.normal(size=times.size)
    exact, sampled = Table(times, values), Table(times, values, sampled=True)
    assert not exact.sampled and exact.supplies == 1 and exact.breakpoints() == exact.times
    q = rng.uniform(-1.0, 11.0, 500)
    q = q[np.min(np.abs(q[:, None] - times[None, :]), axis=1) > 1e-9]  # off the knots
    ye = exact.evaluate(np.sort(q))
    ys = np.asarray(_functions(sampled).map(q.size)(np.sort(q)[None, :])[0]).ravel()
    np.testing.assert_allclose(ys, ye, rtol=0, atol=1e-12)


def test_the_rule_for_sampled_tables() -> None:
    small = np.linspace(0.0, 1.0, SAMPLED_ABOVE)
    large = np.linspace(0.0, 1.0, SAMPLED_ABOVE + 1)
    assert not Table(small, small).sampled and Table(large, large).sampled
    assert Table(small, small, sampled=True).breakpoints() == ()
    assert Table(large, large, sampled=False).breakpoints() == tuple(large)
    assert "sampled table" in Table(large, large).describe()
    assert "1,001 points" in Table(large, large, source="m.csv", column="x").describe()
    advice = Table(large, large).advice(2)
    assert "filter of order >= 2" in advice and "sampled = false" in advice
    with pytest.raises(ValueError, match="sampled must be True, False or None"):
        Table(small, small, sampled="yes")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"strictly increasing; times\[2\]"):
        Table(np.array([0.0, 1.0, 1.0]), np.zeros(3))
    # a filter supplies its order on top: 5 for a sampled table, 6 for an exact one
    assert Filter(Table(large, large), 5, 20.0).supplies == 5
    assert Filter(Table(small, small), 5, 20.0).supplies == 6


def test_a_sampled_table_differentiated_without_a_filter_is_refused(tmp_path: Path) -> None:
    t = np.linspace(0.0, 1.6, 5_000)
    path = _case_with_csv(tmp_path, t, np.interp(t, *REFERENCE.T))
    text = path.read_text().replace("order = 5, f_cut", "order = 4, f_cut", 1)
    path.write_text(text)
    with pytest.raises(BuildError) as info:
        build_simulator(load_case(path))
    message = str(info.value)
    assert "x_p is differentiated 5 times" in message and "supplies 4" in message
    assert "sampled table (ref.csv, column 'x', 5,000 points)" in message


# -- CSV reading: the fast path and the row-by-row reader agree --------------------------


def _reference_reader(path: Path) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """What the row-by-row reader accepts: the csv module, blank rows skipped, columns t
    and x by header, Python's float."""
    with path.open(newline="", encoding="utf-8-sig") as fh:
        rows = [r for r in csv.reader(fh, strict=True) if r and (len(r) > 1 or r[0].strip())]
    header = [c.strip() for c in rows[0]]
    ti, vi = header.index("t"), header.index("x")
    return tuple(float(r[ti]) for r in rows[1:]), tuple(float(r[vi]) for r in rows[1:])


@pytest.mark.parametrize(
    "text",
    [
        "t,x\n0,1\n0.5,2\n1,3\n",
        "\ufefft,x\r\n0,1\r\n1,2\r\n",  # byte-order mark, CRLF
        "t,x\r0,1\r1,2\r",  # old Mac line ends
        "\n\nt,x\n\n0,1\n  \n1,2\n\n",  # blank lines before, between and after
        '"t","x"\n0,1\n1,2\n',  # quoted header
        'x,t,note\n1,0,"a, b"\n2,1,c\n',  # quotes in a column not read
        "t,x\n 0 , 1 \n1,\t2\n",  # spaces around numbers
        "t,x\n1_0,2\n2_0,3\n",  # underscores: Python's float takes them
        "t,x,y\n0,1,2,3\n1,2\n",  # ragged rows beyond the columns read
        "t,x\n0,0.1000000000000000055511151231257827\n1,1e-320\n",  # rounding, subnormal
    ],
)
def test_fast_reading_gives_the_row_by_row_numbers(tmp_path: Path, text: str) -> None:
    path = tmp_path / "t.csv"
    path.write_bytes(text.encode("utf-8"))
    table = Table.from_csv(path, "t", "x", sampled=False)
    times, values = _reference_reader(path)
    assert table.times == times and table.values == values


def test_a_large_csv_is_read_exactly_and_its_errors_name_the_line(tmp_path: Path) -> None:
    n = 50_000
    t = np.linspace(0.0, 2.0, n)
    x = np.sin(7.0 * t) * 1e3  # in mm: converted to m
    path = tmp_path / "big.csv"
    np.savetxt(path, np.column_stack([t, x]), delimiter=",", header="t [s],x [mm]", comments="")
    table = Table.from_csv(path, "t", "x", unit="m")
    expect_t = np.loadtxt(path, delimiter=",", skiprows=1)[:, 0]
    assert table.sampled and np.array_equal(table.times, expect_t)
    np.testing.assert_allclose(table.values, x * 1e-3, rtol=1e-15)
    # a bad last row is found by the row-by-row reader, with its line
    lines = path.read_text().splitlines()
    for bad, word in (("2.1,abc", "not a number"), ("1.5,0", "time decreases"), ("2.1,nan", "")):
        path.write_text("\n".join([*lines, bad]) + "\n")
        with pytest.raises(TableError, match=word or "not a finite number") as info:
            Table.from_csv(path, "t", "x", unit="m")
        assert info.value.line == n + 2 and f"line {n + 2}" in str(info.value)


# -- case files: malformed CSVs and the size guard -------------------------------------


def _case_with_csv(tmp_path: Path, t: np.ndarray, x: np.ndarray, extra: str = "") -> Path:
    """The canonical case with its position reference read from ``ref.csv`` (t [s], x [m])."""
    np.savetxt(
        tmp_path / "ref.csv",
        np.column_stack([t, x]),
        delimiter=",",
        header="t [s],x [m]",
        comments="",
        fmt="%.17g",
    )
    source = 'csv = "ref.csv"\ntime_column = "t"\nvalue_column = "x"' + extra
    text, count = POINTS_LINE.subn(source, CASE.read_text(), count=1)
    assert count == 1
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("csv_text", "parts"),
    [
        ("t,x\n0,0\n0.5,abc\n", ["line 3", "'abc' in column 'x' is not a number"]),
        ("t,x\n0,0\n1,1\n0.5,2\n", ["line 4", "time decreases"]),
        ("t,x\n0,0\n1,1\n1,2\n", ["line 4", "duplicate time"]),
        ("t,x\n0,0\n1,NaN\n", ["line 3", "not a finite number"]),
        ("t,x\n0,0\n1,\n", ["line 3", "empty cell"]),
        ("", ["the file is empty"]),
        ("t,x\n", ["no data rows"]),
        ("t,x\n0,0.1\n", ["one data row", "value = ... for a constant"]),
        ("t,y\n0,0\n1,1\n", ["no column 'x'"]),
    ],
)
def test_malformed_csv_duty_cycles_name_file_key_and_line(
    tmp_path: Path, csv_text: str, parts: list[str]
) -> None:
    path = _case_with_csv(tmp_path, np.array([0.0, 1.0]), np.array([0.0, 0.0]))
    (tmp_path / "ref.csv").write_text(csv_text.replace("t,", "t [s],"))
    with pytest.raises(CaseError) as info:
        load_case(path)
    err = info.value
    assert err.key == "duty_cycle.x_p.csv"
    message = str(err)
    assert message.startswith(f"{path}: duty_cycle.x_p.csv: ") and "ref.csv" in message
    for part in parts:
        assert part in message, message
    assert "\n" not in message and "Traceback" not in message


def test_too_many_table_points_are_refused_before_reading(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    t = np.linspace(0.0, 1.6, 5_000)
    path = _case_with_csv(tmp_path, t, np.interp(t, *REFERENCE.T))
    monkeypatch.setattr(signals, "MAX_TABLE_POINTS", 1_000)
    with pytest.raises(CaseError) as info:
        load_case(path)
    message = str(info.value)
    assert info.value.key == "duty_cycle.x_p.csv" and "ref.csv" in message
    assert "5,000 data rows" in message and "(1,000:" in message and "resample" in message
    assert "expected a table of at most 1,000 points" in message
    with pytest.raises(TableTooLarge) as direct:
        Table.from_csv(tmp_path / "ref.csv", "t", "x")
    assert direct.value.rows == 5_000 and direct.value.limit == 1_000


def test_the_sampled_key_of_a_case_file(tmp_path: Path) -> None:
    t = np.linspace(0.0, 1.6, 50)
    path = _case_with_csv(tmp_path, t, np.interp(t, *REFERENCE.T), "\nsampled = true")
    sig = load_case(path).duty_cycle[0]
    assert sig.sampled is True and sig.raw_signal().breakpoints() == ()
    path.write_text(path.read_text().replace("sampled = true", "sampled = 1"))
    with pytest.raises(CaseError, match=r"duty_cycle\.x_p\.sampled"):
        load_case(path)
    text = CASE.read_text().replace('unit = "m"\n', 'unit = "m"\nsampled = true\n', 1)
    path.write_text(text)
    with pytest.raises(CaseError, match="only used with csv"):
        load_case(path)


# -- the servo case driven by a 1e6-sample measured duty cycle ---------------------------


def _on_grid(result: object, name: str, grid: np.ndarray) -> np.ndarray:
    """``name`` at the output times ``grid`` (right limit where a time is recorded twice)."""
    t, y = result.time, result[name]  # type: ignore[attr-defined]
    i = np.searchsorted(t, grid + 1e-12, side="right") - 1
    assert np.all(np.abs(t[i] - grid) < 1e-9), "an output time is missing"
    return y[i]


@pytest.mark.slow
def test_servo_case_runs_a_million_sample_duty_cycle(tmp_path: Path) -> None:
    # The canonical position reference sampled every 1.6 us (1e6 samples), as a measured
    # cycle would be; corners fall between samples.
    t = np.linspace(0.0, 1.6, 1_000_000)
    path = _case_with_csv(tmp_path, t, np.interp(t, *REFERENCE.T))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the servo's notes on max() in the valve law
        case = load_case(path)
        (raw,) = [s.raw_signal() for s in case.duty_cycle if s.variable == "x_p"]
        assert isinstance(raw, Table) and raw.sampled and len(raw.times) == 1_000_000
        sampled = evaluate(case)
        analytic = evaluate(load_case(CASE))
    # Tolerances. The sampled table differs from the exact polyline only within one sample
    # of each corner, by <= |slope jump| * dt / 4 = 0.8 m/s * 1.6 us / 4 = 3e-7 m, for
    # 1.6 us: after the 20 Hz filter that is below 1e-12 m. What remains is the integrator:
    # two runs at rtol = atol = 1e-7 with different steps (the analytic one restarts at the
    # corners). Measured: energies agree to 1e-9 relative, x_p to 4e-9 of its range, the
    # other variables to 2e-7 of their range, u (the computed input, the most sensitive)
    # to 2e-5 at the corner t = 1.1 s. Bounds: 10 to 100 times that; a table shifted by
    # one sample (0.23 m/s * 1.6 us = 4e-7 m, 1.6e-6 of the stroke) would fail the x_p one.
    grid = np.round(np.arange(0, 1601) * 1e-3, 12)
    for a, b in zip(analytic.runs, sampled.runs, strict=True):
        e_in = a.total.energy_in
        assert b.total.energy_in == pytest.approx(e_in, rel=1e-7)
        for kind, loss in a.total.losses.items():
            assert b.total.losses[kind] == pytest.approx(loss, abs=1e-7 * e_in), kind
        for phase, balance in a.phases.items():
            assert b.phases[phase].energy_in == pytest.approx(balance.energy_in, rel=1e-7)
        for name, bound in (("x_p", 1e-7), ("v_p", 2e-6), ("p_A", 2e-6), ("x_V", 2e-6)):
            ya, yb = _on_grid(a.result, name, grid), _on_grid(b.result, name, grid)
            err = np.max(np.abs(ya - yb)) / np.max(np.abs(ya))
            assert err < bound, f"{a.variant.name}: {name} differs by {err:.3g} of its range"
        ua, ub = _on_grid(a.result, "u", grid), _on_grid(b.result, "u", grid)
        assert np.max(np.abs(ua - ub)) < 2e-4 * np.max(np.abs(ua))
        assert len(b.violations) == len(a.violations)


@pytest.mark.skipif(jit.compiler() is None, reason="no C compiler")
def test_a_sampled_table_in_generated_c_code_equals_numpy_interp() -> None:
    rng = np.random.default_rng(11)
    times = np.cumsum(rng.uniform(1e-3, 1e-2, 5_000))
    values = rng.normal(size=times.size)
    f = _functions(Table(times, values))
    (compiled,) = jit.compile_functions([f], name="test_table")
    q = rng.uniform(times[0] - 1.0, times[-1] + 1.0, 2_000)
    y, dy, _ = (np.asarray(r).ravel() for r in compiled.map(q.size)(q[None, :]))
    scale = np.max(np.abs(values))
    np.testing.assert_allclose(y, np.interp(q, times, values), rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(dy, _slopes(q, times, values), rtol=1e-12, atol=1e-12)


@pytest.mark.skipif(jit.compiler() is None, reason="no C compiler")
@pytest.mark.slow
def test_a_sampled_table_in_compiled_code_runs_the_servo_case(tmp_path: Path) -> None:
    t = np.linspace(0.0, 1.6, 20_000)
    path = _case_with_csv(tmp_path, t, np.interp(t, *REFERENCE.T))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        case = load_case(path)
        params = dict(case.variants[0].parameters)
        compiled = build_simulator(case, jit=True)
        assert compiled.compiled_code
        a = compiled.run(params)
        b = build_simulator(case, jit=False).run(params)
    # The compiled and the interpreted engine differ by about 1e-6 (x_p, E_in) and 2e-5
    # (p_A) of the range for this case at rtol = 1e-7, with or without a table (the
    # canonical case's points give the same); a table misread in C would be far off.
    grid = np.round(np.arange(0, 1601) * 1e-3, 12)
    for name, bound in (("x_p", 1e-5), ("E_in", 1e-5), ("p_A", 2e-4)):
        ya, yb = _on_grid(a, name, grid), _on_grid(b, name, grid)
        assert np.max(np.abs(ya - yb)) < bound * np.max(np.abs(yb)), name
