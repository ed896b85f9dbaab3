"""Building a simulator from a model, and simulating it once.

:func:`build` compiles a model and prepares its integrator, converting every time and
limit given with a unit to the model's units (s, the variable's unit); :func:`simulate`
builds and runs once.
"""

from __future__ import annotations

import inspect
import numbers
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from backsim.compiler import Compilation, compile_model
from backsim.compiler.errors import BuildError, internal_error_text, raised_outside
from backsim.errors import did_you_mean
from backsim.model.energy import declared_flows
from backsim.model.model import Model
from backsim.simulate.errors import UnknownOptionError
from backsim.simulate.inputs import Amount, in_unit, seconds
from backsim.simulate.options import Limit, SimulationOptions
from backsim.simulate.result import Result
from backsim.simulate.simulator import Simulator

__all__ = ["build", "simulate"]


def build(
    model: Model,
    t_end: Amount,
    *,
    t_start: Amount = 0.0,
    init: str = "steady",
    output_step: Amount | None = None,
    n_points: int = 501,
    output_times: Iterable[Amount] = (),
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_step: Amount | None = None,
    jit: bool | None = None,
    check_stability: bool = True,
    max_wall_s: Amount | None = None,
    max_num_steps: int = 5_000,
    max_work: int = 2_000_000,
    watch: str | Iterable[str] = (),
    limits: Mapping[str, tuple[Limit | Amount, Limit | Amount]] | None = None,
    check_units: bool = True,
    **unknown: object,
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
    extremes are located (a name, or several). ``output_times``: times (s or
    quantities) that are always output points, whatever ``output_step``: give the
    phase bounds, and ``result.summary(phases)`` reads the energies there exactly.
    ``check_units``: read every unit and check each equation for dimensional consistency
    (False: skipped, for a legacy model; :mod:`backsim.compiler.dimensions`).
    See :class:`SimulationOptions` for the rest.

    The defaults differ from a case file's ``[simulation]`` (``rtol`` 1e-6, ``atol``
    1e-8, an output step of 1/1000 of the interval; ``init`` is ``"steady"`` in both)
    for one reason: the Python API is where a model is checked against closed forms
    and hand-derived numbers, so it integrates 100 times tighter and records a coarser
    grid (501 points; limits and extremes are located between output points whatever
    the grid), while a case file states the tolerances its study is run at.

    Raises :class:`~backsim.simulate.inputs.QuantityError` for a time or limit of the
    wrong dimension, ``BuildError`` for an option of the wrong type or value, or
    (``ModelError``) when the model cannot be compiled, and
    :class:`~backsim.simulate.errors.UnknownOptionError` (a ``TypeError``) for a
    keyword that is not an option.
    """
    if unknown:
        raise unknown_option(unknown, build)
    tic = time.perf_counter()
    t_start_s = seconds(t_start, "t_start")
    if limits is not None and not isinstance(limits, Mapping):
        raise BuildError(f"limits must be a mapping {{variable: (lower, upper)}}, got {limits!r}")
    comp: Compilation = compile_model(model, init=init, t0=t_start_s, check_units=check_units)
    units = comp.info().get("units", {})
    options = SimulationOptions(
        t_end=seconds(t_end, "t_end"),
        t_start=t_start_s,
        output_step=_optional_seconds(output_step, "output_step"),
        n_points=n_points,
        output_times=tuple(
            seconds(t, "output_times") for t in _names_or_values(output_times, "output_times")
        ),
        rtol=rtol,
        atol=atol,
        max_step=_optional_seconds(max_step, "max_step"),
        jit=jit,
        check_stability=check_stability,
        max_wall_s=_optional_seconds(max_wall_s, "max_wall_s"),
        max_num_steps=max_num_steps,
        max_work=max_work,
        watch=tuple(_names_or_values(watch, "watch")),
        limits=tuple(
            (name, _limit(lo, name, "lower", units), _limit(hi, name, "upper", units))
            for name, (lo, hi) in ((n, _pair(n, b)) for n, b in (limits or {}).items())
        ),
    )
    compiled_s = time.perf_counter() - tic
    try:
        return Simulator(
            comp,
            options,
            compiled_s,
            model_name=model.system.name,
            energy_flows=declared_flows(model),
        )
    except Exception as err:
        if raised_outside(err):  # never a raw numpy/CasADi traceback
            raise BuildError(internal_error_text(err, "preparing the integrator")) from None
        raise


def simulate(
    model: Model,
    t_end: Amount,
    parameters: Mapping[str, Amount] | None = None,
    **options: object,
) -> Result:
    """Build and run once: ``simulate(model, "2 s", {"m": "3 kg"}, output_step="1 ms")``
    (see :func:`build` for the options, :meth:`Simulator.run` for the parameters)."""
    return build(model, t_end, **options).run(parameters)  # type: ignore[arg-type]


def unknown_option(given: Mapping[str, object], function: Callable[..., object]) -> TypeError:
    """The error for keywords of ``given`` that ``function`` does not take, naming the
    closest of its options."""
    known = [
        p.name
        for p in inspect.signature(function).parameters.values()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    ]
    name = next(iter(given))
    hint = did_you_mean(name, known) or f"; the options are {', '.join(known)}"
    return UnknownOptionError(f"{function.__name__}() has no option {name!r}{hint}")


def _names_or_values(value: object, what: str) -> list[Any]:
    """``value`` as a list: one string or number is one item (``watch="p_A"``)."""
    if isinstance(value, (str, numbers.Real)) or not isinstance(value, Iterable):
        return [value]
    return list(value)


def _pair(variable: str, bounds: object) -> tuple[Any, Any]:
    """A ``(lower, upper)`` pair of ``build(limits=...)``; raises BuildError otherwise."""
    if isinstance(bounds, (str, bytes)) or not isinstance(bounds, Sequence) or len(bounds) != 2:
        raise BuildError(
            f"limits: {variable} must be given a (lower, upper) pair (None for no limit "
            f'on a side), such as (None, "180 bar"); got {bounds!r}'
        )
    return bounds[0], bounds[1]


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
