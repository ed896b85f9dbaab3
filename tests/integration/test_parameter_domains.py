"""Parameter domains: nonsense physics (a mass <= 0, a negative supply pressure) is refused
before anything is simulated, naming the parameter, its component and its domain.

Library components declare the domains (:mod:`backsim.library.mechanics`,
:mod:`backsim.library.hydraulics`, :mod:`backsim.library.servo`); the case reader
checks every variant (a CaseError naming file and key), the simulator checks every run
(:class:`~backsim.simulate.errors.ParameterDomainError`, for the Python API), a sweep
records such variants as refused (not run, not failed) and an optimization takes them
as infeasible designs.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

import backsim as bs
from backsim.cli import main
from backsim.compiler import flatten
from backsim.library.hydraulics import DifferentialCylinder
from backsim.library.mechanics import ForceSource, Mass
from backsim.library.servo import DOMAINS, FlatServoDrive
from backsim.library.servo_composed import ServoDrive
from backsim.library.signals import Constant
from backsim.model import FRACTION, NON_NEGATIVE, POSITIVE, Component, Domain, ModelError
from backsim.model.variables import Parameter, domain_problem
from backsim.simulate.errors import ParameterDomainError, SimulationError
from backsim.studies.case import CaseError, load_case
from backsim.studies.sweep import load_table
from conftest import SERVO_CASE

CASE = SERVO_CASE

pytestmark = pytest.mark.filterwarnings("ignore:.*is not differentiable where it switches")


def edited_case(folder: Path, old: str = "", new: str = "") -> Path:
    """The canonical case with the line ``old`` replaced by ``new`` (2 ms output step)."""
    text = CASE.read_text(encoding="utf-8")
    if old:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = folder / "case.toml"
    path.write_text(text.replace('output_step = "1 ms"', 'output_step = "2 ms"'), "utf-8")
    return path


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


# -- domains themselves ------------------------------------------------------------------


def test_domain_ends_open_and_closed() -> None:
    assert not POSITIVE.contains(0.0) and POSITIVE.contains(1e-300)
    assert NON_NEGATIVE.contains(0.0) and not NON_NEGATIVE.contains(-1e-300)
    # A ratio in (0, 1]: exactly 1 is admissible, exactly 0 is not.
    assert FRACTION.contains(1.0) and not FRACTION.contains(0.0)
    assert not FRACTION.contains(1.0 + 1e-12)
    assert not Domain(0, 1, max_open=True).contains(1.0)
    assert Domain(max=5.0).contains(-1e9) and not Domain(max=5.0).contains(5.1)
    assert not POSITIVE.contains(float("nan"))
    assert POSITIVE.describe("kg") == "> 0 kg"
    assert NON_NEGATIVE.describe("N") == ">= 0 N"
    assert FRACTION.describe("1") == "in (0, 1]"
    assert Domain(0, 0.8).describe("m") == "in [0, 0.8] m"
    assert Domain(max=1, max_open=True).describe() == "< 1"
    assert POSITIVE.intersect(Domain(max=1)) == FRACTION
    assert NON_NEGATIVE.intersect(POSITIVE) == POSITIVE


@pytest.mark.parametrize(
    ("arguments", "problem"),
    [
        ({"min": 1.0, "max": 0.0}, "holds no value"),
        ({"min": 0.0, "max": 0.0, "min_open": True}, "holds no value"),
        ({"max_open": True}, "an open end needs its bound"),
        ({"min": float("inf")}, "must be finite"),
        ({"min": "0"}, "must be a number"),
    ],
)
def test_a_domain_that_holds_nothing_is_an_error(arguments: dict[str, Any], problem: str) -> None:
    with pytest.raises(ValueError, match=problem):
        Domain(**arguments)


def test_a_default_outside_its_domain_is_an_error_of_the_declaration() -> None:
    comp = Component("piston")
    with pytest.raises(ModelError) as err:
        comp.parameter("m", -50.0, unit="kg", description="slide mass", domain=POSITIVE)
    text = str(err.value)
    assert "piston" in text and "'m'" in text and "-50 kg" in text and "> 0 kg" in text
    with pytest.raises(ValueError, match="outside its domain"):
        Parameter("alpha", 0.0, domain=FRACTION)
    with pytest.raises(ModelError, match=r"'m'.*> 0 kg"):
        Mass("mass", 0.0)
    with pytest.raises(ModelError, match=r"'alpha'.*in \(0, 1\]"):
        FlatServoDrive(alpha=1.5)
    # On the boundary of a closed end: accepted.
    assert Parameter("alpha", 1.0, domain=FRACTION).domain == FRACTION
    assert comp.parameter("mu", 0.0, domain=NON_NEGATIVE).value == 0.0


def test_a_shared_parameter_takes_the_domain_of_the_component_using_it() -> None:
    drive = Component("drive")
    m = drive.parameter("m", 50.0, unit="kg")  # declared without a domain
    drive.add(Mass("mass", m))
    assert m.domain == POSITIVE  # the mass adds its requirement to the shared parameter
    bad = Component("drive")
    with pytest.raises(ModelError, match=r"mass: parameter 'm'.*-1 kg.*> 0 kg"):
        Mass("mass", bad.parameter("m", -1.0, unit="kg"))
    ratio = bad.parameter("r", 1.5, domain=Domain(1.2, 2.0))  # and the cylinder's (0, 1]
    with pytest.raises(ModelError, match="no value is both"):
        DifferentialCylinder("cyl", 1e-4, ratio, 0.5, 1e-4, 1e-4, 1e9, 0.0)


def test_the_servo_parameters_declare_their_domains() -> None:
    flat = flatten(bs.Model(ServoDrive()))
    domains = {p.name: p.domain for p in flat.parameters}
    assert domains == DOMAINS  # the composed drive's components agree with the flat one
    assert domains["m"] == POSITIVE and domains["alpha"] == FRACTION
    assert domains["p_S"] == POSITIVE and domains["C_Li"] == NON_NEGATIVE


# -- the Python API ----------------------------------------------------------------------


class PushedMass(Component):
    """A force source pushing a library mass, and a ratio ``r`` of the model itself."""

    def __init__(self) -> None:
        super().__init__("rig")
        self.source = self.add(ForceSource("source"))
        self.mass = self.add(Mass("mass", 2.0, fixed=True))
        self.connect(self.source.flange, self.mass.flange_a)
        self.r = self.parameter("r", 0.5, description="a ratio", domain=FRACTION)


@pytest.fixture(scope="module")
def pushed() -> bs.Simulator:
    return bs.build(bs.Model(PushedMass()).prescribe("source.f", Constant(3.0)), 0.5, n_points=6)


def test_the_domain_survives_compilation(pushed: bs.Simulator) -> None:
    info = {p.name: p for p in pushed.compiled.parameters}
    assert tuple(info) == pushed.compiled.parameter_names
    assert info["mass.m"].domain == POSITIVE and info["mass.m"].component == "mass"
    assert info["r"].domain == FRACTION and info["r"].component == ""


@pytest.mark.parametrize("m", [-50.0, 0.0])
def test_simulator_run_refuses_a_mass_that_is_not_positive(pushed: bs.Simulator, m: float) -> None:
    with pytest.raises(ParameterDomainError) as err:
        pushed.run({"mass.m": m})
    assert isinstance(err.value, SimulationError)  # the CLI's user errors: exit code 2
    text = str(err.value)
    assert f"parameter 'm' of component 'mass' (mass) is {m:g} kg; it must be > 0 kg" in text
    assert err.value.problems == (("mass.m", m, text.split(". The run")[0]),)
    assert err.value.partial is None  # nothing was simulated


def test_simulator_accepts_the_boundary_and_names_every_bad_value(pushed: bs.Simulator) -> None:
    assert pushed.run({"r": 1.0}).complete  # (0, 1] holds 1
    with pytest.raises(ParameterDomainError) as err:
        pushed.run({"r": 0.0, "mass.m": -1.0})
    assert sorted(name for name, _, _ in err.value.problems) == ["mass.m", "r"]
    assert "parameter 'r' of the model (a ratio) is 0; it must be in (0, 1]" in str(err.value)
    with pytest.raises(ParameterDomainError):
        pushed.check_parameter_domains({"r": 2.0})
    pushed.check_parameter_domains({"r": 1.0})  # no error


class Slide(Component):
    """``m*der(v) == f`` with the mass declared with or without its domain."""

    def __init__(self, domain: Domain | None) -> None:
        super().__init__("slide")
        m = self.parameter("m", 2.0, unit="kg", description="slide mass", domain=domain)
        v, f = self.variable("v", unit="m/s", fixed=True), self.input("f", unit="N")
        self.equations(m * bs.der(v) == f)


def test_the_domain_is_checked_ahead_of_the_divisors() -> None:
    def run(domain: Domain | None) -> str:
        sim = bs.build(bs.Model(Slide(domain)).prescribe("f", Constant(1.0)), 0.1, n_points=3)
        with pytest.raises(SimulationError) as err:
            sim.run({"m": 0.0})
        return str(err.value)

    # Undeclared, a zero mass is caught only as a symptom: the tearing divides by it.
    assert "divisor of the model is zero" in run(None)
    # Declared, the message says what is wrong with the value itself.
    text = run(POSITIVE)
    assert text.startswith("parameter 'm' of the model (slide mass) is 0 kg; it must be > 0 kg")
    assert "divisor" not in text


def test_domain_problem_sentence() -> None:
    assert domain_problem("m", 1.0, POSITIVE, unit="kg") == ""
    assert domain_problem("m", 1.0, None) == ""
    assert domain_problem(
        "piston.m", -50.0, POSITIVE, unit="kg", component="piston", description="slide mass"
    ) == ("parameter 'm' of component 'piston' (slide mass) is -50 kg; it must be > 0 kg")


# -- case files and the command line -------------------------------------------------------


@pytest.mark.parametrize("mass", ["-50 kg", "0 kg"])
def test_backsim_run_with_a_mass_not_positive_exits_2_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], mass: str
) -> None:
    path = edited_case(tmp_path, 'm = "50 kg"', f'm = "{mass}"')
    code, out, err = run_cli(capsys, "run", str(path), "--out", str(tmp_path / "out"))
    assert code == 2
    assert "Traceback" not in err and out == ""
    assert f"{path}: parameters.m: parameter 'm' of the model (moving mass)" in err
    assert f"is {mass}; it must be > 0 kg" in err
    assert "Change it in the case file's [parameters]" in err
    assert len(err.strip().splitlines()) == 1  # one paragraph


def test_a_variant_value_outside_names_the_variant_key(tmp_path: Path) -> None:
    path = edited_case(tmp_path, "alpha = 0.5", "alpha = 0")
    with pytest.raises(CaseError) as err:
        load_case(path)
    assert err.value.key == "variants.table2.alpha"
    assert "parameter 'alpha' of the model (area ratio, annulus to piston) is 0" in str(err.value)
    assert "in (0, 1]" in str(err.value) and "[variants.table2]" in str(err.value)


def test_values_on_the_boundary_of_a_domain_load(tmp_path: Path) -> None:
    # alpha = 1 (Table 1) is the closed end of (0, 1]; no leakage is >= 0.
    path = edited_case(tmp_path, 'C_Li = "1.6e-13 m^3/(s*Pa)"', "C_Li = 0")
    case = load_case(path)
    assert case.variant("table1").parameters["alpha"] == 1.0
    assert case.parameters["C_Li"] == 0.0


def test_a_negative_supply_pressure_is_a_domain_error_of_p_S(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = edited_case(tmp_path, 'p_S = "200 bar"', 'p_S = "-200 bar"')
    with pytest.raises(CaseError) as err:
        load_case(path)
    assert err.value.key == "parameters.p_S"
    text = str(err.value)
    assert "parameter 'p_S' of the model (supply pressure) is -2e+07 Pa; it must be > 0 Pa" in text
    assert "limits" not in text  # was: "limits.p_A.upper: upper ... is below lower"
    code, _, stderr = run_cli(capsys, "compare", str(path), "--out", str(tmp_path / "out"))
    assert code == 2 and "parameters.p_S" in stderr and "Traceback" not in stderr


# -- studies -------------------------------------------------------------------------------


def test_a_sweep_over_the_mass_records_the_nonsense_ones_as_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = edited_case(tmp_path)
    out = tmp_path / "sweep"
    argv = ["sweep", str(path), "--param", "m=-50:50:5", "--workers", "1", "--quiet"]
    code, stdout, stderr = run_cli(capsys, *argv, "--out", str(out))
    assert code == 0, stderr
    t = load_table(out).set_index("m")
    assert list(t.index) == [-50.0, -25.0, 0.0, 25.0, 50.0]
    refused = t[t["refused"]]
    assert list(refused.index) == [-50.0, -25.0, 0.0]
    assert not refused["ok"].any() and not refused["feasible"].any()
    assert refused["energy_in_J"].isna().all()
    for m, text in refused["error"].items():
        assert f"parameter 'm' of the model (moving mass) is {m:g} kg; it must be > 0 kg" in text
    run = t[~t["refused"]]
    assert run["ok"].all() and (run["energy_in_J"] > 0).all() and (run["error"] == "").all()
    assert "done 5, failed 0, refused 3, feasible" in stdout
    assert "refused (not run, a parameter outside its domain)" in stdout


def test_an_optimization_takes_refused_designs_as_infeasible(tmp_path: Path) -> None:
    from backsim.studies.optimize import optimize, parse_design_option, settings_from_case

    case = load_case(edited_case(tmp_path))
    # Two starts of a Latin hypercube: one among the negative masses, one among the
    # positive ones; the refused designs are infeasible evaluations with the message.
    design = (parse_design_option(case, "m=-50kg:50kg"),)
    opt = optimize(case, settings_from_case(case, design=design, starts=2, max_evals=8))
    refused = [e for e in opt.evaluations if e.design["m"] <= 0]
    assert refused and all(not e.feasible and math.isnan(e.objective) for e in refused)
    assert all("parameter 'm' of the model (moving mass)" in e.error for e in refused)
    assert all("it must be > 0 kg" in e.error for e in refused)
    assert opt.best.design["m"] > 0 and opt.best.error == ""
