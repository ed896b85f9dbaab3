"""The time series as data for the page's own script: every run's columns in display
units, thinned to at most :data:`MAX_POINTS` points, and the case's limits resolved
per run (drawn dashed).

The page embeds this as JSON and draws one plot with a selector for any variable
(``report.html#var=p_A`` opens it on ``p_A``); see :mod:`backsim.studies.report.assets`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from backsim.studies.report.presentation import COLORS, shown_unit
from backsim.studies.report.reading import FolderContents

__all__ = ["MAX_POINTS", "empty_series", "series_payload"]

#: Most points of a time series embedded per run (longer series are thinned evenly).
MAX_POINTS = 4000
#: The variables the plot opens on, the first one present.
FIRST_SHOWN = ("x_V", "p_A", "u")


def _thin(n: int) -> np.ndarray:
    """Indices of at most :data:`MAX_POINTS` of ``n`` points, evenly spread, both ends kept."""
    if n <= MAX_POINTS:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, MAX_POINTS).round().astype(int))


def _round(values: np.ndarray) -> list[float | None]:
    """JSON-friendly values, 7 significant digits, non-finite as null."""
    out: list[float | None] = []
    for v in values.tolist():
        out.append(float(f"{v:.7g}") if math.isfinite(v) else None)
    return out


def empty_series() -> dict[str, Any]:
    """The data of a page without time series (the script draws no series plot)."""
    return {"names": [], "units": {}, "runs": [], "initial": "", "colors": COLORS, "bounds": {}}


def series_payload(contents: FolderContents) -> dict[str, Any]:
    """The time series of every run of ``contents`` for the page's script: ``names``
    (every column, in order of first appearance), ``units`` (display units),
    ``runs`` (name, time [s], columns), ``initial`` (the variable shown first),
    ``colors`` and ``bounds`` (see :func:`_bounds`)."""
    c = contents
    names: list[str] = []
    for s in c.series:
        names += [n for n in s.columns if n not in names]
    units: dict[str, str] = {}
    runs = []
    for s in c.series:
        idx = _thin(len(s.time))
        cols = {}
        for name, values in s.columns.items():
            unit, factor = shown_unit(c, name, s.units.get(name, ""))
            units.setdefault(name, unit)
            cols[name] = _round(np.asarray(values)[idx] * factor)
        runs.append({"name": s.run, "time": _round(s.time[idx]), "columns": cols})
    first = next((n for n in FIRST_SHOWN if n in names), names[0] if names else "")
    return {
        **empty_series(),
        "names": names,
        "units": units,
        "runs": runs,
        "initial": first,
        "bounds": _bounds(c),
    }


def _bounds(c: FolderContents) -> dict[str, list[dict[str, Any]]]:
    """Per variable, the limits of the case resolved for each run's parameters
    (display units), the same value for several runs once:
    ``{"x_V": [{"runs": ["table1"], "side": "upper", "value": 100, "label": "upper"}]}``."""
    out: dict[str, list[dict[str, Any]]] = {}
    for s in c.series:
        params = c.runs.get(s.run, {}).get("parameters", {})
        for lim in c.limits:
            if lim.variable not in s.columns:
                continue
            _, factor = shown_unit(c, lim.variable, s.units.get(lim.variable, ""))
            for side, raw in (("lower", lim.lower), ("upper", lim.upper)):
                value = params.get(raw) if isinstance(raw, str) else raw
                if value is None:
                    continue
                shown = float(f"{float(value) * factor:.9g}")
                if not math.isfinite(shown):
                    continue  # a hand-edited parameter (NaN, 1e308 bar): no line to draw
                entries = out.setdefault(lim.variable, [])
                same = [e for e in entries if e["side"] == side and e["value"] == shown]
                if same:
                    same[0]["runs"].append(s.run)
                    continue
                label = raw if isinstance(raw, str) else side
                entries.append({"runs": [s.run], "side": side, "value": shown, "label": label})
    every = [s.run for s in c.series]
    for entries in out.values():
        for e in entries:
            if e["runs"] != every:
                e["label"] += f" ({', '.join(e['runs'])})"
    return out
