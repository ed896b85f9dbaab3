"""Simulation of compiled models (forward and backward alike)."""

from __future__ import annotations

import time
from collections.abc import Mapping

from backsim.compiler import Compilation, compile_model
from backsim.compiler.errors import BuildError, internal_error_text, raised_outside
from backsim.model.model import Model
from backsim.simulate.errors import (
    InitializationError,
    NotInvertibleError,
    ParameterDomainError,
    SimulationError,
)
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
    "JitNote",
    "SimulationError",
    "InitializationError",
    "NotInvertibleError",
    "ParameterDomainError",
]


def build(
    model: Model,
    t_end: float,
    *,
    t_start: float = 0.0,
    init: str = "steady",
    output_step: float | None = None,
    n_points: int = 501,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_step: float | None = None,
    jit: bool | None = None,
    check_stability: bool = True,
    max_wall_s: float | None = None,
    max_num_steps: int = 5_000,
    max_work: int = 2_000_000,
    watch: tuple[str, ...] = (),
    limits: Mapping[str, tuple[Limit, Limit]] | None = None,
) -> Simulator:
    """Compile ``model`` and prepare its integrator; returns a reusable simulator.

    ``init``: ``"steady"`` (all state derivatives zero, except for variables declared
    ``fixed=True``, which start at their start value) or ``"start"`` (every state at its
    start value). ``jit``: compiled code (None: when a C compiler is there; cached on
    disk, so only the first build of a model pays for gcc). ``check_stability`` refuses
    an inverse whose internal dynamics are unstable (non-minimum phase). ``limits``:
    ``{variable: (lower, upper)}`` (numbers in SI, parameter names or None) watched
    beside the model's own min/max; ``watch``: more variables whose extremes are
    located. See :class:`SimulationOptions` for the rest.
    """
    tic = time.perf_counter()
    comp: Compilation = compile_model(model, init=init, t0=t_start)
    options = SimulationOptions(
        t_end=t_end,
        t_start=t_start,
        output_step=output_step,
        n_points=n_points,
        rtol=rtol,
        atol=atol,
        max_step=max_step,
        jit=jit,
        check_stability=check_stability,
        max_wall_s=max_wall_s,
        max_num_steps=max_num_steps,
        max_work=max_work,
        watch=tuple(watch),
        limits=tuple((name, lo, hi) for name, (lo, hi) in (limits or {}).items()),
    )
    compiled_s = time.perf_counter() - tic
    try:
        return Simulator(comp, options, compiled_s)
    except Exception as err:
        if raised_outside(err):  # never a raw numpy/CasADi traceback
            raise BuildError(internal_error_text(err, "preparing the integrator")) from None
        raise


def simulate(
    model: Model, t_end: float, parameters: Mapping[str, float] | None = None, **options
) -> Result:
    """Build and run once (see :func:`build` for the options)."""
    return build(model, t_end, **options).run(parameters)
