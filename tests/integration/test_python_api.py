"""The Python API on a par with the command line: limit violations, the energy summary,
units wherever a number is, a short repr, plots, Sine(f=...).

Against independent truths: crossing times and energies of closed-form signals, hand
conversions of units, and the numbers ``backsim run`` writes to ``summary.json``.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

import backsim as bs
from backsim.library.energy import EnergyFlows, EnergyMeter
from backsim.library.signals import Constant, Sine, Sum
from backsim.simulate import QuantityError, UnknownNameError
from backsim.simulate.energy import EnergyFlowError, declared_flows
from backsim.simulate.inputs import in_unit
from backsim.units import registry
from conftest import ROOT

ROOT = ROOT
CASE = ROOT / "examples" / "servo_hydraulic" / "case.toml"


# -- models with closed-form answers ------------------------------------------------------


class Wave(bs.Component):
    """``y = 2 u`` with a declared upper limit ``y <= y_max`` (a parameter)."""

    def __init__(self) -> None:
        super().__init__("wave")
        y_max = self.parameter("y_max", 1.0, unit="m", description="largest y")
        self.u = self.input("u", unit="m")
        self.y = self.variable("y", unit="m", max=y_max, description="twice u")
        self.equations(self.y == 2 * self.u)


class Converter(bs.Component):
    """Draws ``P`` [W], delivers 3/4 of it and loses 1/4 as heat, each metered; declares
    which meter is which."""

    def __init__(self, name: str = "converter") -> None:
        super().__init__(name)
        self.P = self.input("P", unit="W")
        # nominal 1 J: the solver scales its tolerance on E by it (default 1 kJ).
        meters = {
            k: self.add(EnergyMeter(f"meter_{k}", nominal=1.0)) for k in ("in", "out", "heat")
        }
        self.equations(
            meters["in"].P == self.P,
            meters["out"].P == 0.75 * self.P,
            meters["heat"].P == 0.25 * self.P,
        )
        self.energy_flows = EnergyFlows("meter_in.E", "meter_out.E", {"heat": "meter_heat.E"})


class Body(bs.Component):
    """A mass ``m`` [kg] moved along ``x`` by the force ``F``: ``m x'' = F``."""

    def __init__(self) -> None:
        super().__init__("body")
        m = self.parameter("m", 1.0, unit="kg", domain=bs.POSITIVE)
        self.x = self.variable("x", unit="m")
        self.v = self.variable("v", unit="m/s")
        self.F = self.input("F", unit="N")
        self.equations(bs.der(self.x) == self.v, m * bs.der(self.v) == self.F)


def _wave(**options):  # type: ignore[no-untyped-def]
    # u = sin(2 pi t), so y = 2 sin(2 pi t) over one period.
    model = bs.Model(Wave()).prescribe("u", Sine(1.0, f=1.0))
    return bs.build(model, "1 s", output_step="100 ms", **options)


# -- limit violations -----------------------------------------------------------------------


def test_a_declared_limit_is_violated_in_its_closed_form_window() -> None:
    res = _wave().run()
    # 2 sin(2 pi t) > 1 for t in (1/12, 5/12); the 0.1 s grid has no point near either.
    (v,) = res.violations()
    assert (v.variable, v.bound.side, v.bound.parameter) == ("y", "upper", "y_max")
    assert v.bound.sources == ("model",) and v.bound.unit == "m"
    assert v.t_start == pytest.approx(1 / 12, abs=1e-9)
    assert v.t_end == pytest.approx(5 / 12, abs=1e-9)
    assert v.extreme == pytest.approx(2.0, abs=1e-9)
    assert v.t_extreme == pytest.approx(0.25, abs=1e-9)
    assert v.excess == pytest.approx(1.0, abs=1e-9)


def test_a_limit_follows_its_parameter_given_with_a_unit() -> None:
    # y_max = 1500 mm: 2 sin(2 pi t) > 1.5 from asin(0.75)/(2 pi) to 1/2 - that.
    (v,) = _wave().run({"y_max": "1500 mm"}).violations()
    t0 = math.asin(0.75) / (2 * math.pi)
    assert v.bound.limit == pytest.approx(1.5, rel=1e-15)
    assert (v.t_start, v.t_end) == pytest.approx((t0, 0.5 - t0), abs=1e-9)


def test_limits_given_to_build_with_units_and_phases() -> None:
    # A lower limit of -0.5 m on u = sin(2 pi t): violated for t in (7/12, 11/12).
    res = _wave(limits={"u": ("-500 mm", None)}).run()
    lower = [v for v in res.violations() if v.variable == "u"]
    assert len(lower) == 1 and lower[0].bound.sources == ("limits",)
    assert (lower[0].t_start, lower[0].t_end) == pytest.approx((7 / 12, 11 / 12), abs=1e-9)
    assert lower[0].phases == ()  # no phases given
    phases = {"first half": (0, "0.5 s"), "second half": ("500 ms", 1.0)}
    found = {v.variable: v.phases for v in res.violations(phases)}
    assert found == {"y": ("first half",), "u": ("second half",)}


def test_limits_of_the_wrong_dimension_are_refused_naming_them() -> None:
    with pytest.raises(QuantityError, match=r"limits: the lower limit of u.*'5 kg'.*\[mass\]"):
        _wave(limits={"u": ("5 kg", None)})


# -- energies -------------------------------------------------------------------------------


def _converter_run(name: str = "converter"):  # type: ignore[no-untyped-def]
    # P = 3 + sin(4 pi t) [W]: E(t) = 3 t + (1 - cos(4 pi t))/(4 pi).
    power = Sum(Constant(3.0), Sine(1.0, f=2.0))
    return bs.simulate(bs.Model(Converter(name)).prescribe("P", power), "1 s")


def test_the_declared_energies_of_a_closed_form_power() -> None:
    # Phase bounds on the output grid (energies are interpolated on it between points).
    s = _converter_run().summary({"rise": ("0 s", "250 ms"), "rest": (0.25, 1.0)})
    e_rise = 3 * 0.25 + (1 - math.cos(math.pi)) / (4 * math.pi)  # E(1/4)
    assert s.total.energy_in == pytest.approx(3.0, rel=1e-7)
    assert s.total.energy_out == pytest.approx(2.25, rel=1e-7)
    assert dict(s.total.losses) == pytest.approx({"heat": 0.75}, rel=1e-7)
    assert s.total.efficiency == pytest.approx(0.75, rel=1e-9)
    assert abs(s.total.unaccounted) < 1e-9
    assert s.phases["rise"].energy_in == pytest.approx(e_rise, rel=1e-7)
    assert s.phases["rest"].energy_in == pytest.approx(3.0 - e_rise, rel=1e-7)
    frame = s.to_frame()
    assert list(frame.index) == ["total", "rise", "rest"]
    assert frame.loc["rise", "loss_heat_J"] == pytest.approx(e_rise / 4, rel=1e-7)
    data = s.to_dict()
    assert data["total"]["energy_out_J"] == s.total.energy_out  # type: ignore[index]
    text = repr(s)
    assert "energy in [J]" in text and "loss: heat [J]" in text and "efficiency [%]" in text
    assert "[" not in text.split("EnergySummary")[0]  # a table, not arrays


def test_energies_declared_by_a_sub_component_are_named_from_the_system() -> None:
    class Rig(bs.Component):
        def __init__(self) -> None:
            super().__init__("rig")
            self.conv = self.add(Converter("conv"))

    flows = declared_flows(bs.Model(Rig()))
    assert flows is not None and flows.energy_in == "conv.meter_in.E"
    assert dict(flows.losses) == {"heat": "conv.meter_heat.E"}


def test_energies_given_as_arguments_or_refused_with_a_reason() -> None:
    res = bs.simulate(bs.Model(EnergyMeter("meter")).prescribe("P", Constant(2.0)), "3 s")
    with pytest.raises(EnergyFlowError, match=r"declares no energy flows.*energy_in="):
        res.summary()
    assert res.summary(energy_in="E").total.energy_in == pytest.approx(6.0, rel=1e-9)
    with pytest.raises(EnergyFlowError, match="P is in W, not an energy"):
        res.summary(energy_in="P")
    with pytest.raises(EnergyFlowError, match="did you mean E"):
        res.summary(energy_in="Ee")


# -- units wherever a number is -------------------------------------------------------------


@pytest.fixture(scope="module")
def body() -> bs.Simulator:
    # x = 0.1 sin(2 pi t) prescribed: F = -m 0.1 (2 pi)^2 sin(2 pi t).
    return bs.build(bs.Model(Body()).prescribe("x", Sine(0.1, f=1.0)), "2 s", output_step="10 ms")


def test_parameters_with_units_equal_the_numbers_in_the_model_unit(body) -> None:  # type: ignore[no-untyped-def]
    exact = -0.1 * (2 * math.pi) ** 2 * np.sin(2 * math.pi * body.run().time)
    for given, m in (("3 kg", 3.0), ("300 g", 0.3), (registry().Quantity(300, "g"), 0.3)):
        res = body.run({"m": given})
        np.testing.assert_array_equal(res["F"], body.run({"m": m})["F"])
        np.testing.assert_allclose(res["F"], m * exact, rtol=1e-6, atol=1e-9)
        assert res.parameters["m"] == pytest.approx(m, rel=1e-15)


def test_times_with_units_equal_the_numbers_in_seconds() -> None:
    model = bs.Model(Body()).prescribe("x", Sine(0.1, f=1.0))
    a = bs.simulate(model, "2000 ms", output_step="10 ms", t_start="0 s")
    b = bs.simulate(model, 2.0, output_step=0.01)
    np.testing.assert_array_equal(a.time, b.time)
    assert len(a.time) == 201 and a.time[-1] == 2.0


def test_start_values_take_units() -> None:
    sim = bs.build(bs.Model(EnergyMeter("meter")).prescribe("P", Constant(1.0)), "1 s")
    res = sim.run(start={"E": "2 kJ"})
    assert res["E"][0] == 2000.0 and res["E"][-1] == pytest.approx(2001.0, rel=1e-12)


@pytest.mark.parametrize(
    ("given", "words"),
    [
        ({"m": "3 m"}, r"parameter 'm'.*'3 m' has dimension \[length\].*kg"),
        ({"m": "abc"}, r"parameter 'm'.*'abc'"),
        ({"m": float("nan")}, r"parameter 'm': nan is not a finite number"),
        ({"m": [3.0]}, r"parameter 'm': \[3.0\] is neither a number in kg"),
    ],
)
def test_parameters_of_the_wrong_dimension_are_refused_naming_them(body, given, words) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(QuantityError, match=words) as info:
        body.run(given)
    assert isinstance(info.value, bs.BacksimError) and isinstance(info.value, ValueError)


def test_unknown_names_are_backsim_errors_and_key_errors(body) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(UnknownNameError, match="unknown parameter 'mm'; did you mean m") as info:
        body.run({"mm": 3.0})
    assert isinstance(info.value, KeyError) and str(info.value).startswith("unknown")
    with pytest.raises(UnknownNameError, match="no variable 'FF'"):
        body.run()["FF"]


def test_times_of_the_wrong_dimension_and_hz_for_rad_per_s_are_refused() -> None:
    model = bs.Model(Body()).prescribe("x", Sine(0.1, f=1.0))
    with pytest.raises(QuantityError, match=r"t_end: '2 kg' has dimension \[mass\]"):
        bs.build(model, "2 kg")
    with pytest.raises(QuantityError, match="output_step"):
        bs.build(model, 1.0, output_step="1 m")
    assert in_unit("1 Hz", "Hz", "f") == 1.0 and in_unit("5 %", "1", "x") == 0.05
    with pytest.raises(QuantityError, match="Hz and rad/s differ by 2"):
        in_unit("10 Hz", "rad/s", "parameter omega_V")


# -- looking at a result --------------------------------------------------------------------


def test_repr_is_one_short_line_and_the_notebook_shows_a_table() -> None:
    res = _wave().run()
    text = repr(res)
    assert "\n" not in text and len(text) < 200 and "array" not in text
    for part in ("model 'wave'", "t = 0 .. 1 s", f"{len(res.time)} points", "1 limit violation"):
        assert part in text
    page = res._repr_html_()
    assert page.startswith("<table") and "limit violation" in page and "<td" in page


def test_plot_draws_the_dense_data_with_units() -> None:
    res = _wave().run()
    fig = res.plot("y", "u")
    axes = fig.get_axes()
    assert [a.get_ylabel() for a in axes] == ["y [m]", "u [m]"]
    assert axes[-1].get_xlabel() == "time [s]"
    t, y = axes[0].get_lines()[0].get_data()
    assert len(t) > len(res.time) and max(y) == pytest.approx(2.0, abs=1e-9)  # the peak
    with pytest.raises(KeyError, match="did you mean"):
        res.plot("yy")


def test_sine_takes_its_frequency_as_f() -> None:
    s = Sine(2.0, f=0.5, phase=0.3)
    assert s.f == 0.5 and "0.5 Hz" in s.describe()


# -- the servo case: the Python API equals the command line --------------------------------


@pytest.mark.filterwarnings("ignore:.*is not differentiable where it switches")
def test_the_servo_case_by_the_python_api_equals_backsim_run(tmp_path: Path) -> None:
    from backsim.cli import main
    from backsim.studies.case import load_case

    case = load_case(CASE)
    sim = case.simulation
    res = bs.simulate(
        case.build_model(),
        f"{sim.t_end} s",
        dict(case.variant("table1").parameters),
        output_step="1 ms",
        rtol=sim.rtol,
        atol=sim.atol,
    )
    s = res.summary({p.name: (p.start, p.end) for p in case.phases})  # declared by the model
    out = tmp_path / "out"
    assert main(["run", str(CASE), "--variant", "table1", "--out", str(out), "--no-figures"]) == 0
    cli = json.loads((out / "summary.json").read_text())["variants"]["table1"]
    assert s.total.energy_in == pytest.approx(cli["energy_in_J"], rel=1e-9)
    assert s.total.energy_in == pytest.approx(7060.99, abs=0.01)  # Table 1 E_in
    assert s.total.energy_out == pytest.approx(cli["energy_mech_J"], rel=1e-9)
    assert dict(s.total.losses) == pytest.approx(cli["losses_J"], rel=1e-9)
    for name, phase in cli["phases"].items():
        assert s.phases[name].energy_in == pytest.approx(phase["energy_in_J"], rel=1e-9)
    # The same violation windows as the CLI: Table 1's valve opening beyond +-100 %.
    windows = [
        (v["variable"], v["t_start_s"], v["t_end_s"], v["phases"]) for v in cli["violations"]
    ]
    mine = [(v.variable, v.t_start, v.t_end, list(v.phases)) for v in s.violations]
    assert len(mine) == len(windows) == 2
    for a, b in zip(mine, windows, strict=True):
        assert a[0] == b[0] and a[3] == b[3]
        assert a[1:3] == pytest.approx(b[1:3], rel=1e-9)


@pytest.mark.filterwarnings("ignore:.*is not differentiable where it switches")
def test_the_python_api_guide_runs_as_written() -> None:
    import re

    text = (ROOT / "docs" / "python-api.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    scope: dict = {}
    for block in blocks:
        exec(compile(block, "docs/python-api.md", "exec"), scope)
    assert scope["summary"].total.energy_in == pytest.approx(7060.99, abs=0.01)
    assert [v.variable for v in scope["res"].violations()] == ["x_V", "x_V"]
    assert list(scope["frame"].index) == ["total", "working", "return"]
    balance = scope["balance"]
    assert (balance.energy_in, balance.energy_out) == pytest.approx((3.0, 2.25), rel=1e-6)
    assert balance.efficiency == pytest.approx(0.75, rel=1e-9)


def test_both_servo_drives_declare_the_case_energies() -> None:
    from backsim.library.servo import ENERGY_FLOWS, FlatServoDrive
    from backsim.library.servo_composed import ServoDrive
    from backsim.studies.case import load_case

    report = load_case(CASE).report
    assert (ENERGY_FLOWS.energy_in, ENERGY_FLOWS.energy_out) == (
        report.energy_in,
        report.energy_mech,
    )
    assert list(ENERGY_FLOWS.losses.items()) == list(report.losses.items())
    for drive in (FlatServoDrive(), ServoDrive()):
        model = bs.Model(drive)
        assert declared_flows(model) == ENERGY_FLOWS
        for name in ENERGY_FLOWS.names():
            assert model.variable(name).unit == "J"


# -- wrong inputs are BacksimErrors that name what is wrong ----------------------------


@pytest.mark.parametrize(
    ("options", "words"),
    [
        ({"rtol": "1e-7"}, "rtol must be a number"),
        ({"atol": None}, "atol must be a number"),
        ({"max_work": 1.5}, "max_work must be a whole number"),
        ({"limits": {"y": "2 m"}}, "(lower, upper) pair"),
        ({"limits": {"y": (None, 1, 2)}}, "(lower, upper) pair"),
        ({"limits": [("y", 1)]}, "limits must be a mapping"),
        ({"output_times": ["3 s"]}, "outside the simulated interval"),
    ],
)
def test_options_of_the_wrong_type_are_build_errors(options, words) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(bs.BacksimError, match=re.escape(words)):
        _wave(**options)


def test_an_unknown_option_names_the_close_one() -> None:
    from backsim.simulate import UnknownOptionError

    with pytest.raises(UnknownOptionError, match=r"no option 'rtoll'; did you mean rtol") as e:
        _wave(rtoll=1e-7)
    assert isinstance(e.value, TypeError) and isinstance(e.value, bs.BacksimError)


def test_a_watched_name_given_as_a_string_is_one_name() -> None:
    sim = _wave(watch="y")
    assert "y" in sim.watched and "w" not in sim.watched
    assert sim.run().extreme("y").located


@pytest.mark.parametrize(
    ("phases", "words"),
    [
        ({"back": ("1 s", "0.5 s")}, "phase 'back': end 0.5 s is not after the start (1 s)"),
        ({"late": ("0.5 s", "3 s")}, "phase 'late': end 3 s is after the run [0, 1] s"),
        ({"early": (-1, 0.5)}, "phase 'early': start -1 s is before the run"),
        ({"odd": 0.5}, "phase 'odd': give (start, end)"),
        ([(0, 1)], "phases must be a mapping"),
    ],
)
def test_phases_are_checked_as_the_case_file_checks_them(phases, words) -> None:  # type: ignore[no-untyped-def]
    res = _converter_run()
    with pytest.raises(bs.BacksimError, match=re.escape(words)):
        res.summary(phases)
    with pytest.raises(bs.BacksimError, match=re.escape(words)):
        res.violations(phases)


def test_run_refuses_start_values_and_non_mappings_as_backsim_errors(body) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(bs.BacksimError, match="parameters must be a mapping"):
        body.run([1.0])
    with pytest.raises(bs.BacksimError, match="start must be a mapping"):
        body.run(start=[1.0])
    from backsim.studies.case import load_case

    steady = bs.build(load_case(CASE).build_model(), "0.1 s")  # init="steady"
    with pytest.raises(bs.BacksimError, match="p_A starts at steady state"):
        steady.run(start={"p_A": "100 bar"})
