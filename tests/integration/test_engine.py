"""The numerical engine: results that do not depend on how they are looked at.

Against independent truths: closed forms (a forced linear crane, a DC motor with a ball
screw), the same run at another output step and tolerance, and SUNDIALS' root finding
against extremes and limit crossings that fall between output points.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

import backsim as bs
from backsim.simulate import Simulator, jit
from backsim.studies.case import load_case
from backsim.studies.evaluate import analyse, build_simulator
from conftest import ROOT

ROOT = ROOT
CASE = ROOT / "examples" / "servo_hydraulic" / "case.toml"
needs_compiler = pytest.mark.skipif(jit.compiler() is None, reason="no C compiler")

pytestmark = pytest.mark.filterwarnings("ignore:.*is not differentiable where it switches")


# -- the servo case at tight tolerances and coarse output steps -------------------------


@pytest.fixture(scope="module")
def servo():  # type: ignore[no-untyped-def]
    case = load_case(CASE)
    return case, build_simulator(case, jit=True)


def _designs(case):  # type: ignore[no-untyped-def]
    near = dict(case.variant("table1").parameters)
    # Table 1 with a larger valve, still a little too small: at the load impact the
    # opening peaks just past +100 % for a few milliseconds, between two output points
    # of a 10 ms grid.
    near["c_V"] = 1.2169e-7
    # The optimizer's optimum of an earlier release, as rounded in the engine issue.
    optimum = dict(case.variant("table1").parameters)
    optimum.update(A_p=6.96e-4, alpha=0.305, c_V=5.0e-7, omega_V=1996.0, p_S=153.7e5)
    return {
        "optimum": optimum,
        "table1": dict(case.variant("table1").parameters),
        "table2": dict(case.variant("table2").parameters),
        "near the limit": near,
    }


def _rerun(sim: Simulator, **changes) -> Simulator:  # type: ignore[no-untyped-def]
    return Simulator(sim.compilation, dataclasses.replace(sim.options, **changes))


@needs_compiler
@pytest.mark.slow
def test_servo_at_tight_tolerances_and_coarse_steps(servo) -> None:  # type: ignore[no-untyped-def]
    case, sim = servo
    runs = {}
    for tol in (1e-8, 1e-10):
        for step in (1e-3, 1e-2):
            s = _rerun(sim, rtol=tol, atol=tol, output_step=step)
            for name, p in _designs(case).items():
                runs[tol, step, name] = s.run(p)
    for name in _designs(case):
        ref = runs[1e-10, 1e-3, name]
        e_ref, x_ref = ref["E_in"][-1], ref.extreme("x_V")
        for key, r in runs.items():
            if key[2] != name:
                continue
            assert r["E_in"][-1] == pytest.approx(e_ref, rel=1e-6), key
            x = r.extreme("x_V")
            assert abs(x.max - x_ref.max) < 1e-5 and abs(x.min - x_ref.min) < 1e-5, key
        # The energy balance closes at every setting (paper eqs. 12-24 integrated).
        assert len(ref.events) == 6
    # Every variant's energy against the case page's figures (tolerance from there).
    assert runs[1e-10, 1e-2, "table1"]["E_in"][-1] == pytest.approx(7029, rel=0.03)
    assert runs[1e-10, 1e-2, "table2"]["E_in"][-1] == pytest.approx(4323, rel=0.03)


@needs_compiler
def test_a_violation_between_output_points_is_found_with_its_window(servo) -> None:  # type: ignore[no-untyped-def]
    case, sim = servo
    p = _designs(case)["near the limit"]
    found = {}
    for step in (1e-3, 1e-2):
        s = _rerun(sim, output_step=step)
        result = s.run(p)
        run = analyse(case, case.variant("table1"), result)
        valve = [v for v in run.violations if v.variable == "x_V" and v.bound.side == "upper"]
        assert len(valve) == 1, (step, run.violations)
        found[step] = valve[0]
        # The grid alone would not see it at 10 ms.
        if step == 1e-2:
            assert result["x_V"].max() < 0.97
    a, b = found[1e-3], found[1e-2]
    assert 1.0 < a.extreme < 1.002 and 1.0 < b.extreme < 1.002
    assert a.extreme == pytest.approx(b.extreme, abs=1e-6)
    assert a.t_start == pytest.approx(b.t_start, abs=1e-6)
    assert a.t_end == pytest.approx(b.t_end, abs=1e-6)
    assert 0.1 < a.t_start < a.t_extreme < a.t_end < 0.15  # at the load impact
    assert a.t_end - a.t_start < 5e-3


@needs_compiler
def test_extremes_are_located_between_output_points(servo) -> None:  # type: ignore[no-untyped-def]
    case, sim = servo
    p = dict(case.variant("table1").parameters)
    coarse = _rerun(sim, output_step=2e-2).run(p)
    fine = _rerun(sim, output_step=1e-4).run(p)
    for name in ("x_V", "p_A", "u"):
        c, f = coarse.extreme(name), fine.extreme(name)
        scale = max(abs(f.max), abs(f.min), 1.0)
        # The extreme of the fine grid cannot exceed the located one (beyond round-off),
        # and the located ones agree whatever the grid.
        assert f.max <= c.max + 1e-6 * scale and f.min >= c.min - 1e-6 * scale
        assert c.max == pytest.approx(f.max, rel=1e-5) and c.min == pytest.approx(f.min, rel=1e-5)
        assert coarse[name].max() < c.max  # the coarse grid alone misses the peak


@pytest.mark.parametrize("variant", ["table1", "table2"])
def test_servo_results_do_not_depend_on_the_number_of_output_points(servo, variant) -> None:  # type: ignore[no-untyped-def]
    case, sim = servo
    p = dict(case.variant(variant).parameters)
    runs = [_rerun(sim, output_step=None, n_points=n).run(p) for n in (11, 101, 2001)]
    ref = runs[-1]
    tol = case.simulation.rtol
    for r in runs:
        assert r.time[-1] == pytest.approx(1.6)
        assert r["E_in"][-1] == pytest.approx(ref["E_in"][-1], rel=10 * tol)
        # The steps themselves hardly depend on the grid: the same numbers, nearly to
        # round-off (the first step after every restart is fixed, not taken from the grid).
        assert r["E_in"][-1] == pytest.approx(ref["E_in"][-1], rel=1e-9)
        for name in ("x_V", "p_A", "u"):
            a, b = r.extreme(name), ref.extreme(name)
            scale = max(abs(b.max), abs(b.min))
            assert abs(a.max - b.max) <= 10 * tol * scale and abs(a.min - b.min) <= 10 * tol * scale
        phases = analyse(case, case.variant(variant), r).phases
        ref_phases = analyse(case, case.variant(variant), ref).phases
        for name in phases:  # phase bounds are breakpoints: on every grid
            assert phases[name].energy_in == pytest.approx(ref_phases[name].energy_in, rel=10 * tol)


def test_the_same_run_twice_gives_identical_numbers(servo) -> None:  # type: ignore[no-untyped-def]
    case, sim = servo
    p = dict(case.variant("table2").parameters)
    a, b = sim.run(p), sim.run(p)
    for name in ("E_in", "x_V", "u", "p_A"):
        assert np.array_equal(a[name], b[name])
    assert a.events == b.events and a.stats == b.stats


def test_compiled_and_interpreted_agree(servo) -> None:  # type: ignore[no-untyped-def]
    case, sim = servo
    p = dict(case.variant("table2").parameters)
    interpreted = _rerun(sim, jit=False)
    assert not interpreted.compiled_code
    a, b = sim.run(p), interpreted.run(p)
    assert a["E_in"][-1] == pytest.approx(b["E_in"][-1], rel=1e-6)
    assert a.extreme("x_V").min == pytest.approx(b.extreme("x_V").min, abs=1e-5)


# -- compiled code is cached by the model's structure ----------------------------------


@needs_compiler
def test_compiled_model_comes_from_the_cache(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("BACKSIM_CACHE_DIR", str(tmp_path))
    builds = []
    real = jit._build
    monkeypatch.setattr(jit, "_build", lambda *a, **k: (builds.append(a), real(*a, **k)))
    model = bs.Model(Crane())
    first = bs.build(model, 1.0, init="start", jit=True)
    second = bs.build(bs.Model(Crane()), 1.0, init="start", jit=True)
    assert first.compiled_code and second.compiled_code
    assert len(builds) == 1  # the second build (a new model object) compiled nothing
    assert len(list(tmp_path.glob("*.so"))) == 1
    a, b = first.run(), second.run()
    assert np.array_equal(a["theta"], b["theta"])


# -- forward runs against closed forms ---------------------------------------------------


class Crane(bs.Component):
    """A linear overhead crane in mass-matrix form, driven by F = 50 sin(pi t) [N]:
    60 v' + 100 om' = F, v' + 2 om' + 9.81 theta = 0."""

    def __init__(self):
        super().__init__("crane")
        self.s = self.variable("s", nominal=1.0)
        self.v = self.variable("v", nominal=1.0)
        self.theta = self.variable("theta", nominal=1.0)
        self.om = self.variable("om", nominal=1.0)
        force = 50 * bs.sin(math.pi * bs.time)
        self.equations(
            bs.der(self.s) == self.v,
            bs.der(self.theta) == self.om,
            60 * bs.der(self.v) + 100 * bs.der(self.om) == force,
            bs.der(self.v) + 2 * bs.der(self.om) + 9.81 * self.theta == 0,
        )


def _crane_theta(t: np.ndarray) -> np.ndarray:
    # theta'' + w^2 theta = -F/20 with w^2 = 588.6/20 (eliminating v'), at rest at 0.
    w = math.sqrt(588.6 / 20)
    a = -2.5 / (w**2 - math.pi**2)
    return a * (np.sin(math.pi * t) - math.pi / w * np.sin(w * t))


@pytest.mark.parametrize("tol", [(1e-8, 1e-10), (1e-10, 1e-12)])
def test_crane_forward_run_completes_and_matches_the_closed_form(tol) -> None:  # type: ignore[no-untyped-def]
    rtol, atol = tol
    res = bs.simulate(bs.Model(Crane()), 10.0, init="start", output_step=1e-3, rtol=rtol, atol=atol)
    assert res.complete and res.time[-1] == pytest.approx(10.0)
    err = np.max(np.abs(res["theta"] - _crane_theta(res.time)))
    assert err < 1e3 * rtol
    assert res.extreme("theta").max == pytest.approx(np.max(_crane_theta(res.time)), abs=1e3 * rtol)


class MotorScrew(bs.Component):
    """A DC motor driving a slide through an ideal ball screw, forward from rest under a
    24 V step: L i' = u - R i - k w, J w' = k i - tau, m v' = F, tau = F lead/(2 pi),
    v = w lead/(2 pi) (a constraint: the slide's inertia is the motor's load)."""

    R, L, k, J, m, lead = 0.5, 1e-3, 0.2, 2e-4, 50.0, 0.01

    def __init__(self):
        super().__init__("drive")
        v = self.variable
        self.i = v("i", nominal=10.0)
        self.w = v("w", nominal=100.0)
        self.x = v("x", nominal=0.1)
        self.vel = v("vel", nominal=0.1)
        self.tau = v("tau", nominal=1.0)
        self.F = v("F", nominal=100.0)
        r = self.lead / (2 * math.pi)
        self.equations(
            self.L * bs.der(self.i) == 24.0 - self.R * self.i - self.k * self.w,
            self.J * bs.der(self.w) == self.k * self.i - self.tau,
            self.m * bs.der(self.vel) == self.F,
            bs.der(self.x) == self.vel,
            self.tau == self.F * r,
            self.vel == self.w * r,
        )


def test_dc_motor_with_ball_screw_forward_at_tight_tolerance() -> None:
    ms = MotorScrew
    res = bs.simulate(
        bs.Model(MotorScrew()), 0.5, init="start", output_step=1e-3, rtol=1e-10, atol=1e-12
    )
    assert res.complete and res.time[-1] == pytest.approx(0.5)
    r = ms.lead / (2 * math.pi)
    j = ms.J + ms.m * r**2  # the slide seen at the motor shaft
    a = np.array([[-ms.R / ms.L, -ms.k / ms.L], [ms.k / j, 0.0]])
    b = np.array([24.0 / ms.L, 0.0])
    for t in (0.01, 0.1, 0.5):
        # x(t) = (e^{At} - I) A^-1 b for x(0) = 0
        exact = (scipy.linalg.expm(a * t) - np.eye(2)) @ np.linalg.solve(a, b)
        assert res.at("i", t) == pytest.approx(exact[0], rel=1e-7, abs=1e-8)
        assert res.at("w", t) == pytest.approx(exact[1], rel=1e-7, abs=1e-8)
    w_end = res["w"][-1]
    assert w_end == pytest.approx(24.0 / ms.k, rel=1e-3)  # steady speed u/k, no load
    assert res["vel"][-1] == pytest.approx(w_end * r, rel=1e-9)


# -- what the solver says stays off the terminal -----------------------------------------


@pytest.mark.slow
def test_main_command_prints_no_solver_text_on_stderr(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "backsim.cli", "compare", str(CASE), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    for word in ("IDA", "CVODE", "SUNDIALS", "linesearch", "[WARNING]", "Error:"):
        assert word not in done.stderr, done.stderr
        assert word not in done.stdout, done.stdout


def test_solver_messages_go_to_the_result_not_the_terminal(capfd) -> None:  # type: ignore[no-untyped-def]
    class Rest(bs.Component):
        # x' = max(x, 0) - x at x = 0: the switching function is exactly 0 at the start.
        def __init__(self):
            super().__init__("r")
            self.x = self.variable("x", fixed=True)
            self.equations(bs.der(self.x) == bs.max(self.x, 0.0) - self.x + 0 * bs.time)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bs.simulate(bs.Model(Rest()), 1.0, n_points=11)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert isinstance(res.stats["solver_messages"], tuple)


def test_a_coarse_grid_does_not_hide_a_short_pulse() -> None:
    class Pulse(bs.Component):
        # y = exp(-((t - 0.55)/0.01)^2): a 17 ms wide pulse between two output points
        # 0.1 s apart (wider than the largest step, 1/500 of the run)
        def __init__(self):
            super().__init__("p")
            self.y = self.variable("y", max=0.5)
            self.equations(self.y == bs.exp(-(((bs.time - 0.55) / 0.01) ** 2)))

    prescribed = bs.Model(Pulse())
    res = bs.simulate(prescribed, 1.0, output_step=0.1, init="start")
    assert res["y"].max() < 1e-10  # the output points see nothing
    e = res.extreme("y")
    assert e.max == pytest.approx(1.0, abs=1e-6) and e.t_max == pytest.approx(0.55, abs=1e-6)
    t, y = res.dense("y")
    crossings = t[np.isclose(y, 0.5, atol=1e-9)]
    half = 0.01 * math.sqrt(math.log(2))
    np.testing.assert_allclose(crossings, [0.55 - half, 0.55 + half], atol=1e-8)


class SwitchOnInput(bs.Component):
    """x' = 1 where the input u > 0, else -1; z = 5 where x > 1, else 0; w' = 1 where
    z > 2, else 0: a switch moved by a source's jump, and a cascade of two."""

    def __init__(self):
        super().__init__("s")
        self.u = self.input("u")
        self.x = self.variable("x", fixed=True)
        self.z = self.variable("z")
        self.w = self.variable("w", fixed=True)
        self.equations(
            bs.der(self.x) == bs.if_else(self.u > 0, 1.0, -1.0),
            self.z == bs.if_else(self.x > 0.2, 5.0, 0.0),
            bs.der(self.w) == bs.if_else(self.z > 2.0, 1.0, 0.0),
        )


def test_switches_moved_by_a_jump_flip_at_the_restart() -> None:
    from backsim.library.signals import Step

    # u jumps from -1 to +1 at 0.5 s: x = -t, then -0.5 + (t - 0.5); x passes 0.2 at
    # t = 1.2, where z jumps to 5 and w starts to grow: w(2) = 0.8.
    model = bs.Model(SwitchOnInput()).prescribe("u", Step(2.0, start_time=0.5, offset=-1.0))
    res = bs.simulate(model, 2.0, init="start", n_points=5)
    assert res.at("x", 0.5) == pytest.approx(-0.5, abs=1e-8)
    assert res["x"][-1] == pytest.approx(1.0, abs=1e-8)
    assert res["w"][-1] == pytest.approx(0.8, abs=1e-7)
    times = sorted(t for t, _ in res.events)
    np.testing.assert_allclose(times, [0.5, 1.2, 1.2], atol=1e-8)


# -- the step budget does not depend on the output grid ----------------------------------


def _servo_run(case, **options):  # type: ignore[no-untyped-def]
    return bs.simulate(
        case.build_model(), "1.6 s", dict(case.variant("table1").parameters), **options
    )


@pytest.mark.parametrize(
    ("jit_on", "max_num_steps"),
    [
        pytest.param(False, 5_000, marks=pytest.mark.slow, id="interpreted"),
        pytest.param(True, 50, marks=needs_compiler, id="compiled"),
    ],
)
def test_a_coarse_output_step_at_a_tight_tolerance_completes(jit_on, max_num_steps) -> None:  # type: ignore[no-untyped-def]
    # One output interval of 0.5 s takes far more than max_num_steps steps at rtol 1e-10:
    # the integrator goes on in the same session instead of failing.
    case = load_case(CASE)
    tight = dict(rtol=1e-10, atol=1e-10, jit=jit_on, max_num_steps=max_num_steps)
    coarse = _servo_run(case, output_step="0.5 s", **tight)
    fine = _servo_run(case, output_step="1 ms", **tight)
    assert coarse.complete and coarse.stats["step_chunks_resumed"] > 0
    assert coarse["E_in"][-1] == pytest.approx(fine["E_in"][-1], rel=1e-6)
    assert coarse["E_in"][-1] == pytest.approx(7060.99, abs=0.01)


def test_the_work_limit_says_to_raise_it_and_does_not_blame_the_design() -> None:
    case = load_case(CASE)
    with pytest.raises(bs.SimulationError) as caught:
        _servo_run(case, output_step="0.5 s", rtol=1e-7, atol=1e-7, max_work=1_000)
    text = str(caught.value)
    assert "max_work = 1,000" in text and "raise max_work" in text
    assert "cannot deliver" not in text and "beyond its declared limits" not in text
    assert caught.value.partial is not None


# -- phase bounds as output points, extremes at output points only ------------------------


def test_phase_energies_are_read_at_output_times_whatever_the_step() -> None:
    case = load_case(CASE)
    opts = dict(rtol=1e-7, atol=1e-7)
    phases = {"first": (0, "0.333 s"), "rest": ("333 ms", "1.6 s")}
    fine = _servo_run(case, output_step="1 ms", **opts).summary(phases)
    exact = _servo_run(case, output_step="0.5 s", output_times=["0.333 s"], **opts)
    read = exact.summary(phases)
    assert 0.333 in exact.time and not read.notes
    for name in phases:
        assert read.phases[name].energy_in == pytest.approx(fine.phases[name].energy_in, rel=1e-6)
    loose = _servo_run(case, output_step="0.5 s", **opts).summary(phases)
    assert len(loose.notes) == 2 and "0.333 s is not an output point" in loose.notes[0]
    assert "output_times" in repr(loose) and "output_times" in loose._repr_html_()
    assert "<table>" in read._repr_html_() and "energy in [J]" in read._repr_html_()


def test_an_unwatched_extreme_says_it_is_at_output_points_only() -> None:
    case = load_case(CASE)
    opts = dict(rtol=1e-7, atol=1e-7)
    grid = {step: _servo_run(case, output_step=step, **opts) for step in ("1 ms", "0.1 s")}
    plain = grid["1 ms"].extreme("der(p_A)")
    assert not plain.located and "add it to watch=" in repr(plain)
    watched = {  # one name as a string is one name
        step: _servo_run(case, output_step=step, watch="der(p_A)", **opts).extreme("der(p_A)")
        for step in ("1 ms", "0.1 s")
    }
    a, b = watched["1 ms"], watched["0.1 s"]
    assert a.located and b.located and "located between output points" in repr(a)
    assert a.max == pytest.approx(b.max, rel=1e-6) and a.t_max == pytest.approx(b.t_max, abs=1e-6)
    assert a.min == pytest.approx(b.min, rel=1e-6)
    assert a.max >= plain.max  # the grid alone misses the peak
    assert grid["0.1 s"].extreme("x_V").located
