"""How the page shows values: display units, their factors, the runs' colours, and
which columns of a sweep or axes of a Pareto front are shown.

Values in the folder's files are in SI units (or the unit each file records); a
variable is shown in the display unit the folder's JSON names for it (bar, %, kN)
where that unit converts from the file's, else as it is.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from backsim.studies.report.reading import FolderContents
from backsim.units import UnitError, convert

__all__ = [
    "COLORS",
    "pareto_axes",
    "shown_unit",
    "sweep_columns",
    "unit_factor",
    "unit_suffix",
]

#: Colours of the runs, in order (the first: baseline or optimum).
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf")
#: Columns of a sweep table that are not swept parameters.
SWEEP_STATUS = {"variant_id", "index", "ok", "refused", "feasible", "violations", "error"}


def unit_factor(unit: str, shown: str) -> float:
    """How much 1 ``unit`` is in ``shown``: 1 if either is empty or they do not
    convert (a unit of another dimension, or one pint does not know)."""
    if not unit or not shown or unit == shown:
        return 1.0
    try:
        return convert(1.0, unit, shown)
    except UnitError:  # a folder's units are shown as they are, not refused
        return 1.0


def unit_suffix(unit: str) -> str:
    """`` [unit]`` after a name, or nothing for a quantity without unit (``""``, ``"1"``)."""
    return "" if unit in ("", "1") else f" [{unit}]"


def shown_unit(contents: FolderContents, name: str, unit: str) -> tuple[str, float]:
    """The unit variable ``name`` (in ``unit`` in the file) is shown in, and the factor
    from ``unit`` to it: the folder's display unit where it converts, else ``unit``."""
    shown = contents.display_units.get(name, "")
    return _converted(unit, shown)


def _converted(unit: str, shown: str) -> tuple[str, float]:
    """``(shown, factor)`` if ``unit`` converts to ``shown``, else ``(unit, 1.0)``."""
    if not shown:
        return unit, 1.0
    factor = unit_factor(unit, shown)
    return (shown, factor) if factor != 1.0 or unit == shown else (unit, 1.0)


def pareto_axes(contents: FolderContents) -> tuple[tuple[str, str, float], tuple[str, str, float]]:
    """(name, unit shown, factor from the file's unit) of both axes of the front: the
    display unit of a design parameter (``optimum.json``) or of a variable."""
    shown: Mapping[str, Any] = (contents.optimum or {}).get("design_display", {})
    out = []
    for axis in ("x", "y"):
        a = (contents.pareto or {}).get(axis, {})
        name, unit = str(a.get("name", axis)), str(a.get("unit", ""))
        target = shown.get(name, {}).get("unit") or contents.display_units.get(name, "")
        out.append((name, *_converted(unit, target)))
    return out[0], out[1]


def sweep_columns(contents: FolderContents) -> tuple[list[str], str | None]:
    """The swept parameters (those of the manifest, else at most four columns that are
    neither status nor results) and the energy column of the sweep table."""
    t = contents.sweep
    params: list[str] = []
    if contents.sweep_manifest:
        for p in contents.sweep_manifest.get("parameters", []):
            name = p.get("name") if isinstance(p, Mapping) else str(p)
            if name in t.columns:
                params.append(str(name))
    if not params:
        params = [
            col
            for col in t.columns
            if col not in SWEEP_STATUS
            and not str(col).startswith(("energy", "E_", "peak", "worst"))
        ][:4]
    energy = next((col for col in ("energy_in_J", "E_in") if col in t.columns), None)
    return params, energy
