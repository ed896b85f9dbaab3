"""FMU export (issue 13): FMI 2.0 FMUs of backsim models, run by FMPy, a real importer.

Every simulation result is held against a closed form, except for the servo, whose
forward FMU is held against the prescribed duty cycle and against backsim's own forward
run of the same model with the same input:

- mass-spring-damper m x'' + c x' + k x = F from rest under a constant force F:
  x(t) = F/k (1 - e^{-z w t} (cos(w_d t) + z w / w_d sin(w_d t))), w = sqrt(k/m),
  z = c / (2 m w), w_d = w sqrt(1 - z^2); its inverse F = m x'' + c x' + k x;
- an algebraic loop x' = -y, y^3 + y = s^3 + s with s = x + F: y = s (the cubic is
  monotonic), so x = -F + (x0 + F) e^{-t};
- a switch x' = F - k max(x - 1, 0) from x = 0, F = 1: x = t up to t = 1, then
  x = 1 + (1 - e^{-k (t - 1)}) / k;
- the paper's section 3.2: G(s) = 1/(s + 1)^2 driven by u = 1 + e^{-5s}(24 - 80s)
  (s = t - 0.5, u = 0 before) gives y = 1 - e^{-5s}(1 + 5s), the filtered step
  (eqs. 9-11); its inverse gives u back from y, y', y'';
- the closed loop of ``backsim track`` (``closed_loop_fmu``) around the integrator
  y' = b u of tests/integration/test_track.py: P control k (a PID, or a state feedback
  placed at -b k) on a ramp reference gives the error of ``p_error`` (derived there),
  and the exact feedforward u_ff = v/b gives none. The servo's closed loop is held
  against its prescribed position and ``backsim track``'s own run.

Co-simulation is driven through FMPy's FMU2Slave with first-order hold of the input
table (fmi2SetRealInputDerivatives): FMPy's ``simulate_fmu(set_input_derivatives=True)``
sizes its array of derivatives for nine inputs (FMPy 0.3.x), so the loop is written here.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import test_track as integrator  # the integrator's case and closed forms, beside this file

import backsim as bs
from backsim.compiler.errors import DerivativeError
from backsim.fmi import Experiment, FmuError, export_fmu
from backsim.library.blocks import Source, TransferFunction
from backsim.library.signals import Constant, Expression, Filter, Spline, Step
from backsim.simulate.jit import compiler
from backsim.studies.case import Case, load_case
from backsim.studies.evaluate import build_simulator
from backsim.studies.track import closed_loop_fmu, track
from conftest import ROOT, SERVO_CASE

fmpy = pytest.importorskip("fmpy", reason="FMPy (the test extras) runs the exported FMUs")
from fmpy import extract, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler (gcc) to build FMUs")

M, C, K = 2.0, 3.0, 50.0


class MassSpring(bs.Component):
    """m x'' + c x' + k x = F, at rest at x = 0 (built with init="start")."""

    def __init__(self) -> None:
        super().__init__("msd", "mass-spring-damper")
        self.F = self.input("F", unit="N", description="applied force")
        self.x = self.variable("x", unit="m", start=0.0, description="position")
        self.v = self.variable("v", unit="m/s", start=0.0)
        m = self.parameter("m", M, unit="kg", domain=bs.POSITIVE, description="mass")
        c = self.parameter("c", C, unit="N*s/m", domain=bs.NON_NEGATIVE)
        k = self.parameter("k", K, unit="N/m")
        self.equations(
            bs.der(self.x) == self.v, m * bs.der(self.v) == self.F - c * self.v - k * self.x
        )


class Loop(bs.Component):
    """x' = -a y with y^3 + y = s^3 + s, s = x + F (a loop the compiler tears)."""

    def __init__(self) -> None:
        super().__init__("loop")
        self.F = self.input("F")
        self.x = self.variable("x", start=1.0, fixed=True)
        self.y = self.variable("y", start=0.5)
        a = self.parameter("a", 1.0)
        s = self.x + self.F
        self.equations(bs.der(self.x) == -a * self.y, self.y**3 + self.y == s**3 + s)


class Tank(bs.Component):
    """x' = F - k max(x - 1, 0): an overflow that starts at x = 1 (a switch)."""

    def __init__(self) -> None:
        super().__init__("tank")
        self.F = self.input("F", unit="m/s")
        self.x = self.variable("x", unit="m", start=0.0, fixed=True)
        k = self.parameter("k", 2.0, unit="1/s")
        self.equations(bs.der(self.x) == self.F - k * bs.max(self.x - 1.0, 0.0))


def mass_spring_x(t: np.ndarray, force: float, k: float = K) -> np.ndarray:
    w = math.sqrt(k / M)
    z = C / (2 * M * w)
    wd = w * math.sqrt(1 - z * z)
    decay = np.exp(-z * w * t) * (np.cos(wd * t) + z * w / wd * np.sin(wd * t))
    return force / k * (1 - decay)


def export(model: bs.Model, folder: Path, name: str, **options: object) -> str:
    path = folder / f"{name}.fmu"
    export_fmu(model, name, **options).write(path)  # type: ignore[arg-type]
    return str(path)


def instantiate(path: str) -> tuple[FMU2Slave, dict[str, int]]:
    """FMPy's FMU2Slave of the FMU at ``path``, instantiated, and the value reference of
    each variable by name."""
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(path),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="test",
    )
    fmu.instantiate()
    return fmu, vr


def cosimulate(
    path: str,
    time: np.ndarray,
    inputs: dict[str, np.ndarray],
    outputs: list[str],
    tolerance: float = 1e-10,
    parameters: dict[str, float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """FMPy's FMU2Slave stepped along ``time``, each input a first-order hold of its
    table (a time given twice is a jump), the tunable ``parameters`` set before the
    initialization; the outputs after each step."""
    fmu, vr = instantiate(path)
    if parameters:
        fmu.setReal([vr[n] for n in parameters], list(parameters.values()))
    fmu.setupExperiment(tolerance=tolerance, startTime=float(time[0]))
    fmu.enterInitializationMode()
    refs = [vr[n] for n in inputs]
    table = np.array(list(inputs.values()))
    fmu.setReal(refs, list(table[:, 0]))
    fmu.exitInitializationMode()
    out_refs = [vr[n] for n in outputs]
    times, rows = [float(time[0])], [fmu.getReal(out_refs)]
    for k in range(len(time) - 1):
        h = float(time[k + 1] - time[k])
        if h <= 0:  # a jump: the next step starts from the value after it
            continue
        fmu.setReal(refs, list(table[:, k]))
        fmu.setRealInputDerivatives(
            refs, [1] * len(refs), list((table[:, k + 1] - table[:, k]) / h)
        )
        fmu.doStep(currentCommunicationPoint=float(time[k]), communicationStepSize=h)
        times.append(float(time[k + 1]))
        rows.append(fmu.getReal(out_refs))
    fmu.terminate()
    fmu.freeInstance()
    return np.array(times), np.array(rows)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fmu")


@pytest.fixture(scope="module")
def mass_spring(folder: Path) -> str:
    """The forward FMU of the mass-spring-damper (its force an input)."""
    backward = bs.Model(MassSpring()).prescribe("x", Expression(lambda t: 0.1 * t**2))
    experiment = Experiment(0.0, 2.0, 1e-8, 0.01)
    return export(backward, folder, "msd_forward", init="start", experiment=experiment)


# -- small models against closed forms ---------------------------------------------------


@pytest.mark.parametrize("kind", ["ModelExchange", "CoSimulation"])
def test_forward_mass_spring_follows_the_closed_form(mass_spring: str, kind: str) -> None:
    assert validate_fmu(mass_spring) == []
    r = simulate_fmu(
        mass_spring,
        fmi_type=kind,
        start_values={"F": 10.0},
        output=["x", "v", "der(v)"],
        output_interval=0.01,
        relative_tolerance=1e-10,
    )
    assert r["time"][-1] == pytest.approx(2.0)  # the default experiment's stop time
    exact = mass_spring_x(r["time"], 10.0)
    assert np.max(np.abs(r["x"] - exact)) < 1e-7
    # the derivative variable is the model's equation, evaluated by the FMU
    assert np.max(np.abs(M * r["der(v)"] - (10.0 - C * r["v"] - K * r["x"]))) < 1e-9


def test_parameters_are_tunable_with_units(mass_spring: str) -> None:
    md = read_model_description(mass_spring)
    by_name = {v.name: v for v in md.modelVariables}
    k = by_name["k"]
    assert (k.causality, k.variability, k.initial, k.unit) == (
        "parameter",
        "tunable",
        "exact",
        "N/m",
    )
    assert float(k.start) == K
    # a closed end of a domain is FMI's min; an open one (m > 0) cannot be stated
    assert float(by_name["c"].min) == 0.0 and by_name["m"].min is None
    units = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert (units["N/m"].kg, units["N/m"].s, units["N/m"].m) == (1, -2, 0)
    assert by_name["der(x)"].derivative is by_name["x"]
    r = simulate_fmu(
        mass_spring,
        fmi_type="CoSimulation",
        start_values={"F": 10.0, "k": 80.0},
        output=["x"],
        output_interval=0.01,
        relative_tolerance=1e-10,
    )
    assert np.max(np.abs(r["x"] - mass_spring_x(r["time"], 10.0, k=80.0))) < 1e-7


def test_backward_mass_spring_gives_the_force(folder: Path) -> None:
    x = Expression(lambda t: 0.1 * t**2 + 0.05 * ca.sin(3 * t))
    backward = bs.Model(MassSpring()).prescribe("x", x)
    path = export(backward, folder, "msd_back", direction="backward", init="start")
    assert validate_fmu(path) == []
    md = read_model_description(path)
    assert [v.name for v in md.modelVariables if v.causality == "input"] == [
        "x",
        "der(x)",
        "der(x,2)",
    ]
    assert [v.name for v in md.modelVariables if v.causality == "output"] == ["F"]
    t = np.linspace(0.0, 2.0, 201)
    xs = {
        "x": 0.1 * t**2 + 0.05 * np.sin(3 * t),
        "der(x)": 0.2 * t + 0.15 * np.cos(3 * t),
        "der(x,2)": 0.2 - 0.45 * np.sin(3 * t),
    }
    times, out = cosimulate(path, t, xs, ["F"])
    force = M * xs["der(x,2)"] + C * xs["der(x)"] + K * xs["x"]
    assert np.max(np.abs(out[:, 0] - np.interp(times, t, force))) < 1e-9


@pytest.mark.parametrize("kind", ["ModelExchange", "CoSimulation"])
def test_algebraic_loop_is_solved_inside_the_fmu(folder: Path, kind: str) -> None:
    path = folder / "loop.fmu"
    if not path.exists():
        fmu = export_fmu(bs.Model(Loop()).prescribe("F", Constant(0.5)), "loop", init="start")
        assert fmu.interface.compiled.tear_names == ("y",)  # a torn block, not solved by hand
        fmu.write(path)
    r = simulate_fmu(
        str(path),
        fmi_type=kind,
        stop_time=3.0,
        start_values={"F": 0.5},
        output=["x", "y"],
        output_interval=0.01,
        relative_tolerance=1e-10,
    )
    exact = -0.5 + 1.5 * np.exp(-r["time"])
    assert np.max(np.abs(r["x"] - exact)) < 1e-8
    assert np.max(np.abs(r["y"] - (r["x"] + 0.5))) < 1e-10


@pytest.mark.parametrize("kind", ["ModelExchange", "CoSimulation"])
def test_a_switch_is_an_event(folder: Path, kind: str) -> None:
    path = folder / "tank.fmu"
    if not path.exists():
        export_fmu(bs.Model(Tank()).prescribe("F", Constant(1.0)), "tank", init="start").write(path)
    assert read_model_description(str(path)).numberOfEventIndicators == 1
    r = simulate_fmu(
        str(path),
        fmi_type=kind,
        stop_time=3.0,
        start_values={"F": 1.0},
        output=["x"],
        output_interval=0.01,
        relative_tolerance=1e-10,
    )
    t = r["time"]
    exact = np.where(t <= 1.0, t, 1.0 + (1.0 - np.exp(-2.0 * (t - 1.0))) / 2.0)
    assert np.max(np.abs(r["x"] - exact)) < 1e-7


def paper_models() -> tuple[bs.Model, np.ndarray]:
    """Paper section 3.2: the backward model of G(s) = 1/(s + 1)^2, and a time grid
    with the step at 0.5 s given twice (the jump of u)."""
    reference = Filter(
        Step(1.0, start_time=0.5), order=2, f_cut=5 / (2 * math.pi), normalized=False
    )
    backward = bs.Model(TransferFunction("G", b=[1.0], a=[1.0, 2.0, 1.0])).prescribe("y", reference)
    t = np.concatenate([np.linspace(0.0, 0.5, 51), np.linspace(0.5, 4.0, 35001)])
    return backward, t


def test_paper_forward_fmu_reproduces_the_filtered_step(folder: Path) -> None:
    backward, t = paper_models()
    path = export(backward, folder, "paper_forward", init="start")
    s = t - 0.5
    after = np.arange(len(t)) >= 51  # the right value at the step, then on
    u = np.where(after, 1 + np.exp(-5 * s) * (24 - 80 * s), 0.0)
    times, out = cosimulate(path, t, {"u": u}, ["y"])
    sigma = np.maximum(times - 0.5, 0.0)
    exact = 1 - np.exp(-5 * sigma) * (1 + 5 * sigma)
    assert np.max(np.abs(out[:, 0] - exact)) < 1e-6


def test_paper_backward_fmu_gives_eq_11(folder: Path) -> None:
    backward, t = paper_models()
    path = export(backward, folder, "paper_backward", direction="backward")
    s = np.maximum(t - 0.5, 0.0)
    e = np.exp(-5 * s)
    y = {"y": 1 - e * (1 + 5 * s), "der(y)": 25 * s * e, "der(y,2)": 25 * e * (1 - 5 * s)}
    y = {k: np.where(t >= 0.5, v, 0.0) for k, v in y.items()}
    times, out = cosimulate(path, t[51:], {k: v[51:] for k, v in y.items()}, ["u"])
    sigma = times - 0.5
    assert np.max(np.abs(out[:, 0] - (1 + np.exp(-5 * sigma) * (24 - 80 * sigma)))) < 1e-9


def test_inputs_are_interpolated_to_first_order(folder: Path) -> None:
    """x' = F with F = 2t given only at t = 0 and t = 1 (one step): the slope makes x = t^2
    exact; without it the input is held and x = 0."""
    path = folder / "integrator.fmu"
    if not path.exists():
        export_fmu(
            bs.Model(Tank()).prescribe("F", Constant(0.0)), "integrator", init="start"
        ).write(path)
    _, out = cosimulate(str(path), np.array([0.0, 0.5]), {"F": np.array([0.0, 1.0])}, ["x"])
    assert out[-1, 0] == pytest.approx(0.25, abs=1e-12)  # the integral of 2t over [0, 0.5]


def test_the_example_of_docs_fmu_md_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    text = (ROOT / "docs" / "fmu.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks
    monkeypatch.chdir(tmp_path)
    scope: dict[str, object] = {}
    for block in blocks:
        exec(compile(block, "docs/fmu.md", "exec"), scope)
    assert validate_fmu(str(tmp_path / "paper_forward.fmu")) == []
    assert scope["backward_fmu"].interface.outputs == ("u",)  # type: ignore[attr-defined]


# -- what an FMU cannot hold, and the errors ----------------------------------------------


def test_a_source_inside_the_model_is_refused() -> None:
    class Driven(bs.Component):
        def __init__(self) -> None:
            super().__init__("driven")
            src = self.add(Source("src", Step(1.0, start_time=0.5)))
            self.x = self.variable("x", start=0.0, fixed=True)
            self.equations(bs.der(self.x) == src.y)

    with pytest.raises(FmuError, match=r"sources of its own: src \(.*step"):
        export_fmu(bs.Model(Driven()), "driven", init="start")


def test_an_input_the_forward_model_differentiates_is_refused() -> None:
    class Differentiator(bs.Component):
        def __init__(self) -> None:
            super().__init__("d")
            self.u = self.input("u")
            self.y = self.output("y")
            self.equations(self.y == bs.der(self.u))

    backward = bs.Model(Differentiator()).prescribe("y", Expression(lambda t: t))
    with pytest.raises(DerivativeError, match="FMU input supplies no derivatives"):
        export_fmu(backward, "differentiator", init="start")


@pytest.mark.parametrize(
    ("options", "words"),
    [
        ({"identifier": "2fast"}, "must be a C identifier"),
        ({"kinds": ("me", "fmi3")}, "me \\(model exchange\\) and/or cs"),
        ({"direction": "sideways"}, "forward or backward"),
    ],
)
def test_wrong_options_are_refused(options: dict[str, object], words: str) -> None:
    given = {"identifier": "tank", **options}
    with pytest.raises(FmuError, match=words):
        export_fmu(bs.Model(Tank()).prescribe("F", Constant(1.0)), **given)  # type: ignore[arg-type]


def test_no_c_compiler_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("backsim.fmi.archive.compiler", lambda: None)
    with pytest.raises(FmuError, match=r"no C compiler found.*Install gcc"):
        export_fmu(bs.Model(Tank()).prescribe("F", Constant(1.0)), "tank", init="start")


def test_a_failing_c_compiler_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CC", "false")  # runs, and fails
    with pytest.raises(FmuError, match=r"the C compiler .*false failed"):
        export_fmu(bs.Model(Tank()).prescribe("F", Constant(1.0)), "tank", init="start")


def test_a_computed_variable_cannot_be_set(mass_spring: str, capfd: pytest.CaptureFixture) -> None:
    fmu, vr = instantiate(mass_spring)
    fmu.setReal([vr["x"]], [0.1])  # a state's start value: settable before initialization
    with pytest.raises(Exception, match="fmi2SetReal"):
        fmu.setReal([vr["der(v)"]], [1.0])
    fmu.freeInstance()
    assert "der(v) is computed by the model and cannot be set" in capfd.readouterr().out


def test_the_archive_holds_description_binary_and_source(mass_spring: str) -> None:
    with zipfile.ZipFile(mass_spring) as zf:
        names = set(zf.namelist())
        root = ET.fromstring(zf.read("modelDescription.xml"))
    assert {"modelDescription.xml", "sources/msd_forward.c"} <= names
    assert any(n.startswith("binaries/") and "/msd_forward." in n for n in names)
    assert root.get("fmiVersion") == "2.0"
    assert root.find("ModelExchange").get("modelIdentifier") == "msd_forward"
    assert root.find("CoSimulation").get("canInterpolateInputs") == "true"


# -- the servo drive of the paper -----------------------------------------------------------


@pytest.fixture(scope="module")
def servo() -> tuple[Case, bs.Result]:
    """The canonical case and its backward run, Table 2, on a fine grid."""
    case = load_case(SERVO_CASE)
    sim = build_simulator(case, output_step=1e-4, rtol=1e-10, atol=1e-10)
    return case, sim.run(dict(case.variant("table2").parameters))


def servo_fmu(case: Case, folder: Path, direction: str) -> str:
    parameters = dict(case.variant("table2").parameters)
    model = case.build_model()
    return export(model, folder, f"servo_{direction}", direction=direction, parameters=parameters)


@pytest.mark.slow
def test_servo_forward_fmu_reproduces_the_duty_cycle(
    folder: Path, servo: tuple[Case, bs.Result]
) -> None:
    """The forward servo FMU driven by the backward run's u and F_ext (Table 2).

    Up to the first valve-edge switch it follows the prescribed x_p to 1e-5 m. At each
    switch of max(x_V -+ x_o, 0) the spool position x_V of the backward solution has a
    kink, which the spool's second-order dynamics follow only with an impulse in u; the
    backward run gives a jump instead, so any forward run of this model, backsim's own
    included, departs from x_p by up to about 6e-5 m after the switches. The FMU agrees
    with backsim's forward run of the same model and input to 1e-6 m (co-simulation)
    and 1e-5 m (model exchange, FMPy's CVode at its tolerance 1e-6).
    """
    case, res = servo
    path = servo_fmu(case, folder, "forward")
    assert validate_fmu(path) == []
    t = res.time
    times, out = cosimulate(path, t, {"u": res["u"], "F_ext": res["F_ext"]}, ["x_p"], 1e-9)
    xp = np.interp(times, t, res["x_p"])
    before = times < res.events[0][0]  # the first valve-edge switch
    assert np.max(np.abs(out[before, 0] - xp[before])) < 1e-5
    assert np.max(np.abs(out[:, 0] - xp)) < 6e-5
    forward = bs.Model(case.model.factory())
    for name in ("u", "F_ext"):
        forward = forward.prescribe(name, Spline.from_result(res, name))
    fs = bs.build(forward, 1.6, output_step=1e-4, rtol=1e-10, atol=1e-10, init="start")
    fr = fs.run(dict(res.parameters), start={n: res[n][0] for n in fs.compiled.state_names})
    assert np.max(np.abs(out[:, 0] - np.interp(times, fr.time, fr["x_p"]))) < 1e-6
    me = simulate_fmu(
        path,
        fmi_type="ModelExchange",
        input=np.rec.fromarrays([t, res["u"], res["F_ext"]], names="time,u,F_ext"),
        output=["x_p"],
        output_interval=1e-4,  # FMPy sets the inputs between CVode's steps only
        relative_tolerance=1e-6,
    )
    assert np.max(np.abs(me["x_p"] - np.interp(me["time"], fr.time, fr["x_p"]))) < 1e-5


@pytest.mark.slow
def test_servo_backward_fmu_computes_the_valve_command(
    folder: Path, servo: tuple[Case, bs.Result]
) -> None:
    """The backward servo FMU driven by x_p, F_ext and their derivatives from the
    backward run gives its valve command u (away from the switch instants, where u
    jumps) and its energy drawn."""
    case, res = servo
    path = servo_fmu(case, folder, "backward")
    assert validate_fmu(path) == []
    md = read_model_description(path)
    names = [v.name for v in md.modelVariables if v.causality == "input"]
    assert names[:4] == ["F_ext", "der(F_ext)", "der(F_ext,2)", "der(F_ext,3)"]
    assert names[4:] == ["x_p", "der(x_p)", *(f"der(x_p,{k})" for k in range(2, 6))]
    times, out = cosimulate(path, res.time, {n: res[n] for n in names}, ["u", "E_in"], 1e-9)
    events = res.time[np.flatnonzero(np.diff(res.time) == 0)]
    away = np.array([np.min(np.abs(events - s)) > 1e-9 for s in times])
    u = np.interp(times, res.time, res["u"])
    assert np.max(np.abs(out[away, 0] - u[away])) < 1e-5
    assert out[-1, 1] == pytest.approx(res["E_in"][-1], rel=1e-6)


# -- the closed loop of backsim track ---------------------------------------------------------


def loop_fmu(folder: Path, control: str, name: str) -> str:
    """The closed-loop FMU of test_track's integrator case with ``control`` (TOML)."""
    case = load_case(integrator.write_case(folder, control))
    path = folder / f"{name}.fmu"
    closed_loop_fmu(case, name, kinds=("cs",), jit=False).fmu.write(path)
    return str(path)


def ramp_reference(step: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """The integrator case's duty cycle on a grid holding its corners: at rest, a ramp
    of slope V from T1 to T2, held."""
    t = np.linspace(0.0, integrator.T_END, round(integrator.T_END / step) + 1)
    return t, integrator.V * np.clip(t - integrator.T1, 0.0, integrator.T2 - integrator.T1)


@pytest.mark.parametrize(
    ("controller", "gain"),
    [
        ('{ kind = "pid", k_p = 4 }', "controller.k_p"),
        # u = -K (y - y_ref) with K = lambda/b = 4: the same P loop
        (
            '{ kind = "design", method = "pole placement", time = 0.5, poles = [-2] }',
            "controller.K_1_1",
        ),
    ],
)
def test_closed_loop_fmu_of_a_p_loop_follows_the_hand_derived_error(
    tmp_path: Path, controller: str, gain: str
) -> None:
    control = f"[control]\nfeedforward = false\ncontroller = {controller}\n"
    path = loop_fmu(tmp_path, control, "p_loop")
    assert validate_fmu(path) == []
    md = read_model_description(path)
    causality = {v.name: (v.causality, v.variability) for v in md.modelVariables}
    assert [n for n, c in causality.items() if c[0] == "input"] == ["y_ref"]
    assert {n for n, c in causality.items() if c[0] == "output"} == {"y", "u", "y_error"}
    assert causality[gain] == ("parameter", "tunable")
    t, r = ramp_reference()
    for k in (4.0, 8.0):  # the design's gain, then tuned in the FMU
        times, out = cosimulate(path, t, {"y_ref": r}, ["y", "u", "y_error"], 1e-10, {gain: k})
        assert np.max(np.abs(out[:, 2] - integrator.p_error(times, k))) < 1e-7
        assert np.max(np.abs(out[:, 0] - r - out[:, 2])) < 1e-12
        assert np.max(np.abs(out[:, 1] + k * out[:, 2])) < 1e-9  # u = -k e


def test_closed_loop_fmu_with_the_exact_feedforward_does_not_err(tmp_path: Path) -> None:
    control = '[control]\nfeedforward = true\ncontroller = { kind = "pid", k_p = 4 }\n'
    path = loop_fmu(tmp_path, control, "feedforward_loop")
    grid, ramp = ramp_reference()
    # u_ff = V/B on the ramp: it jumps at T1 and T2, each corner given twice
    i1, i2 = (int(np.argmin(np.abs(grid - c))) for c in (integrator.T1, integrator.T2))
    pieces = (slice(None, i1 + 1), slice(i1, i2 + 1), slice(i2, None))
    t = np.concatenate([grid[k] for k in pieces])
    r = np.concatenate([ramp[k] for k in pieces])
    u_ff = np.concatenate([np.full(grid[k].size, v) for k, v in zip(pieces, (0.0, 1.0, 0.0))])
    u_ff *= integrator.V / integrator.B
    times, out = cosimulate(path, t, {"u_ff": u_ff, "y_ref": r}, ["y", "u", "y_error"])
    assert times[-1] == pytest.approx(integrator.T_END)
    assert np.max(np.abs(out[:, 2])) < 1e-8


@pytest.mark.slow
def test_closed_loop_servo_fmu_tracks_the_duty_cycle(tmp_path: Path) -> None:
    """The closed loop of the servo's [control] table (LQR state feedback with the
    feedforward of Table 2's backward run), exported and run by FMPy over the whole
    cycle, driven by the backward run's u, states and F_ext as input tables on its
    0.1 ms grid: it follows the prescribed x_p to 1e-5 m (open loop, the same inputs
    leave 6e-5 m: test_servo_forward_fmu_reproduces_the_duty_cycle; with the gains
    tuned to zero it is that open loop) and agrees with backsim track's closed loop."""
    text = SERVO_CASE.read_text(encoding="utf-8")
    for old, new in (
        ('output_step = "1 ms"', 'output_step = "0.1 ms"'),
        ("rtol = 1e-7", "rtol = 1e-10"),
        ("atol = 1e-7", "atol = 1e-10"),
    ):
        assert text.count(old) == 1
        text = text.replace(old, new)
    fine = tmp_path / "case.toml"
    fine.write_text(text, encoding="utf-8")
    case = load_case(fine)
    loop = closed_loop_fmu(case, "servo_closed_loop", "table2", kinds=("cs",), jit=False)
    path = str(loop.fmu.write(tmp_path / "servo_closed_loop.fmu"))
    assert validate_fmu(path) == []
    states = ("v_p", "p_A", "p_B", "x_V", "w_V")
    assert loop.inputs == ("F_ext", "u_ff", "x_p_ref", *(f"{s}_ref" for s in states))
    assert loop.outputs == ("x_p", "u", "x_p_error")
    outcome = track(case, "table2", robustness_study=False, jit=False)
    res = outcome.runs[0].result  # the backward run: perfect control
    table = {"F_ext": res["F_ext"], "u_ff": res["u"], "x_p_ref": res["x_p"]}
    table |= {f"{s}_ref": res[s] for s in states}
    times, out = cosimulate(path, res.time, table, ["x_p", "u", "x_p_error"], 1e-9)
    assert times[-1] == pytest.approx(1.6)
    prescribed = np.interp(times, res.time, res["x_p"])
    assert np.max(np.abs(out[:, 0] - prescribed)) < 1e-5
    assert np.max(np.abs(out[:, 2] - (out[:, 0] - prescribed))) < 1e-12
    assert np.max(np.abs(out[:, 1])) <= 1.0  # the valve within +-100 %
    closed = outcome.loop("closed_loop").run.result
    assert np.max(np.abs(out[:, 0] - np.interp(times, closed.time, closed["x_p"]))) < 1e-6
    zero = {f"controller.K_1_{j}": 0.0 for j in range(1, 7)}
    _, open_loop = cosimulate(path, res.time, table, ["x_p"], 1e-9, zero)
    assert 1e-5 < np.max(np.abs(open_loop[:, 0] - prescribed)) < 1e-4
