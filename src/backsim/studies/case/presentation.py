"""The sections of a case file about what a run shows: ``[report]`` (energies,
losses, the energy regenerated, the power drawn, the baseline variant, display units,
the variables whose extremes are reported) and ``[figures]`` (the variables of each
figure, the friction curve).

Energies are cumulated energy variables of the model, in J (or a unit of energy); the
power drawn is a variable in W (or a unit of power). Where ``[figures]`` leaves a key
out, its default comes from the model: the freed inputs, the variables with limits and
the energy meters (the report's and those the model declares, see
:class:`~backsim.model.energy.EnergyFlows`).
"""

from __future__ import annotations

from types import MappingProxyType

from backsim.model.energy import declared_flows
from backsim.model.model import Model
from backsim.studies.case.keys import did_you_mean, key_path, type_words
from backsim.studies.case.reader import Reader
from backsim.studies.case.schema import (
    DutyCycleSignal,
    FigureSpec,
    FrictionSweep,
    Limit,
    ModelInfo,
    ReportSpec,
    Variant,
)
from backsim.units import same_dimension

__all__ = ["MAX_FIGURE_POINTS", "energy_meters", "limited_variables", "read_figures", "read_report"]

#: Most points of a swept figure such as the friction curve (each is a simulation point).
MAX_FIGURE_POINTS = 100_000


def _energy_variable(r: Reader, value: object, key: str, model: ModelInfo) -> str:
    """The name of a variable of ``model`` that is an energy."""
    return _variable_in(r, value, key, model, "J", "an energy", "a cumulated energy variable")


def _variable_in(
    r: Reader, value: object, key: str, model: ModelInfo, unit: str, what: str, expected: str
) -> str:
    """The name of a variable of ``model`` of the dimension of ``unit`` (``what`` it
    is, for the message; ``expected``: what would be right)."""
    name = r.variable(value, key, model)
    declared = model.variables[name].unit
    if not same_dimension(declared, unit):
        raise r.error(key, f"{name} is in {declared}, not {what}", f"{expected} (in {unit})")
    return name


def read_report(
    r: Reader,
    data: object,
    model: ModelInfo,
    variants: tuple[Variant, ...],
    free: tuple[str, ...],
) -> ReportSpec:
    """``[report]``: the energy variables, the power drawn (default: the derivative of
    ``energy_in`` where it is a state), the baseline (default: the first variant),
    display units and peaks (default: the states and the free inputs)."""
    allowed = (
        "energy_in",
        "energy_mech",
        "losses",
        "regenerated",
        "power_in",
        "baseline",
        "display_units",
        "peaks",
    )
    t = r.table(data, "report", allowed, ("energy_in",))
    energy_in = _energy_variable(r, t["energy_in"], "report.energy_in", model)
    mech = (
        _energy_variable(r, t["energy_mech"], "report.energy_mech", model)
        if "energy_mech" in t
        else None
    )
    regenerated = (
        _energy_variable(r, t["regenerated"], "report.regenerated", model)
        if "regenerated" in t
        else None
    )
    power_in: str | None = None
    if "power_in" in t:
        power_in = _variable_in(
            r, t["power_in"], "report.power_in", model, "W", "a power", "the power drawn"
        )
    elif (state := model.state_behind(energy_in)) is not None:
        power_in = f"der({state})"  # the integrand of the energy drawn, exactly
    losses = {}
    for kind, var in r.table(t.get("losses", {}), "report.losses", None).items():
        losses[kind] = _energy_variable(r, var, key_path("report.losses", kind), model)
    names = [v.name for v in variants]
    baseline = names[0]
    if "baseline" in t:
        baseline = r.text(t["baseline"], "report.baseline")
        if baseline not in names:
            raise r.error(
                "report.baseline",
                f"there is no variant {baseline!r}{did_you_mean(baseline, names)}",
                f"one of {', '.join(names)}",
            )
    display = {}
    for var, unit in r.table(t.get("display_units", {}), "report.display_units", None).items():
        key = key_path("report.display_units", var)
        r.known_variable(var, key, model)
        display[var] = r.unit(unit, key, model.variables[var].unit)
    if "peaks" in t:
        peaks = r.variables(t["peaks"], "report.peaks", model)
    else:
        peaks = tuple(dict.fromkeys([*model.states, *free]))
    return ReportSpec(
        energy_in,
        mech,
        MappingProxyType(losses),
        baseline,
        MappingProxyType(display),
        peaks,
        regenerated,
        power_in,
    )


def read_figures(
    r: Reader,
    data: object,
    model: ModelInfo,
    duty: tuple[DutyCycleSignal, ...],
    report: ReportSpec,
    free: tuple[str, ...] = (),
    limits: tuple[Limit, ...] = (),
) -> FigureSpec:
    """``[figures]`` (None: the defaults): the duty-cycle, valve, pressure, input,
    limited and energy variables shown and the friction curve. A key left out takes
    its default from the model (see :class:`FigureSpec`): the prescribed variables, the
    freed inputs ``free``, the variables with ``limits`` or a declared min/max (but the
    freed inputs, whose panels show their bounds), the energies of ``report`` and those
    the model declares."""
    t = {} if data is None else r.table(data, "figures", _FIGURE_KEYS)
    duty_vars = (
        r.variables(t["duty_cycle"], "figures.duty_cycle", model)
        if "duty_cycle" in t
        else tuple(s.variable for s in duty)
    )
    valve = r.variable(t["valve"], "figures.valve", model) if "valve" in t else None
    pressures = r.variables(t["pressures"], "figures.pressures", model) if "pressures" in t else ()
    hydraulic = valve is not None or bool(pressures)  # those panels replace the defaults
    if "inputs" in t:
        inputs = r.variables(t["inputs"], "figures.inputs", model)
    else:
        inputs = () if hydraulic else free
    if "limited" in t:
        limited = r.variables(t["limited"], "figures.limited", model)
    else:
        shown_inputs = {model.same(n)[0] for n in inputs}  # their panels show the bounds
        limited = (
            ()
            if hydraulic
            else tuple(
                n for n in limited_variables(model, limits) if model.same(n)[0] not in shown_inputs
            )
        )
    energies = (
        _energy_curves(r, t["energies"], model)
        if "energies" in t
        else tuple((name,) for name in energy_meters(model, report))
    )
    friction = _friction(r, t["friction"], model) if "friction" in t else None
    return FigureSpec(duty_vars, valve, pressures, energies, friction, inputs, limited)


_FIGURE_KEYS = ("duty_cycle", "valve", "pressures", "inputs", "limited", "energies", "friction")


def limited_variables(model: ModelInfo, limits: tuple[Limit, ...]) -> tuple[str, ...]:
    """The variables with bounds: those of the case's ``limits``, then those the model
    declares a min or max on, each quantity once (of the names an alias or a connection
    makes equal, such as ``i_abs`` and ``bridge.i_abs``: a case's, else the one nearest
    the top of the model)."""
    names: dict[str, list[str]] = {}  # the kept variable -> every name of it
    for name in model.variables:
        names.setdefault(model.same(name)[0], []).append(name)

    def top(name: str) -> str:  # of the names of one quantity, the nearest the top
        return min(names[model.same(name)[0]], key=lambda n: (n.count("."), n))

    declared = (
        top(name) for name, v in model.variables.items() if v.min is not None or v.max is not None
    )
    shown: dict[str, str] = {}  # the kept variable -> the name shown for it
    for name in [*(lim.variable for lim in limits), *declared]:
        shown.setdefault(model.same(name)[0], name)
    return tuple(shown.values())


def energy_meters(model: ModelInfo, report: ReportSpec) -> tuple[str, ...]:
    """The cumulated energies of the report (drawn, delivered, each loss, regenerated),
    then those the model declares (:func:`~backsim.model.energy.declared_flows`) that the
    report leaves out, each once."""
    flows = declared_flows(Model(model.factory()))
    own = (
        n
        for n in (flows.names() if flows is not None else ())
        if n in model.variables and same_dimension(model.variables[n].unit, "J")
    )
    named = [report.energy_in, report.energy_mech, *report.losses.values(), report.regenerated]
    return tuple(dict.fromkeys([*(n for n in named if n is not None), *own]))


def _energy_curves(r: Reader, value: object, model: ModelInfo) -> tuple[tuple[str, ...], ...]:
    """``figures.energies``: curves, each a variable or a sum of variables."""
    if not isinstance(value, list):
        raise r.error("figures.energies", f"got {type_words(value)}", 'an array such as ["E_in"]')
    curves = []
    for i, item in enumerate(value):
        k = f"figures.energies[{i}]"
        text = r.text(item, k, 'a variable or a sum such as "E_mech + E_friction"')
        curves.append(tuple(_energy_variable(r, p.strip(), k, model) for p in text.split("+")))
    return tuple(curves)


def _friction(r: Reader, data: object, model: ModelInfo) -> FrictionSweep:
    """``[figures.friction]``: force over velocity, swept in ``[-v_max, v_max]``."""
    key = "figures.friction"
    f = r.table(
        data,
        key,
        ("force", "velocity", "v_max", "duration", "points"),
        ("force", "velocity", "v_max"),
    )
    velocity = r.variable(f["velocity"], key_path(key, "velocity"), model)
    return FrictionSweep(
        force=r.variable(f["force"], key_path(key, "force"), model),
        velocity=velocity,
        v_max=r.quantity(
            f["v_max"], key_path(key, "v_max"), model.variables[velocity].unit, positive=True
        ),
        duration=r.time(f.get("duration", 1.0), key_path(key, "duration"), positive=True),
        points=r.integer(f.get("points", 801), key_path(key, "points"), 11, MAX_FIGURE_POINTS),
    )
