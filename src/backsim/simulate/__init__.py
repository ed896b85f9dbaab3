"""Simulation of compiled models (forward and backward alike).

:func:`build` compiles a model once and returns a :class:`Simulator`;
:meth:`Simulator.run` runs it with a parameter set and returns a :class:`Result`;
:func:`simulate` does both. Every number may be given with its unit (``"2 s"``,
``"300 g"``, a pint quantity), converted to the model's unit (:mod:`.inputs`). A result
knows its limit violations (:mod:`.limits`), its energy balance (:mod:`.energy`) and
plots itself (:mod:`.plotting`).
"""

from __future__ import annotations

import time
from collections.abc import Mapping

from backsim.compiler import Compilation, compile_model
from backsim.compiler.errors import BuildError, internal_error_text, raised_outside
from backsim.model.model import Model
from backsim.simulate.energy import (
    EnergyBalance,
    EnergyFlowError,
    EnergySummary,
    declared_flows,
)
from backsim.simulate.errors import (
    InitializationError,
    NotInvertibleError,
    ParameterDomainError,
    SimulationError,
)
from backsim.simulate.inputs import Amount, QuantityError, UnknownNameError, in_unit, seconds
from backsim.simulate.limits import Bound, Violation
from backsim.simulate.options import Limit, SimulationOptions
from backsim.simulate.result import Extreme, Result
from backsim.simulate.simulator import JitNote, Simulator

__all__ = [
    "build",
    "simulate",
    "Simulator",
    "SimulationOptions",
    "Result",
    "Extreme",
    "Bound",
    "Violation",
    "EnergyBalance",
    "EnergySummary",
    "JitNote",
    "SimulationError",
    "InitializationError",
    "NotInvertibleError",
    "ParameterDomainError",
    "QuantityError",
    "UnknownNameError",
    "EnergyFlowError",
]


def build(
    model: Model,
    t_end: Amount,
    *,
    t_start: Amount = 0.0,
    init: str = "steady",
    output_step: Amount | None = None,
    n_points: int = 501,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_step: Amount | None = None,
    jit: bool | None = None,
    check_stability: bool = True,
    max_wall_s: Amount | None = None,
    max_num_steps: int = 5_000,
    max_work: int = 2_000_000,
    watch: tuple[str, ...] = (),
    limits: Mapping[str, tuple[Limit | Amount, Limit | Amount]] | None = None,
) -> Simulator:
    """Compile ``model`` and prepare its integrator; returns a reusable simulator.

    Times (``t_end``, ``t_start``, ``output_step``, ``max_step``, ``max_wall_s``) are in
    s, or quantities such as ``"2 s"`` and ``"10 ms"``.

    ``init``: ``"steady"`` (all state derivatives zero, except for variables declared
    ``fixed=True``, which start at their start value) or ``"start"`` (every state at its
    start value). ``jit``: compiled code (None: when a C compiler is there; cached on
    disk, so only the first build of a model pays for gcc). ``check_stability`` refuses
    an inverse whose internal dynamics are unstable (non-minimum phase). ``limits``:
    ``{variable: (lower, upper)}`` (numbers in the variable's unit, quantities such as
    ``"180 bar"``, parameter names or None) watched beside the model's own min/max;
    their violations are in ``result.violations``. ``watch``: more variables whose
    extremes are located. See :class:`SimulationOptions` for the rest.

    The defaults differ from a case file's ``[simulation]`` (``rtol`` 1e-6, ``atol``
    1e-8, an output step of 1/1000 of the interval; ``init`` is ``"steady"`` in both)
    for one reason: the Python API is where a model is checked against closed forms
    and hand-derived numbers, so it integrates 100 times tighter and records a coarser
    grid (501 points; limits and extremes are located between output points whatever
    the grid), while a case file states the tolerances its study is run at.

    Raises :class:`~backsim.simulate.inputs.QuantityError` for a time or limit of the
    wrong dimension, ``BuildError`` (``ModelError``) when the model cannot be compiled.
    """
    tic = time.perf_counter()
    t_start_s = seconds(t_start, "t_start")
    comp: Compilation = compile_model(model, init=init, t0=t_start_s)
    units = comp.info().get("units", {})
    options = SimulationOptions(
        t_end=seconds(t_end, "t_end"),
        t_start=t_start_s,
        output_step=_optional_seconds(output_step, "output_step"),
        n_points=n_points,
        rtol=rtol,
        atol=atol,
        max_step=_optional_seconds(max_step, "max_step"),
        jit=jit,
        check_stability=check_stability,
        max_wall_s=_optional_seconds(max_wall_s, "max_wall_s"),
        max_num_steps=max_num_steps,
        max_work=max_work,
        watch=tuple(watch),
        limits=tuple(
            (name, _limit(lo, name, "lower", units), _limit(hi, name, "upper", units))
            for name, (lo, hi) in (limits or {}).items()
        ),
    )
    compiled_s = time.perf_counter() - tic
    try:
        sim = Simulator(comp, options, compiled_s)
    except Exception as err:
        if raised_outside(err):  # never a raw numpy/CasADi traceback
            raise BuildError(internal_error_text(err, "preparing the integrator")) from None
        raise
    sim.model_name = model.system.name
    sim.energy_flows = declared_flows(model)
    return sim


def simulate(
    model: Model,
    t_end: Amount,
    parameters: Mapping[str, Amount] | None = None,
    **options: object,
) -> Result:
    """Build and run once: ``simulate(model, "2 s", {"m": "3 kg"}, output_step="1 ms")``
    (see :func:`build` for the options, :meth:`Simulator.run` for the parameters)."""
    return build(model, t_end, **options).run(parameters)  # type: ignore[arg-type]


def _optional_seconds(value: Amount | None, what: str) -> float | None:
    return None if value is None else seconds(value, what)


def _limit(raw: Limit | Amount, variable: str, side: str, units: Mapping[str, str]) -> Limit:
    """A limit of ``build(limits=...)``: None, a parameter name, or a number or quantity
    converted to the variable's unit. (An unknown variable is left to the simulator,
    which names it.)"""
    if raw is None or variable not in units:
        return raw  # type: ignore[return-value]
    if isinstance(raw, str) and raw.strip()[:1] not in tuple("+-.0123456789"):
        return raw  # a parameter's name
    return in_unit(raw, units[variable], f"limits: the {side} limit of {variable}")
