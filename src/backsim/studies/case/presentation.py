"""The sections of a case file about what a run shows: ``[report]`` (energies,
losses, the baseline variant, display units, the variables whose extremes are reported)
and ``[figures]`` (the variables of each figure, the friction curve).

Energies are cumulated energy variables of the model, in J (or a unit of energy).
"""

from __future__ import annotations

from types import MappingProxyType

from backsim.studies.case.keys import did_you_mean, key_path, type_words
from backsim.studies.case.reader import Reader
from backsim.studies.case.schema import (
    DutyCycleSignal,
    FigureSpec,
    FrictionSweep,
    ModelInfo,
    ReportSpec,
    Variant,
)
from backsim.units import same_dimension

__all__ = ["MAX_FIGURE_POINTS", "read_figures", "read_report"]

#: Most points of a swept figure such as the friction curve (each is a simulation point).
MAX_FIGURE_POINTS = 100_000


def _energy_variable(r: Reader, value: object, key: str, model: ModelInfo) -> str:
    """The name of a variable of ``model`` that is an energy."""
    name = r.variable(value, key, model)
    unit = model.variables[name].unit
    if not same_dimension(unit, "J"):
        raise r.error(
            key, f"{name} is in {unit}, not an energy", "a cumulated energy variable (in J)"
        )
    return name


def read_report(
    r: Reader,
    data: object,
    model: ModelInfo,
    variants: tuple[Variant, ...],
    free: tuple[str, ...],
) -> ReportSpec:
    """``[report]``: the energy variables, the baseline (default: the first variant),
    display units and peaks (default: the states and the free inputs)."""
    allowed = ("energy_in", "energy_mech", "losses", "baseline", "display_units", "peaks")
    t = r.table(data, "report", allowed, ("energy_in",))
    energy_in = _energy_variable(r, t["energy_in"], "report.energy_in", model)
    mech = (
        _energy_variable(r, t["energy_mech"], "report.energy_mech", model)
        if "energy_mech" in t
        else None
    )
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
        energy_in, mech, MappingProxyType(losses), baseline, MappingProxyType(display), peaks
    )


def read_figures(
    r: Reader,
    data: object,
    model: ModelInfo,
    duty: tuple[DutyCycleSignal, ...],
    report: ReportSpec,
) -> FigureSpec:
    """``[figures]`` (None: the defaults): the duty-cycle, valve, pressure and energy
    variables shown and the friction curve."""
    default_energies: list[tuple[str, ...]] = [(report.energy_in,)]
    if report.energy_mech is not None:
        default_energies.append((report.energy_mech,))
    if data is None:
        return FigureSpec(
            duty_cycle=tuple(s.variable for s in duty), energies=tuple(default_energies)
        )
    allowed = ("duty_cycle", "valve", "pressures", "energies", "friction")
    t = r.table(data, "figures", allowed)
    duty_vars = (
        r.variables(t["duty_cycle"], "figures.duty_cycle", model)
        if "duty_cycle" in t
        else tuple(s.variable for s in duty)
    )
    valve = r.variable(t["valve"], "figures.valve", model) if "valve" in t else None
    pressures = r.variables(t["pressures"], "figures.pressures", model) if "pressures" in t else ()
    energies = tuple(default_energies)
    if "energies" in t:
        if not isinstance(t["energies"], list):
            raise r.error(
                "figures.energies", f"got {type_words(t['energies'])}", 'an array such as ["E_in"]'
            )
        curves = []
        for i, item in enumerate(t["energies"]):
            k = f"figures.energies[{i}]"
            text = r.text(item, k, 'a variable or a sum such as "E_mech + E_friction"')
            curves.append(tuple(_energy_variable(r, p.strip(), k, model) for p in text.split("+")))
        energies = tuple(curves)
    friction = _friction(r, t["friction"], model) if "friction" in t else None
    return FigureSpec(duty_vars, valve, pressures, energies, friction)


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
