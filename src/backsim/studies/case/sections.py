"""The sections of a case file about the model and the study's frame: ``[model]``,
``[simulation]``, ``[parameters]``, ``[variants.*]``, ``[phases]``, ``[limits]`` and the
``[study.*]`` tables.

Each ``read_*`` function takes the :class:`Reader` of the file and the section's TOML
value and returns the checked records of :mod:`backsim.studies.case.schema`, or raises
a CaseError naming the key at fault.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

from backsim.io import name_problem
from backsim.simulate.grid import MAX_OUTPUT_POINTS
from backsim.studies.case.keys import did_you_mean, key_path
from backsim.studies.case.reader import Reader, parameter_value
from backsim.studies.case.registry import MODELS, ModelLookupError, describe_model
from backsim.studies.case.schema import (
    Limit,
    ModelInfo,
    ModelVariable,
    Phase,
    SimulationSpec,
    Variant,
)
from backsim.units import same_dimension

__all__ = [
    "read_limits",
    "read_model",
    "read_parameters",
    "read_phases",
    "read_simulation",
    "read_studies",
    "read_variants",
]


def read_model(r: Reader, data: object) -> tuple[ModelInfo, tuple[str, ...]]:
    """``[model]``: the model described (a registered name, or a class of
    ``model.file``) and the inputs ``model.free`` leaves to the inverse model."""
    t = r.table(data, "model", ("name", "file", "free"), ("name",))
    expected = (
        f"a registered model ({', '.join(MODELS)}), or the name of a Component class in "
        "the Python file given by model.file"
    )
    name = r.text(t["name"], "model.name", expected)
    file: Path | None = None
    if "file" in t:
        file = _model_file(r, t["file"])
        expected = f"a Component class defined in {file}"
    elif ":" in name:
        raise r.error(
            "model.name",
            f"{name!r}: a case file does not import modules",
            'a registered model, or model.file = "my_model.py" (a file next to the '
            "case file) with model.name = the class in it (see docs/security.md)",
        )
    try:
        info = describe_model(name, file)
    except ModelLookupError as exc:
        raise r.error(exc.key, str(exc), expected) from None
    free: tuple[str, ...] = ()
    if "free" in t:
        free = r.variables(t["free"], "model.free", info)
    return info, free


def _model_file(r: Reader, value: object) -> Path:
    """``model.file``: a ``.py`` file given relative to the case file, inside its folder."""
    expected = 'a Python file relative to the case file, such as "drive.py" or "models/drive.py"'
    text = r.text(value, "model.file", expected)
    rel = Path(text)
    if rel.is_absolute() or ".." in rel.parts:
        raise r.error(
            "model.file", f"{text!r} is not a path inside the case file's folder", expected
        )
    base = r.path.resolve().parent
    path = (base / rel).resolve()
    if path != base and base not in path.parents:
        raise r.error("model.file", f"{text!r} leads outside the case file's folder", expected)
    if path.is_dir():
        raise r.error("model.file", f"{text!r} is a folder", expected)
    if path.exists() and not path.is_file():
        raise r.error("model.file", f"{text!r} is not a regular file", expected)
    if not path.is_file():
        raise r.error("model.file", f"no such file: {path}", expected)
    return path


def read_simulation(r: Reader, data: object) -> SimulationSpec:
    """``[simulation]``: the interval [s], the output step [s] (default: 1000 steps),
    the tolerances and the initialization."""
    allowed = ("t_start", "t_end", "output_step", "rtol", "atol", "init")
    t = r.table(data, "simulation", allowed, ("t_end",))
    t_start = r.time(t.get("t_start", 0.0), "simulation.t_start")
    t_end = r.time(t["t_end"], "simulation.t_end")
    if not t_end > t_start:
        raise r.error(
            "simulation.t_end",
            f"{t_end:g} s is not after t_start = {t_start:g} s",
            "t_end > t_start",
        )
    default_step = (t_end - t_start) / 1000.0
    step = r.time(t.get("output_step", default_step), "simulation.output_step", positive=True)
    if step > t_end - t_start:
        raise r.error(
            "simulation.output_step",
            f"{step:g} s is longer than the interval ({t_end - t_start:g} s)",
            "a step shorter than the simulated interval",
        )
    points = (t_end - t_start) / step + 1.0
    if points > MAX_OUTPUT_POINTS:
        # Checked before anything is built or allocated: the grid's arrays alone would
        # take 8 bytes per point and variable.
        raise r.error(
            "simulation.output_step",
            f"{step:g} s gives {points:.3g} output points (over {MAX_OUTPUT_POINTS:,})",
            f"a step of at least {(t_end - t_start) / (MAX_OUTPUT_POINTS - 1):.3g} s; limits "
            "and extremes are found between output points, whatever the step",
        )
    rtol = r.number(t.get("rtol", 1e-6), "simulation.rtol", positive=True)
    atol = r.number(t.get("atol", 1e-8), "simulation.atol", positive=True)
    if rtol >= 1.0:
        raise r.error("simulation.rtol", f"got {rtol:g}", "a relative tolerance below 1")
    init = t.get("init", "steady")
    if init not in ("steady", "start"):
        raise r.error(
            "simulation.init",
            f"got {init!r}",
            '"steady" (all derivatives zero) or "start" (states at their start values)',
        )
    return SimulationSpec(t_end, t_start, step, rtol, atol, init)


def read_parameters(r: Reader, data: object, model: ModelInfo) -> dict[str, float]:
    """``[parameters]``: the values common to all variants, in the model's units."""
    t = r.table(data, "parameters", None)
    values = {}
    for name, value in t.items():
        key = key_path("parameters", name)
        if name not in model.parameters:
            raise r.error(
                key,
                f"the model {model.name!r} has no parameter {name!r}"
                f"{did_you_mean(name, model.parameters)}",
                "a parameter of the model",
            )
        values[name] = parameter_value(r, value, key, model.parameters[name])
    return values


_VARIANT_META = ("label", "description")


def read_variants(
    r: Reader, data: object, base: dict[str, float], model: ModelInfo
) -> tuple[Variant, ...]:
    """``[variants.*]``: each variant's full parameter set (``base`` with its
    overrides), every model parameter given and inside its domain (None: one variant
    ``default`` of ``base``)."""
    if data is None:
        data = {"default": {}}
    t = r.table(data, "variants", None, what="a table of variants")
    if not t:
        raise r.error("variants", "no variant is defined", "at least one [variants.NAME] table")
    variants = [_variant(r, name, body, base, model) for name, body in t.items()]
    for pname, par in model.parameters.items():
        missing = [v.name for v in variants if pname not in v.parameters]
        if missing:
            raise r.error(
                key_path("parameters", pname),
                f"the model parameter {pname} [{par.unit}] has no value"
                + (f" (variant {', '.join(missing)})" if len(missing) < len(variants) else ""),
                "a value in [parameters] or in every variant",
            )
    _check_domains(r, variants, model)
    return tuple(variants)


def _variant(
    r: Reader, name: str, body: object, base: dict[str, float], model: ModelInfo
) -> Variant:
    """The table ``[variants.NAME]``: a label, a description and parameter values."""
    key = key_path("variants", name)
    problem = name_problem(name)
    if problem is not None:
        # The name becomes the folder of the variant's files under --out.
        raise r.error(
            key,
            f"the variant name {name!r} cannot name an output folder: {problem}",
            "a name of letters, digits, '_', '-' and inner dots (at most 64), "
            "such as table1 or design-2.5",
        )
    b = r.table(body, key, None, what="a table of parameter values")
    params = dict(base)
    overrides = []
    for pname, value in b.items():
        if pname in _VARIANT_META:
            continue
        pkey = key_path(key, pname)
        if pname not in model.parameters:
            raise r.error(
                pkey,
                f"the model {model.name!r} has no parameter {pname!r}"
                f"{did_you_mean(pname, [*model.parameters, *_VARIANT_META])}",
                f"a parameter of the model, or one of {', '.join(_VARIANT_META)}",
            )
        params[pname] = parameter_value(r, value, pkey, model.parameters[pname])
        overrides.append(pname)
    label = r.text(b["label"], key_path(key, "label")) if "label" in b else name
    description = (
        r.text(b["description"], key_path(key, "description")) if "description" in b else ""
    )
    return Variant(name, label, MappingProxyType(params), tuple(overrides), description)


def _check_domains(r: Reader, variants: list[Variant], model: ModelInfo) -> None:
    """Every variant's values inside the domains the model declares, checked before any
    simulation; the error names the key the value came from (the variant's entry, or
    [parameters] where the variant keeps the common value)."""
    for v in variants:
        for pname, value in v.parameters.items():
            problem = model.parameters[pname].domain_problem(value)
            if not problem:
                continue
            if pname in v.overrides:
                where = key_path("variants", v.name)
                raise r.error(
                    key_path(where, pname), f"{problem}. Change it in the case file's [{where}]"
                )
            also = f" (or override it in [{key_path('variants', v.name)}], which uses it)"
            raise r.error(
                key_path("parameters", pname),
                f"{problem}. Change it in the case file's [parameters]"
                + (also if len(variants) > 1 else ""),
            )


def read_phases(r: Reader, data: object, sim: SimulationSpec) -> tuple[Phase, ...]:
    """``[phases]``: named time windows [s] inside the simulated interval."""
    t = r.table(data, "phases", None, what="a table of phases")
    phases = []
    shape = "[start, end] or {start = ..., end = ..., label = ...} (times in s)"
    for name, body in t.items():
        key = key_path("phases", name)
        if isinstance(body, list):
            if len(body) != 2:
                raise r.error(key, f"got {len(body)} entries", shape)
            start = r.time(body[0], f"{key}[0]")
            end = r.time(body[1], f"{key}[1]")
            label, kstart, kend = name, f"{key}[0]", f"{key}[1]"
        else:
            b = r.table(body, key, ("start", "end", "label"), ("start", "end"), what=shape)
            kstart, kend = key_path(key, "start"), key_path(key, "end")
            start, end = r.time(b["start"], kstart), r.time(b["end"], kend)
            label = r.text(b["label"], key_path(key, "label")) if "label" in b else name
        interval = f"[{sim.t_start:g}, {sim.t_end:g}] s"
        eps = 1e-12 * max(1.0, abs(sim.t_end))
        if start < sim.t_start - eps:
            raise r.error(
                kstart,
                f"{start:g} s is before the simulated interval {interval}",
                f"a start within {interval}",
            )
        if end > sim.t_end + eps:
            raise r.error(
                kend,
                f"{end:g} s is after the simulated interval {interval}",
                f"an end within {interval}",
            )
        if not end > start:
            raise r.error(kend, f"{end:g} s is not after the start ({start:g} s)", "end > start")
        phases.append(Phase(name, start, end, label))
    return tuple(phases)


def read_limits(
    r: Reader, data: object, model: ModelInfo, variants: tuple[Variant, ...]
) -> tuple[Limit, ...]:
    """``[limits]``: bounds on variables (numbers in the variable's unit or names of
    parameters), lower <= upper in every variant."""
    t = r.table(data, "limits", None, what="a table of limits")
    limits = []
    for name, body in t.items():
        key = key_path("limits", name)
        r.known_variable(name, key, model)
        var = model.variables[name]
        b = r.table(body, key, ("lower", "upper", "label"), what="a table {lower, upper, label}")
        if "lower" not in b and "upper" not in b:
            raise r.error(key, "neither lower nor upper is given", "lower, upper or both")
        lower = _bound(r, b["lower"], key_path(key, "lower"), var, model) if "lower" in b else None
        upper = _bound(r, b["upper"], key_path(key, "upper"), var, model) if "upper" in b else None
        for v in variants:
            lo = v.parameters[lower] if isinstance(lower, str) else lower
            hi = v.parameters[upper] if isinstance(upper, str) else upper
            if lo is not None and hi is not None and lo > hi:
                where = (
                    f" in variant {v.name}"
                    if isinstance(lower, str) or isinstance(upper, str)
                    else ""
                )
                raise r.error(
                    key_path(key, "upper"),
                    f"upper {hi:g} is below lower {lo:g}{where}",
                    "lower <= upper",
                )
        label = r.text(b["label"], key_path(key, "label")) if "label" in b else ""
        limits.append(Limit(name, lower, upper, label))
    return tuple(limits)


def _bound(r: Reader, value: object, key: str, var: ModelVariable, model: ModelInfo) -> float | str:
    """A bound of ``var``: the name of a parameter of its dimension, or a quantity."""
    if isinstance(value, str) and value.strip() in model.parameters:
        par = model.parameters[value.strip()]
        if not same_dimension(par.unit, var.unit):
            raise r.error(
                key,
                f"parameter {par.name} is in {par.unit}, but {var.name} is in {var.unit}",
                f"a parameter with the dimension of {var.unit}",
            )
        return par.name
    return r.quantity(
        value, key, var.unit, what=f"a bound of {var.name} [{var.unit}] or a parameter name"
    )


def read_studies(r: Reader, data: object) -> Mapping[str, Mapping[str, Any]]:
    """The ``[study.NAME]`` tables, by NAME, as TOML values: each must be a table; what
    is in it is checked by the study type named NAME (:mod:`backsim.studies.study`)."""
    studies = r.table(data, "study", None)
    for name, table in studies.items():
        r.table(table, key_path("study", name), None)
    return MappingProxyType({k: MappingProxyType(dict(v)) for k, v in studies.items()})
