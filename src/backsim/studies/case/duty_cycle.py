"""The ``[duty_cycle.*]`` sections: the reference signals and the variables they
prescribe, from points, steps, a constant or a CSV file, each optionally low-pass
filtered; and the check that every input of the model is prescribed or freed.

Times are in s, values in the model's unit of the prescribed variable (or in the
table's ``unit``), cut-off frequencies in Hz.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from backsim.library.filters import KINDS, canonical_kind
from backsim.library.signals import Table, TableError, TableTooLarge
from backsim.studies.case.keys import did_you_mean, key_path, type_words
from backsim.studies.case.reader import Reader
from backsim.studies.case.schema import DutyCycleSignal, FilterSpec, ModelInfo
from backsim.units import to_si

__all__ = ["MAX_FILTER_ORDER", "check_free", "read_duty_cycle"]

#: The highest filter order a case may ask for (each order adds a state and a derivative;
#: far beyond what a duty cycle needs, far below what would make a build crawl).
MAX_FILTER_ORDER = 20

#: The keys that give a reference signal its values; a signal takes exactly one.
_SOURCES = ("points", "steps", "csv", "value")
_SIGNAL_KEYS = (
    *_SOURCES,
    *("initial", "unit", "filter", "label", "time_column", "value_column", "sampled"),
)


def read_duty_cycle(r: Reader, data: object, model: ModelInfo) -> tuple[DutyCycleSignal, ...]:
    """``[duty_cycle]``: one reference signal per table ``[duty_cycle.VARIABLE]``."""
    t = r.table(data, "duty_cycle", None, what="a table of reference signals")
    if not t:
        raise r.error(
            "duty_cycle", "no reference signal is given", "one [duty_cycle.VARIABLE] table"
        )
    return tuple(_signal(r, var, body, model) for var, body in t.items())


def _signal(r: Reader, var: str, body: object, model: ModelInfo) -> DutyCycleSignal:
    """The table ``[duty_cycle.VAR]``: one source, its options and a filter."""
    key = key_path("duty_cycle", var)
    r.known_variable(var, key, model)
    b = r.table(body, key, _SIGNAL_KEYS)
    given = [s for s in _SOURCES if s in b]
    if len(given) != 1:
        problem = "no source is given" if not given else f"several sources ({', '.join(given)})"
        raise r.error(key, problem, f"exactly one of {', '.join(_SOURCES)}")
    source = given[0]
    model_unit = model.variables[var].unit
    unit = r.unit(b["unit"], key_path(key, "unit"), model_unit) if "unit" in b else model_unit

    def value(v: object, k: str) -> float:
        return r.quantity(v, k, model_unit, number_unit=unit, what=f"a value of {var}")

    if source != "csv":
        for extra in ("time_column", "value_column", "sampled"):
            if extra in b:
                raise r.error(key_path(key, extra), "only used with csv", f"no {extra} without csv")
    if "initial" in b and source != "steps":
        raise r.error(key_path(key, "initial"), "only used with steps", "no initial without steps")
    times: tuple[float, ...] = ()
    values: tuple[float, ...] = ()
    csv_path: Path | None = None
    column = ""
    sampled = r.flag(b["sampled"], key_path(key, "sampled")) if "sampled" in b else None
    if source == "value":
        values = (value(b["value"], key_path(key, "value")),)
        source = "constant"
    elif source in ("points", "steps"):
        times, values = _pairs(r, b[source], key_path(key, source), value, source)
    else:
        csv_path, column, times, values = _csv(r, b, key, model_unit, unit, sampled)
    initial = value(b["initial"], key_path(key, "initial")) if "initial" in b else 0.0
    flt = _filter(r, b["filter"], key_path(key, "filter")) if "filter" in b else None
    label = r.text(b["label"], key_path(key, "label")) if "label" in b else var
    return DutyCycleSignal(
        variable=var,
        source=source,
        times=times,
        values=values,
        unit=model_unit,
        initial=initial,
        filter=flt,
        csv=csv_path,
        column=column,
        label=label,
        sampled=sampled,
    )


def _pairs(
    r: Reader, data: object, key: str, value: Callable[[object, str], float], source: str
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``points`` or ``steps``: ``[time, value]`` pairs, times strictly increasing."""
    shape = "an array of [time, value] pairs, times strictly increasing"
    if not isinstance(data, list) or not data:
        raise r.error(key, f"got {type_words(data)}" if data != [] else "empty", shape)
    times: list[float] = []
    values: list[float] = []
    for i, pair in enumerate(data):
        k = f"{key}[{i}]"
        if not isinstance(pair, list) or len(pair) != 2:
            raise r.error(k, f"got {pair!r}", f"a pair [time, value] ({shape})")
        t = r.time(pair[0], f"{k}[0]")
        if times and t <= times[-1]:
            raise r.error(
                f"{k}[0]",
                f"time {t:g} s does not follow {times[-1]:g} s",
                f"times strictly increasing in {source}",
            )
        times.append(t)
        values.append(value(pair[1], f"{k}[1]"))
    return tuple(times), tuple(values)


def _csv(
    r: Reader, b: dict[str, Any], key: str, model_unit: str, unit: str, sampled: bool | None
) -> tuple[Path, str, tuple[float, ...], tuple[float, ...]]:
    """``csv``: the file (relative to the case file), its column's header, the times [s]
    and the values in ``model_unit`` (written in ``unit``)."""
    ref = r.text(b["csv"], key_path(key, "csv"), "a path to a CSV file, relative to the case file")
    path = (r.path.parent / ref).resolve()
    for k in ("time_column", "value_column"):
        if k not in b:
            raise r.error(
                key_path(key, k), "missing", f"the header of the CSV column ({k} with csv)"
            )
    time_column = r.text(b["time_column"], key_path(key, "time_column"))
    value_column = r.text(b["value_column"], key_path(key, "value_column"))
    try:
        table = Table.from_csv(path, time_column, value_column, unit, sampled=sampled)
    except TableTooLarge as exc:  # checked before the rows are parsed: nothing allocated
        raise r.error(
            key_path(key, "csv"),
            str(exc),
            f"a table of at most {exc.limit:,} points (this machine's memory)",
        ) from None
    except (TableError, ValueError) as exc:
        raise r.error(
            key_path(key, "csv"), str(exc), "a CSV file with a header row naming both columns"
        ) from None
    if len(table.times) < 2:
        raise r.error(
            key_path(key, "csv"),
            f"{path}: one data row (t = {table.times[0]:g} s); a truncated file?",
            "a CSV file with at least two rows, or value = ... for a constant reference",
        )
    # Table.from_csv gives SI base units; express them in the model's unit.
    scale = 1.0 / to_si(1.0, model_unit)
    values = table.values if scale == 1.0 else tuple([v * scale for v in table.values])
    return path, table.column, table.times, values


def _filter(r: Reader, data: object, key: str) -> FilterSpec:
    """``filter``: a low-pass filter's kind, order and cut-off frequency [Hz]."""
    t = r.table(data, key, ("kind", "order", "f_cut", "normalized"), ("order", "f_cut"))
    kind = t.get("kind", "CriticalDamping")
    try:
        kind = canonical_kind(kind)
    except ValueError:
        raise r.error(
            key_path(key, "kind"),
            f"got {kind!r}{did_you_mean(str(kind), KINDS)}",
            f"one of {', '.join(KINDS)}",
        ) from None
    order = r.integer(t["order"], key_path(key, "order"), 1, MAX_FILTER_ORDER)
    f_cut = r.quantity(
        t["f_cut"], key_path(key, "f_cut"), "Hz", what="a cut-off frequency", positive=True
    )
    normalized = r.flag(t.get("normalized", True), key_path(key, "normalized"))
    return FilterSpec(kind, order, f_cut, normalized)


def check_free(
    r: Reader, free: tuple[str, ...], duty: tuple[DutyCycleSignal, ...], model: ModelInfo
) -> None:
    """Every input of the model either prescribed by the duty cycle or freed in
    ``model.free`` (computed by the inverse model), never both, each once."""
    prescribed = {s.variable for s in duty}
    for i, name in enumerate(free):
        key = f"model.free[{i}]"
        if model.variables[name].causality != "input":
            inputs = ", ".join(model.inputs) or "none"
            raise r.error(
                key, f"{name} is not an input of the model", f"an input (the inputs: {inputs})"
            )
        if name in prescribed:
            raise r.error(
                key,
                f"{name} is also prescribed by [duty_cycle.{name}]",
                "an input either prescribed or freed, not both",
            )
        if name in free[:i]:
            raise r.error(key, f"{name} is listed twice", "each input once")
    for name in model.inputs:
        if name not in prescribed and name not in free:
            raise r.error(
                "model.free",
                f"the input {name} is neither prescribed in [duty_cycle] nor freed",
                f"{name} in model.free (computed by the inverse) or a [duty_cycle.{name}] table",
            )
