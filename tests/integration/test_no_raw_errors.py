"""Property test: no raw numpy, SciPy or CasADi error ever reaches the user.

Random small equation models (1-4 variables, 1-4 equations, random expressions of
``+ - * / ** sin cos exp log sqrt``, ``der(x)``, ``der(x, 2)``, parameters, constants
including 0 and huge ones, possibly an input driven by a known signal) are written,
built and run. Many of them are broken on purpose: under- or over-determined,
singular, dividing by a variable that starts at 0, taking the root or logarithm of a
negative number. Each may fail, but only with a backsim error (its class defined in a
``backsim`` module) whose message is non-empty and speaks of the model, not of the
numerical library underneath. A run that returns a complete result has finite values
everywhere.

Each drawn model is also a standalone script (:meth:`ModelSpec.script`), so a failure
prints a reproducer. A longer search: ``BACKSIM_HYPOTHESIS=long pytest
tests/test_no_raw_errors.py`` (or set ``BACKSIM_RAW_EXAMPLES`` to a number of examples;
``BACKSIM_RAW_JIT=1`` builds the random models as compiled code).
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import currently_in_test_context, event, given, settings
from hypothesis import strategies as st

import backsim as bs
from backsim.library.signals import Constant, Filter, Sine, Step

#: Words that betray a raw error of the numerical layer in a message.
RAW_WORDS = ("casadi", "numpy", "linalgerror", "traceback")

#: Examples per run in CI (the "ci" profile's 8 are too few to mix valid and broken).
CI_EXAMPLES = 150

# -- the random models, as data ------------------------------------------------------
CONSTANTS = (0.0, 1.0, -1.0, 2.0, 0.5, -3.0, 1e6, 1e300, -1e300, 1e-300)
STARTS = (0.0, 0.0, 1.0, -1.0, 0.5, 2.0, 1e6)
PARAMETER_VALUES = (0.0, 1.0, -2.0, 3.5, 1e300)
UNARY = ("sin", "cos", "exp", "log", "sqrt")
BINARY = ("+", "-", "*", "/")
SIGNALS = (
    "Constant(0.0)",
    "Constant(1.5)",
    "Step(1.0, start_time=0.1)",
    "Sine(1.0, 1.0)",
    "Filter(Step(1.0, start_time=0.1), order=2, f_cut=1.0)",
)
T_ENDS = (0.5, 1.0, 3.0)
OUTPUT_STEPS = (0.01, 0.05)
#: Size of a random expression (leaves).
MAX_LEAVES = 5


@dataclass(frozen=True)
class ModelSpec:
    """A random model: declarations and equations as source text."""

    variables: tuple[tuple[str, float, bool], ...]  # (name, start, fixed)
    parameters: tuple[tuple[str, float], ...]
    has_input: bool  # an input ``u`` is declared
    prescribed: str | None  # the variable driven by ``signal`` ("u", "x0", ...) or None
    signal: str
    equations: tuple[tuple[str, str], ...]  # (lhs, rhs)
    init: str
    t_end: float
    output_step: float
    jit: bool | None = None  # None: the session's default (interpreted in the suite)

    def component_source(self) -> str:
        lines = [
            "class Random(bs.Component):",
            "    def __init__(self):",
            '        super().__init__("random")',
        ]
        for name, start, fixed in self.variables:
            lines.append(
                f'        {name} = self.variable("{name}", start={start!r}, fixed={fixed})'
            )
        for name, value in self.parameters:
            lines.append(f'        {name} = self.parameter("{name}", {value!r})')
        if self.has_input:
            lines.append('        u = self.input("u")')
        lines.append("        self.equations(")
        for lhs, rhs in self.equations:
            lines.append(f"            ({lhs}) == ({rhs}),")
        lines.append("        )")
        return "\n".join(lines) + "\n"

    def model_source(self) -> str:
        if self.prescribed is None:
            return "bs.Model(Random())"
        return f'bs.Model(Random()).prescribe("{self.prescribed}", {self.signal})'

    def build_source(self) -> str:
        jit = "" if self.jit is None else f", jit={self.jit}"
        return (
            f"bs.build(model, {self.t_end!r}, output_step={self.output_step!r}, "
            f'init="{self.init}"{jit})'
        )

    def script(self) -> str:
        """A standalone reproducer."""
        return (
            "import backsim as bs\n"
            "from backsim import der, sin, cos, exp, log, sqrt, time\n"
            "from backsim.library.signals import Constant, Filter, Sine, Step\n\n\n"
            + self.component_source()
            + f"\n\nmodel = {self.model_source()}\n"
            + f"sim = {self.build_source()}\n"
            + "res = sim.run()\n"
            + "print(res.complete, res.message)\n"
        )


def _namespace() -> dict[str, object]:
    return {
        "bs": bs,
        "der": bs.der,
        "sin": bs.sin,
        "cos": bs.cos,
        "exp": bs.exp,
        "log": bs.log,
        "sqrt": bs.sqrt,
        "time": bs.time,
        "Constant": Constant,
        "Filter": Filter,
        "Sine": Sine,
        "Step": Step,
    }


def make_model(spec: ModelSpec) -> bs.Model:
    """Write the model exactly as the reproducer script does."""
    ns = _namespace()
    exec(spec.component_source(), ns)
    return eval(spec.model_source(), ns)


# -- strategies ------------------------------------------------------------------------
def _leaves(names, params, has_input, max_order):  # type: ignore[no-untyped-def]
    """Leaves that are expressions (never a bare number); derivatives when ``max_order``."""
    options = [st.sampled_from(names)]
    if max_order >= 1:
        options.append(st.sampled_from(names).map(lambda n: f"der({n})"))
    if max_order >= 2:
        options.append(st.sampled_from(names).map(lambda n: f"der({n}, 2)"))
    if params:
        options.append(st.sampled_from(params))
    if has_input:
        options.append(st.just("u"))
    options.append(st.just("time"))
    return st.one_of(*options)


def expressions(names, params, has_input, max_order):  # type: ignore[no-untyped-def]
    """Random expression source that is never a bare number (so that Python never
    computes with two plain floats itself: 1e300 ** 2 would raise OverflowError here)."""
    constant = st.sampled_from(CONSTANTS).map(repr)
    leaf = _leaves(names, params, has_input, max_order)

    def extend(inner):  # type: ignore[no-untyped-def]
        unary = st.tuples(st.sampled_from(UNARY), inner | constant).map(lambda t: f"{t[0]}({t[1]})")
        square = inner.map(lambda e: f"({e}) ** 2")
        binary = st.tuples(inner, st.sampled_from(BINARY), inner | constant, st.booleans()).map(
            lambda t: f"({t[0]}) {t[1]} ({t[2]})" if t[3] else f"({t[2]}) {t[1]} ({t[0]})"
        )
        return st.one_of(unary, binary, square)

    return st.recursive(leaf, extend, max_leaves=MAX_LEAVES)


def _tidy_equations(draw, names, expr, drive, prescribed):  # type: ignore[no-untyped-def]
    """One equation per variable, ``der(x_i) == f``, ``der(x_i, 2) == f`` or ``x_i == f``
    with ``f`` free of derivatives: mostly structurally sound (many of them run)."""
    forms = {}
    equations = []
    for name in names:
        form = draw(st.sampled_from(("der", "der", "alg", "der2")))
        forms[name] = form
        rhs = draw(expr)
        if form == "der":
            lhs = f"der({name})"
            if draw(st.booleans()):
                rhs = f"-{name} + ({rhs})"  # often a stable ODE
        elif form == "der2":
            lhs = f"der({name}, 2)"
            if draw(st.booleans()):
                rhs = f"-{name} - 2.0 * der({name}) + ({rhs})"  # a damped oscillator
        else:
            lhs = name
        equations.append((lhs, rhs))
    if drive in ("input", "output"):
        # The input acts on the prescribed variable's equation (backward) or any one.
        i = names.index(prescribed) if drive == "output" else draw(st.integers(0, len(names) - 1))
        lhs, rhs = equations[i]
        equations[i] = (lhs, f"{rhs} + u")
    elif drive == "free input":
        equations.append(("u", draw(expr)))
    return equations, forms


def _messy_equations(draw, names, expr, n_eqs):  # type: ignore[no-untyped-def]
    """Anything goes: derivatives anywhere, equations without a target, ``0 == f``."""
    equations = []
    for i in range(n_eqs):
        target = names[i % len(names)]
        form = draw(st.sampled_from(("der", "der", "alg", "der2", "free", "zero")))
        lhs = {
            "der": f"der({target})",
            "der2": f"der({target}, 2)",
            "alg": target,
            "zero": "0.0",
        }.get(form) or draw(expr)
        rhs = draw(expr)
        if form == "der" and draw(st.booleans()):
            rhs = f"-{target} + ({rhs})"
        equations.append((lhs, rhs))
    return equations


@st.composite
def model_specs(draw):  # type: ignore[no-untyped-def]
    tidy = draw(st.booleans())
    drive = draw(st.sampled_from(("none", "input", "input", "output", "free input")))
    # At most 4 equations: a free input needs one of its own.
    n_vars = draw(st.integers(1, 3 if drive == "free input" else 4))
    names = [f"x{i}" for i in range(n_vars)]
    n_params = draw(st.integers(0, 2))
    parameters = tuple((f"p{i}", draw(st.sampled_from(PARAMETER_VALUES))) for i in range(n_params))
    params = [p for p, _ in parameters]
    has_input = drive != "none"
    prescribed = {"input": "u", "output": draw(st.sampled_from(names))}.get(drive)
    signal = draw(st.sampled_from(SIGNALS))
    if tidy:
        expr = expressions(names, params, has_input, 0)
        equations, forms = _tidy_equations(draw, names, expr, drive, prescribed)
        # fixed=True on an algebraic variable over-determines it: only on states.
        fixed = [forms[n] != "alg" and n != prescribed and draw(st.booleans()) for n in names]
    else:
        expr = expressions(names, params, has_input, draw(st.sampled_from((1, 1, 2))))
        # Unknowns: the variables, plus an input no signal drives, less a driven variable.
        n_unknowns = n_vars + (drive == "free input")
        square = draw(st.sampled_from((True, True, False)))
        n_eqs = n_unknowns if square else draw(st.integers(1, 4))
        equations = _messy_equations(draw, names, expr, max(1, min(4, n_eqs)))
        fixed = [draw(st.booleans()) for _ in names]
    variables = tuple(
        (name, draw(st.sampled_from(STARTS)), is_fixed) for name, is_fixed in zip(names, fixed)
    )
    return ModelSpec(
        variables=variables,
        parameters=parameters,
        has_input=has_input,
        prescribed=prescribed,
        signal=signal,
        equations=tuple(equations),
        init=draw(st.sampled_from(("start", "steady"))),
        t_end=draw(st.sampled_from(T_ENDS)),
        output_step=draw(st.sampled_from(OUTPUT_STEPS)),
        jit=True if os.environ.get("BACKSIM_RAW_JIT") == "1" else None,
    )


# -- the check ------------------------------------------------------------------------
def is_backsim_error(err: BaseException) -> bool:
    return type(err).__module__.split(".")[0] == "backsim"


def raw_error_problem(err: BaseException) -> str:
    """Why ``err`` is not an acceptable error for the user ("" when it is)."""
    text = str(err)
    if not is_backsim_error(err):
        return f"{type(err).__module__}.{type(err).__qualname__} is not a backsim error"
    if not text.strip():
        return f"{type(err).__name__} has an empty message"
    found = [w for w in RAW_WORDS if w in text.lower()]
    if found:
        return f"{type(err).__name__}'s message mentions {', '.join(found)}"
    return ""


_DOING = {"model": "writing the model", "build": "building", "run": "running"}


def run_spec(spec: ModelSpec):  # type: ignore[no-untyped-def]
    """Write, build and run; returns (stage, result or exception)."""
    stage = "model"
    try:
        model = make_model(spec)
        stage = "build"
        sim = bs.build(
            model, spec.t_end, output_step=spec.output_step, init=spec.init, jit=spec.jit
        )
        stage = "run"
        return stage, sim.run()
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as err:
        return stage, err


def _event(text: str) -> None:
    if currently_in_test_context():  # statistics of the random search only
        event(text)


def _library_warnings(caught) -> list[str]:  # type: ignore[no-untyped-def]
    """Warnings of numpy, SciPy or CasADi (numerical noise the user sees): issued from
    inside them, of one of their classes, or numpy's floating-point warnings ("overflow
    encountered in exp"), which name the calling line."""
    libs = ("numpy", "scipy", "casadi")
    return [
        f"{w.category.__name__}: {w.message}"
        for w in caught
        if any(f"{os.sep}{lib}{os.sep}" in w.filename for lib in libs)
        or w.category.__module__.split(".")[0] in libs
        or (issubclass(w.category, RuntimeWarning) and " encountered in " in str(w.message))
    ]


def check_spec(spec: ModelSpec) -> None:
    # The user's default floating-point state: no np.errstate here.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # warnings are allowed; errors are what we check
        stage, outcome = run_spec(spec)
    for text in _library_warnings(caught):
        _event(f"warning from a numerical library: {text}")
    if isinstance(outcome, BaseException):
        _event(f"{stage} failed: {type(outcome).__name__}")
        problem = raw_error_problem(outcome)
        assert not problem, (
            f"{problem} (raised while {_DOING[stage]}):\n{type(outcome).__name__}: {outcome}\n\n"
            f"Reproducer:\n{spec.script()}"
        )
        return
    res = outcome
    _event("ran: complete" if res.complete else "ran: incomplete")
    if res.complete:
        bad = [name for name, values in res.series.items() if not np.all(np.isfinite(values))]
        assert not bad, (
            f"a complete result has non-finite values in {', '.join(bad)}\n\n"
            f"Reproducer:\n{spec.script()}"
        )
        assert np.all(np.isfinite(res.time))
    else:
        assert res.message.strip()


_examples = os.environ.get("BACKSIM_RAW_EXAMPLES")
_profile = os.environ.get("BACKSIM_HYPOTHESIS", "ci")
_max_examples = (
    int(_examples)
    if _examples
    else (settings.default.max_examples if _profile != "ci" else CI_EXAMPLES)
)


@settings(max_examples=_max_examples)
@given(model_specs())
def test_random_models_fail_only_with_backsim_errors(spec):
    check_spec(spec)


def _spec(equations, variables=(("x0", 0.0, False),), **kw):  # type: ignore[no-untyped-def]
    fields = {
        "parameters": (),
        "has_input": False,
        "prescribed": None,
        "signal": "Constant(0.0)",
        "init": "start",
        "t_end": 0.5,
        "output_step": 0.05,
    }
    fields.update(kw)
    return ModelSpec(variables=tuple(variables), equations=tuple(equations), **fields)


#: Models that once let a raw error through (found by the search above).
KNOWN_ESCAPES = {
    # A torn block that solves nothing explicitly: ca.substitute([], ...) in the
    # initialization code ("'substitute' not defined for DM").
    "scalar implicit equation": _spec([("x0", "cos(x0)")]),
    # The loop's Jacobian is structurally zero once u = 0 is folded in: CasADi's
    # rootfinder refuses to be built ("the jacobian is structurally rank-deficient").
    "structurally singular loop": _spec(
        [("(x0) ** 2 - (x0 - u) ** 2", "1.0 - time")],
        has_input=True,
        prescribed="u",
        init="steady",
    ),
    # Sampling the Jacobian overflows: a builtin FloatingPointError from the rank test.
    "overflowing Jacobian sample": _spec(
        [("x1", "time"), ("der(x2)", "1e300 * x1 ** 2")],
        variables=(("x1", 1e6, False), ("x2", 1e6, True)),
    ),
    # Compiled code: the sparse Jacobian of an initial block (7 of 9 entries) reshaped
    # to (3, 3) by FastFunction: numpy's "cannot reshape array of size 7".
    "sparse initial Jacobian, compiled": _spec(
        [
            ("der(x1) * u", "der(x0) ** 2"),
            ("der(x1)", "-x1 + der(x1) * u"),
            ("exp(u)", "der(x0) ** 2"),
        ],
        variables=(("x0", 0.0, True), ("x1", 1.0, True)),
        has_input=True,
        jit=True,
    ),
}


def _needs(name: str) -> list[pytest.MarkDecorator]:
    from backsim.simulate import jit

    if KNOWN_ESCAPES[name].jit and jit.compiler() is None:
        return [pytest.mark.skip(reason="no C compiler")]
    return []


@pytest.mark.parametrize("name", [pytest.param(n, marks=_needs(n)) for n in sorted(KNOWN_ESCAPES)])
def test_known_escapes_fail_only_with_backsim_errors(name):
    check_spec(KNOWN_ESCAPES[name])


def test_the_reproducer_script_writes_the_same_model():
    spec = ModelSpec(
        variables=(("x0", 0.0, True),),
        parameters=(("p0", 1.0),),
        has_input=True,
        prescribed="u",
        signal="Constant(1.5)",
        equations=(("der(x0)", "-x0 + (p0) * (u)"),),
        init="start",
        t_end=0.5,
        output_step=0.05,
    )
    ns = _namespace()
    exec(spec.script(), ns)
    assert ns["res"].complete
    assert math.isclose(ns["res"]["x0"][-1], 1.5 * (1 - math.exp(-0.5)), rel_tol=1e-5)


def test_a_library_failure_inside_a_pass_or_a_run_becomes_a_backsim_error(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """The last line of defence: whatever a library raises inside backsim reaches the
    user as a backsim error naming the stage, with no library traceback chained."""
    import importlib

    import numpy as np
    import scipy.linalg

    import backsim as bs
    from backsim.compiler.errors import BuildError

    class Pendulumish(bs.Component):
        def __init__(self) -> None:
            super().__init__("p")
            x = self.variable("x", start=0.5, fixed=True)
            y = self.variable("y", start=-0.8)
            lam = self.variable("lam")
            self.equations(
                bs.der(x, 2) == -lam * x, bs.der(y, 2) == -lam * y - 9.81, x**2 + y**2 == 1
            )

    def broken_qr(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise np.linalg.LinAlgError("SVD did not converge")

    with monkeypatch.context() as m:
        m.setattr(scipy.linalg, "qr", broken_qr)
        try:
            bs.build(bs.Model(Pendulumish()), 1.0, init="start")
        except BuildError as err:
            assert "dummy_derivatives pass failed in a numerical library" in str(err)
            assert err.__cause__ is None and err.__suppress_context__
        else:
            raise AssertionError("expected a BuildError")
    sim = bs.build(bs.Model(Pendulumish()), 1.0, init="start")
    run_module = importlib.import_module("backsim.simulate.run")

    def broken_health(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(run_module, "health", broken_health)
    try:
        sim.run()
    except bs.SimulationError as err:
        assert "the run failed in a numerical library" in str(err)
        assert err.partial is not None
    else:
        raise AssertionError("expected a SimulationError")
