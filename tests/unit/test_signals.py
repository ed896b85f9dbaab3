"""Tests of backsim.library.signals against closed forms and independent computations."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from backsim.library.signals import (
    Constant,
    Expression,
    Filter,
    Gain,
    PiecewiseLinear,
    Ramp,
    Sine,
    Step,
    Sum,
    Table,
    TableError,
)
from backsim.model.signal import Signal, segment_time


def at(sig: Signal, k: int, t: float, t_seg: float | None = None, x=None) -> float:
    """Numeric k-th derivative at (t, t_seg) with states x."""
    ts = segment_time(t, sig.breakpoints()) if t_seg is None else t_seg
    xs = np.zeros(sig.n_states) if x is None else np.asarray(x, dtype=float)
    return float(ca.evalf(sig.derivative(k, ca.SX(t), ca.SX(ts), ca.SX(xs))))


# -- simple sources --------------------------------------------------------------------


def test_constant():
    c = Constant(3.5)
    assert c.supplies == math.inf and c.n_states == 0 and c.breakpoints() == ()
    assert at(c, 0, 1.0) == 3.5
    assert at(c, 1, 1.0) == 0.0 and at(c, 4, 1.0) == 0.0


def test_step_picks_piece_by_t_seg():
    s = Step(2.0, start_time=1.0, offset=0.5)
    assert s.supplies == 0 and s.breakpoints() == (1.0,)
    assert at(s, 0, 0.5) == 0.5 and at(s, 0, 1.0) == 2.5 and at(s, 0, 3.0) == 2.5
    # the piece comes from t_seg, not from t
    assert at(s, 0, 3.0, t_seg=0.5) == 0.5 and at(s, 0, 0.0, t_seg=2.0) == 2.5
    assert at(s, 1, 0.5) == 0.0
    np.testing.assert_array_equal(s.evaluate(np.array([0.0, 0.99, 1.0, 2.0])), [0.5, 0.5, 2.5, 2.5])


def test_ramp_values_slopes():
    r = Ramp(height=3.0, duration=2.0, start_time=1.0, offset=-1.0)
    assert r.supplies == 1 and r.breakpoints() == (1.0, 3.0)
    t = np.array([0.0, 1.0, 1.5, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(r.evaluate(t), np.interp(t, [1, 3], [-1, 2]), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(r.evaluate(t, 1), [0, 1.5, 1.5, 1.5, 0, 0])
    assert at(r, 2, 2.0) == 0.0


@pytest.mark.parametrize("n", [12, 300])  # if_else tree / interpolant lookup
def test_piecewise_linear_against_numpy_interp(n):
    rng = np.random.default_rng(1)
    times = np.cumsum(rng.uniform(0.1, 1.0, n))
    values = rng.normal(size=n)
    pl = PiecewiseLinear(times, values)
    assert pl.supplies == 1 and pl.breakpoints() == tuple(times)
    t = np.sort(rng.uniform(times[0] - 1, times[-1] + 1, 200))
    np.testing.assert_allclose(pl.evaluate(t), np.interp(t, times, values), rtol=0, atol=1e-13)
    slopes = np.diff(values) / np.diff(times)
    idx = np.searchsorted(times, t, side="right")  # piece index, 0 and n are constant
    expected = np.where((idx > 0) & (idx < n), slopes[np.clip(idx - 1, 0, n - 2)], 0.0)
    np.testing.assert_allclose(pl.evaluate(t, 1), expected, rtol=1e-13)
    np.testing.assert_array_equal(pl.evaluate(t, 2), 0.0)
    # knots reproduced exactly enough; right piece at a knot
    np.testing.assert_allclose(pl.evaluate(times), values, atol=1e-13)


@pytest.mark.parametrize("n_extra", [0, 40])  # if_else tree / interpolant lookup
def test_piecewise_linear_formula_of_segment_at_t(n_extra):
    tail = np.arange(1, n_extra + 1, dtype=float)
    pl = PiecewiseLinear(np.r_[0.0, 1.0, 2.0, 2.0 + tail], np.r_[0.0, 1.0, 0.0, 0.0 * tail])
    # segment (0, 1) continued to t = 1.5: slope 1 -> 1.5 (not the table value 0.5)
    assert at(pl, 0, 1.5, t_seg=0.5) == pytest.approx(1.5)
    assert at(pl, 1, 1.5, t_seg=0.5) == 1.0
    assert at(pl, 0, 0.5, t_seg=1.5) == pytest.approx(1.5)  # segment (1, 2) at t = 0.5
    assert at(pl, 0, 0.5, t_seg=1.0) == pytest.approx(1.5)  # right piece at a knot
    assert at(pl, 0, 99.0, t_seg=99.0) == 0.0 and at(pl, 0, -7.0, t_seg=-5.0) == 0.0
    assert at(pl, 1, -7.0, t_seg=-5.0) == 0.0 and at(pl, 2, 0.5, t_seg=0.5) == 0.0
    single = PiecewiseLinear([1.0], [4.0])
    assert at(single, 0, 0.0) == 4.0 and at(single, 0, 2.0) == 4.0 and at(single, 1, 2.0) == 0.0


@pytest.mark.parametrize(
    ("times", "values", "word"),
    [
        ([0, 1, 1], [0, 1, 2], "strictly increasing"),
        ([0, 2, 1], [0, 1, 2], "strictly increasing"),
        ([0, 1], [0, 1, 2], "values"),
        ([], [], "at least one"),
        ([0, float("nan")], [0, 1], "times"),
        ([0, 1], [0, float("inf")], "values"),
        ([0, 1], [0, "a"], "values"),
        ("01", [0, 1], "times"),
    ],
)
def test_piecewise_linear_validation(times, values, word):
    with pytest.raises(ValueError, match=word):
        PiecewiseLinear(times, values)


@pytest.mark.parametrize(
    ("make", "word"),
    [
        (lambda: Step("1"), "height"),
        (lambda: Step(1.0, start_time=float("nan")), "start_time"),
        (lambda: Ramp(1.0, 0.0), "duration"),
        (lambda: Ramp(1.0, -1.0), "duration"),
        (lambda: Constant(None), "value"),
        (lambda: Sine(1.0, -2.0), r"Sine: f \(the frequency\) must be >= 0 Hz"),
        (lambda: Gain(3.0, 2.0), "signal"),
        (lambda: Gain(Constant(1), "k"), "k"),
        (lambda: Sum(), "at least one"),
        (lambda: Sum(Constant(1), 2.0), "signals"),
        (lambda: Sum([Constant(1), Constant(2)], [1.0]), "weights"),
        (lambda: Filter(1.0, 2, 1.0), "signal"),
        (lambda: Filter(Constant(1), 0, 1.0), "order"),
        (lambda: Filter(Constant(1), 2, -1.0), "f_cut"),
        (lambda: Filter(Constant(1), 2, 1.0, kind="Elliptic"), "kind"),
        (lambda: Expression(3.0), "callable"),
        (lambda: Expression(lambda t: t + ca.SX.sym("q")), "time only"),
        (lambda: Expression(lambda t: ca.vertcat(t, t)), "scalar"),
        (lambda: Expression(lambda t: 1 / None), "calling it failed"),
    ],
)
def test_bad_arguments(make, word):
    with pytest.raises(ValueError, match=word):
        make()


def test_expression_symbolic_derivatives():
    e = Expression(lambda t: ca.sin(3 * t) * ca.exp(-t), description="a damped sine")
    assert e.supplies == math.inf and e.describe() == "a damped sine"
    t = 0.7
    # closed form: d^k/dt^k Im(exp((3j - 1) t)) = Im((3j - 1)^k exp((3j - 1) t))
    for k in range(6):
        expected = ((3j - 1) ** k * np.exp((3j - 1) * t)).imag
        assert at(e, k, t) == pytest.approx(expected, rel=1e-12, abs=1e-12)
    # derivative accepts any SX expression for t
    tt = ca.SX.sym("tt")
    d1 = ca.Function("d1", [tt], [e.derivative(1, 2 * tt, tt, ca.SX(0, 1))])
    assert float(d1(0.35)) == pytest.approx(at(e, 1, 0.7), rel=1e-14)


def test_sine_and_start_time():
    s = Sine(2.0, 0.5, phase=0.3, offset=1.0)
    w = math.pi
    assert s.supplies == math.inf and s.breakpoints() == ()
    for k in range(5):
        expected = 2.0 * w**k * math.sin(w * 0.8 + 0.3 + k * math.pi / 2) + (1.0 if k == 0 else 0)
        assert at(s, k, 0.8) == pytest.approx(expected, rel=1e-13)
    late = Sine(2.0, 0.5, offset=1.0, start_time=1.0)
    assert late.supplies == 1 and late.breakpoints() == (1.0,)
    assert at(late, 0, 0.5) == 1.0 and at(late, 1, 0.5) == 0.0
    assert at(late, 0, 1.5) == pytest.approx(1.0 + 2.0 * math.sin(w * 0.5))
    assert at(late, 1, 1.0) == pytest.approx(2.0 * w)  # right piece at the start
    assert Sine(1.0, 1.0, phase=0.5, start_time=0.0).supplies == 0


# -- combinations ----------------------------------------------------------------------


def test_gain_and_sum_supplies_arithmetic():
    step, pl, c = Step(1.0), PiecewiseLinear([0, 1], [0, 1]), Constant(2.0)
    f3 = Filter(step, 3, 10.0)
    assert Gain(pl, 2.0).supplies == 1
    assert Sum(step, pl).supplies == 0
    assert Sum(c, pl).supplies == 1
    assert Sum(c, Expression(lambda t: t)).supplies == math.inf
    assert f3.supplies == 3
    assert Filter(pl, 5, 20.0).supplies == 6
    assert Filter(c, 2, 1.0).supplies == math.inf
    assert Filter(f3, 2, 5.0).supplies == 5
    assert Sum(f3, Filter(pl, 4, 10.0)).supplies == 3
    assert Gain(f3, -1.0).supplies == 3


def test_sum_forms_values_breakpoints():
    a, b = Step(1.0, 1.0), Ramp(2.0, 1.0, start_time=2.0)
    forms = [Sum(a, b, weights=[2.0, -1.0]), Sum([a, b], [2.0, -1.0]), Sum((a, b), weights=(2, -1))]
    t = np.array([0.0, 1.5, 2.5, 4.0])
    expected = 2 * np.array([0, 1, 1, 1]) - np.array([0, 0, 1, 2])
    for s in forms:
        assert s.breakpoints() == (1.0, 2.0, 3.0)
        np.testing.assert_allclose(s.evaluate(t), expected, atol=1e-15)
    assert Sum(a, b).weights == (1.0, 1.0)
    np.testing.assert_allclose(Gain(b, -3.0).evaluate(t, 1), [0, 0, -6, 0])


def test_sum_and_gain_carry_states_of_filters():
    u = Step(1.0, 0.0)
    f1 = Filter(u, 1, 1 / (2 * math.pi), normalized=False)  # y = 1 - exp(-t)
    f2 = Filter(u, 2, 1 / (2 * math.pi), kind="Butterworth")
    s = Sum(Gain(f1, 2.0), f2, weights=[1.0, -1.0])
    assert s.n_states == 3
    np.testing.assert_array_equal(s.initial_state(-1.0), np.zeros(3))
    t = np.linspace(-1.0, 3.0, 9)
    y = s.evaluate(t)
    np.testing.assert_allclose(y, 2 * f1.evaluate(t) - f2.evaluate(t), atol=1e-10)
    tp = t[t >= 0]
    np.testing.assert_allclose(f1.evaluate(t)[t >= 0], 1 - np.exp(-tp), atol=1e-10)


# -- Filter ----------------------------------------------------------------------------


def test_filter_second_order_critical_damping_step_response():
    # H = 25/(s^2 + 10 s + 25): y = 1 - e^{-5t}(1 + 5t), y' = 25 t e^{-5t},
    # y'' = 25 e^{-5t}(1 - 5t), y''' = 25 e^{-5t}(25t - 10)
    f = Filter(Step(1.0, 0.0), 2, 5 / (2 * math.pi), normalized=False)
    assert [s.w for s in f.design.sections] == pytest.approx([5.0, 5.0])
    t = np.linspace(0.0, 2.0, 21)
    e = np.exp(-5 * t)
    exact = [1 - e * (1 + 5 * t), 25 * t * e, 25 * e * (1 - 5 * t), 25 * e * (25 * t - 10)]
    grid = np.r_[-0.5, t]
    for k in range(3):
        y = f.evaluate(grid, k, rtol=1e-14, atol=1e-16)[1:]
        np.testing.assert_allclose(y, exact[k], rtol=0, atol=1e-9)
    # the derivative formulas themselves are exact given the states (x1 = first section)
    for ti in t[1:]:
        x = [1 - math.exp(-5 * ti), 1 - math.exp(-5 * ti) * (1 + 5 * ti)]
        for k in range(4):
            got = at(f, k, ti, x=x)
            want = [a[list(t).index(ti)] for a in exact][k]
            assert got == pytest.approx(want, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("kind", ["CriticalDamping", "Bessel", "Butterworth"])
def test_filter_realizes_the_design_transfer_function(kind):
    # input u(t) = t, so that the state equations at time u are linear in the input u
    f = Filter(Expression(lambda tt: tt), 5, 3.0, kind=kind, gain=1.5)
    assert f.n_states == 5
    u, ts = ca.SX.sym("u"), ca.SX.sym("ts")
    x = ca.SX.sym("x", f.n_states)
    rhs = f.state_rhs(u, ts, x)
    a = np.array(ca.evalf(ca.jacobian(rhs, x)))
    b = np.array(ca.evalf(ca.jacobian(rhs, u))).ravel()
    c = np.array(ca.evalf(ca.jacobian(f.derivative(0, u, ts, x), x))).ravel()
    for s in [0.0, 2j * math.pi * 3.0, 1j * 40.0, 5.0 + 7j]:
        h = c @ np.linalg.solve(s * np.eye(5) - a, b)
        assert h == pytest.approx(complex(f.design.response(s)), rel=1e-11)


@pytest.mark.parametrize(
    ("kind", "order", "f_cut"),
    [("CriticalDamping", 3, 2.0), ("Bessel", 4, 1.5), ("Butterworth", 3, 1.0)],
)
def test_filter_derivatives_are_time_derivatives_along_trajectory(kind, order, f_cut):
    # input: piecewise-linear table (supplies 1) plus a smooth sine, through two filters
    table = PiecewiseLinear([0.2, 0.8, 1.0, 1.6], [0.0, 1.2, 1.2, -0.4])
    u = Sum(table, Sine(0.3, 2.0))
    f = Filter(Filter(u, 1, 4.0), order, f_cut, kind=kind)
    assert f.supplies == order + 2
    # sample points away from the breakpoints; 5-point stencil (error h^4/30 * y^(k+4))
    h = 5e-4
    centers = np.linspace(0.1, 1.95, 38)
    bps = np.array(f.breakpoints())
    centers = centers[np.min(np.abs(centers[:, None] - bps[None, :]), axis=1) > 3 * h]
    offsets = np.array([-2, -1, 1, 2]) * h
    grid = np.sort(np.concatenate([centers, (centers[:, None] + offsets).ravel()]))
    ders = [f.evaluate(grid, k, rtol=1e-13, atol=1e-15) for k in range(f.supplies + 1)]
    idx = np.searchsorted(grid, centers)
    for k in range(1, f.supplies + 1):
        y = ders[k - 1]
        numeric = (y[idx - 2] - 8 * y[idx - 1] + 8 * y[idx + 1] - y[idx + 2]) / (12 * h)
        exact = ders[k][idx]
        scale = np.max(np.abs(exact))
        assert scale > 1e-3
        np.testing.assert_allclose(numeric, exact, rtol=0, atol=1e-6 * scale, err_msg=f"k={k}")


def test_filter_initial_state_is_steady():
    pl = PiecewiseLinear([0.0, 1.0], [2.0, 3.0])
    f = Filter(pl, 5, 4.0, kind="Bessel", gain=2.0)
    x0 = f.initial_state(-1.0)
    # sections: first-order (y), then two second-order (y, y')
    np.testing.assert_allclose(x0, [4.0, 4.0, 0.0, 4.0, 0.0])
    t, ts, x = ca.SX.sym("t"), ca.SX.sym("ts"), ca.SX.sym("x", 5)
    rhs = ca.Function("r", [t, ts, x], [f.state_rhs(t, ts, x)])
    np.testing.assert_allclose(np.array(rhs(-1.0, -1.0, x0)).ravel(), 0.0, atol=1e-12)
    assert at(f, 0, -1.0, x=x0) == pytest.approx(4.0)
    assert at(f, 1, -1.0, x=x0) == 0.0
    # at a breakpoint the right piece is used; a filter of a filter is steady too
    ff = Filter(Filter(Step(1.0, 0.0, offset=1.0), 2, 1.0), 1, 1.0)
    np.testing.assert_allclose(ff.initial_state(0.0), [2.0, 2.0, 2.0])
    np.testing.assert_allclose(ff.evaluate(np.linspace(0, 1, 5)), 2.0, atol=1e-12)


def test_filter_gain_and_dc():
    f = Filter(Constant(3.0), 4, 2.0, kind="Butterworth", gain=0.5)
    np.testing.assert_allclose(f.evaluate(np.linspace(0, 1, 4)), 1.5, atol=1e-12)
    np.testing.assert_allclose(f.evaluate(np.linspace(0, 1, 4), 3), 0.0, atol=1e-9)


def test_describe_and_advice():
    tab = Table(times=(0.0, 1.0), values=(0.0, 1.0))
    f = Filter(tab, 5, 20.0)
    assert f.describe() == "5th-order CriticalDamping filter (20 Hz) of a piecewise-linear table"
    assert f.advice(8) == "use a filter of order >= 7 (this one has order 5)"
    assert (
        Filter(Step(1.0), 2, 1.0, kind="Bessel")
        .describe()
        .startswith("2nd-order Bessel filter (1 Hz) of a step")
    )
    assert Filter(Step(1.0), 1, 1.0).describe().startswith("1st-order")
    assert Filter(Step(1.0), 13, 1.0).describe().startswith("13th-order")
    assert Step(1.0).advice(3) == "use a filter of order >= 3"
    assert PiecewiseLinear([0, 1], [0, 1]).advice(3) == "use a filter of order >= 2"
    s = Sum(Step(1.0), Constant(2.0))
    assert "a step" in s.advice(2) and "order >= 2" in s.advice(2)
    assert "constant" not in s.advice(2)


def test_evaluate_rejects_decreasing_times():
    with pytest.raises(ValueError, match="non-decreasing"):
        Step(1.0).evaluate(np.array([1.0, 0.0]))


def test_segment_time():
    b = (0.0, 1.0, 3.0)
    assert segment_time(0.5, b) == 0.5
    assert segment_time(1.0, b) == 2.0
    assert segment_time(3.0, b) == 4.0
    assert segment_time(-2.0, b) == -2.0
    assert segment_time(5.0, ()) == 5.0


# -- tables from CSV -------------------------------------------------------------------


def _write(tmp_path, text, name="table.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_table_from_csv_with_units(tmp_path):
    p = _write(tmp_path, "time [ms],x [mm],F\n0,0,1\n100,5,2\n\n300,5,3\n")
    tab = Table.from_csv(p, "time", "x", unit="m")
    assert isinstance(tab, PiecewiseLinear) and tab.supplies == 1
    assert tab.times == pytest.approx((0.0, 0.1, 0.3))
    assert tab.values == pytest.approx((0.0, 0.005, 0.005))
    assert tab.describe() == "a piecewise-linear table (table.csv, column 'x')"
    assert at(tab, 1, 0.05) == pytest.approx(0.05)
    # no header unit: values in the given unit, converted to SI
    f = Table.from_csv(p, "time [ms]", "F", unit="kN")
    assert f.values == pytest.approx((1e3, 2e3, 3e3))
    # no unit anywhere: taken as SI
    assert Table.from_csv(p, "time", "F").values == (1.0, 2.0, 3.0)
    # time unit argument when the header has none; other delimiter
    q = _write(tmp_path, "t;y\n0;1\n2;3\n", "semi.csv")
    assert Table.from_csv(q, "t", "y", time_unit="min", delimiter=";").times == (0.0, 120.0)


@pytest.mark.parametrize(
    ("text", "line", "word"),
    [
        ("t,x\n0,0\n2,1\n1,2\n", 4, "decreases"),
        ("t,x\n0,0\n1,1\n1,2\n", 4, "duplicate time"),
        ("t,x\n0,0\n1,nan\n", 3, "not a finite number"),
        ("t,x\n0,0\n1,\n", 3, "empty cell"),
        ("t,x\n0,0\n1\n", 3, "missing cell"),
        ("t,x\n0,0\n1,abc\n", 3, "not a number"),
        ("t,x\n0,0\n\n\nx1,2\n", 5, "not a number"),
        ("t,y\n0,0\n", 1, "no column 'x'"),
        ("t,x\n", 1, "no data rows"),
        ('t,x\n0,"1\n', None, "malformed"),
    ],
)
def test_table_errors_name_file_and_line(tmp_path, text, line, word):
    p = _write(tmp_path, text, "bad.csv")
    with pytest.raises(TableError, match=word) as info:
        Table.from_csv(p, "t", "x")
    err = info.value
    assert isinstance(err, ValueError)
    assert "bad.csv" in str(err) and err.path == str(p)
    if line is not None:
        assert err.line == line and f"line {line}" in str(err)


def test_table_unit_errors(tmp_path):
    p = _write(tmp_path, "t [s],x [N]\n0,0\n1,1\n", "force.csv")
    with pytest.raises(TableError, match="column 'x'") as info:
        Table.from_csv(p, "t", "x", unit="m")
    assert "force.csv" in str(info.value) and "[length]" in str(info.value)
    q = _write(tmp_path, "t [m],x\n0,0\n1,1\n", "tm.csv")
    with pytest.raises(TableError, match="not a unit of time"):
        Table.from_csv(q, "t", "x")
    r = _write(tmp_path, "t,x [furlongs per blorp]\n0,0\n1,1\n", "u.csv")
    with pytest.raises(TableError, match="unknown unit"):
        Table.from_csv(r, "t", "x")
    with pytest.raises(ValueError, match="unit"):
        Table.from_csv(p, "t", "x", unit="blorp")
    with pytest.raises(TableError, match="no such file"):
        Table.from_csv(tmp_path / "missing.csv", "t", "x")
    with pytest.raises(TableError, match="empty"):
        Table.from_csv(_write(tmp_path, "", "empty.csv"), "t", "x")


# -- quantities ------------------------------------------------------------------------


def _same(a: Signal, b: Signal, times=(0.0, 0.05, 0.1, 0.3, 0.77), kmax: int = 3) -> None:
    """Identical values and derivatives (to the last bit) at the given times."""
    for t in times:
        for k in range(kmax + 1):
            assert at(a, k, t) == at(b, k, t)


def test_signals_take_quantities_in_their_units():
    from backsim.units import registry

    ureg = registry()
    assert Sine(1, f="2 Hz").f == 2.0
    assert Sine(1, f=2 * ureg.Hz).f == 2.0
    assert Sine(1, f="2 kHz").f == 2000.0
    assert Sine(1, f=1, phase="90 deg").phase == pytest.approx(math.pi / 2, rel=1e-15)
    assert Step(1, start_time="100 ms").start_time == 0.1
    assert Step(1, start_time=100 * ureg.ms).start_time == 0.1
    ramp = Ramp(2.0, duration="0.5 min", start_time="1 s")
    assert (ramp.duration, ramp.start_time) == (30.0, 1.0)
    assert PiecewiseLinear(["0 s", "100 ms", 0.3], [0, 1, 0]).times == (0.0, 0.1, 0.3)
    assert Filter(Constant(1.0), 5, f_cut="1 kHz").f_cut == 1000.0
    assert Filter(Constant(1.0), 5, f_cut=20 * ureg.Hz).f_cut == 20.0


def test_quantities_give_the_closed_form_results_of_numbers():
    _same(Sine(2.0, "0.5 Hz", phase=0.3, offset=1.0), Sine(2.0, 0.5, phase=0.3, offset=1.0))
    _same(Sine(2.0, "500 mHz", start_time="200 ms"), Sine(2.0, 0.5, start_time=0.2))
    _same(Step(3.0, start_time="100 ms"), Step(3.0, start_time=0.1))
    _same(Ramp(1.0, "200 ms", start_time="0.1 s"), Ramp(1.0, 0.2, start_time=0.1))
    by_quantity = Filter(Step(1.0, start_time="100 ms"), order=5, f_cut="20 Hz")
    by_number = Filter(Step(1.0, start_time=0.1), order=5, f_cut=20)
    assert by_quantity.design.sections == by_number.design.sections
    x0 = by_number.initial_state(0.0)
    assert np.array_equal(by_quantity.initial_state(0.0), x0)
    for k in range(4):
        assert at(by_quantity, k, 0.3, x=x0 + 0.1) == at(by_number, k, 0.3, x=x0 + 0.1)


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda: Sine(1, f="2 m"), ("Sine", "f (the frequency)", "'2 m'", "Hz", "[length]")),
        (lambda: Sine(1, f="12.6 rad/s"), ("Sine", "f", "'12.6 rad/s'", "2*pi")),
        (lambda: Sine(1, f=1, phase="1 s"), ("Sine", "phase", "'1 s'", "rad")),
        (lambda: Step(1, start_time="2 Hz"), ("Step", "start_time", "'2 Hz'", "s ([time])")),
        (lambda: Ramp(1, "1 kg"), ("Ramp", "duration", "'1 kg'", "[mass]")),
        (lambda: Ramp(1, "-1 s"), ("Ramp", "duration must be > 0 s", "-1.0")),
        (lambda: PiecewiseLinear([0, "1 m"], [0, 1]), ("PiecewiseLinear", "times[1]", "'1 m'")),
        (lambda: Filter(Constant(1), 5, f_cut="20 s"), ("Filter", "f_cut", "'20 s'", "Hz")),
        (lambda: Filter(Constant(1), 5, f_cut=True), ("Filter", "f_cut", "boolean")),
    ],
)
def test_a_quantity_of_another_dimension_is_refused(make, words):
    from backsim.model.errors import ModelError

    with pytest.raises(ModelError) as err:
        make()
    for word in words:
        assert word in str(err.value), str(err.value)


def test_amplitudes_and_offsets_stay_numbers():
    from backsim.model.errors import ModelError

    for make in (lambda: Sine("1 m", 2.0), lambda: Step(1, offset="1 N"), lambda: Constant("2")):
        with pytest.raises(ModelError, match=r"must be a real number \(it has no declared unit\)"):
            make()
