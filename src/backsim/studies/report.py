"""One self-contained HTML page per output folder: ``backsim report DIR``.

The page works offline (plotly's JavaScript is inlined, no request leaves it) and shows
what the folder holds, whichever command wrote it:

- ``summary.json`` (``backsim run``/``compare``): the runs side by side, energies per
  phase (bars) and the energy balance of each run (mechanical out and losses by kind);
- ``optimum.json`` (``backsim optimize``): the design against every variant, the method,
  the evaluations and the active constraints; the optimum's energies join the bars;
- ``NAME/timeseries.parquet``: the time series of every run, one plot with a selector
  for any variable (all runs overlaid, the case's limits dashed; ``report.html#var=p_A``
  opens the page on ``p_A``);
- ``sweep.parquet`` + ``sweep.json`` (``backsim sweep``): the energy drawn against each
  swept parameter and the designs in parallel coordinates, feasible ones coloured by
  their energy;
- ``pareto.json``: the Pareto front;
- the violations of every run as a table.

Values are shown in SI units, or in the case's display units (bar, %, kN) recorded in
the folder's JSON. The page is built from the folder's data alone: the case file it names
is never read (nor its model imported), so a folder received from someone else cannot
run code. Only SVG plots are used (no
WebGL), so the page renders in any browser, headless ones included.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import html
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from backsim import __version__
from backsim.errors import BacksimError

__all__ = ["FolderContents", "SeriesData", "build_report", "read_folder", "register"]

#: Most points of a time series embedded per run (longer series are thinned evenly).
MAX_POINTS = 4000
#: Colours of the runs, in order (the first: baseline or optimum).
_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf")
_CONFIG = {"responsive": True, "displaylogo": False}


@dataclass(frozen=True)
class SeriesData:
    """The time series of one run: time [s], columns (name -> values) and their units
    (the units of the file, or the display units if ``display`` says so)."""

    run: str
    time: np.ndarray
    columns: Mapping[str, np.ndarray]
    units: Mapping[str, str]


@dataclass(frozen=True)
class FolderContents:
    """What an output folder holds, read by :func:`read_folder` (plain data)."""

    folder: Path
    title: str
    case: str
    runs: Mapping[str, Mapping[str, Any]]
    phases: Mapping[str, Mapping[str, Any]]
    baseline: str = ""
    series: tuple[SeriesData, ...] = ()
    optimum: Mapping[str, Any] | None = None
    sweep: Any = None
    sweep_manifest: Mapping[str, Any] | None = None
    pareto: Mapping[str, Any] | None = None
    display_units: Mapping[str, str] = field(default_factory=dict)
    limits: tuple[Any, ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def kinds(self) -> tuple[str, ...]:
        """Which commands wrote the folder: run/compare, optimize, sweep, pareto."""
        out = []
        if self.runs and self.optimum is None:
            out.append("compare" if len(self.runs) > 1 else "run")
        if self.optimum is not None:
            out.append("optimize")
        if self.sweep is not None:
            out.append("sweep")
        if self.pareto is not None:
            out.append("pareto")
        return tuple(out)


# -- reading ---------------------------------------------------------------------------


class FolderError(BacksimError, ValueError):
    """A file of the output folder that is not what backsim writes (truncated JSON, a
    corrupt Parquet file, values of the wrong type). ``path`` is the file."""

    def __init__(self, path: Path, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(
            f"{path}: {problem}; it is not a file as backsim writes it: run the command "
            "that wrote the folder again, or remove the file"
        )


#: The largest JSON file read (summaries are kilobytes; a guard against wrong files).
MAX_JSON_BYTES = 64 * 1024 * 1024


def _json(path: Path) -> dict[str, Any] | None:
    """The JSON object in ``path`` (None if there is no such file); data only."""
    if not path.is_file():
        return None
    if path.stat().st_size > MAX_JSON_BYTES:
        raise FolderError(path, f"larger than {MAX_JSON_BYTES // 2**20} MiB")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise FolderError(path, "not UTF-8 text") from None
    except json.JSONDecodeError as err:
        raise FolderError(path, f"not valid JSON ({err.msg} at line {err.lineno})") from None
    except RecursionError:
        raise FolderError(path, "nested too deeply") from None
    if not isinstance(data, dict):
        raise FolderError(path, f"holds a JSON {type(data).__name__}, not an object")
    return data


def _parquet(path: Path) -> Any:
    """The Parquet table in ``path``, or a FolderError naming it."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.read_table(path)
    except (pa.ArrowException, OSError, ValueError) as err:
        raise FolderError(path, f"not a readable Parquet file ({err})") from None


def _read_series(path: Path, run: str) -> SeriesData:

    table = _parquet(path)
    units: dict[str, str] = {}
    for f in table.schema:
        if f.metadata and b"unit" in f.metadata:
            units[f.name] = f.metadata[b"unit"].decode()
    columns = {n: np.asarray(table.column(n).to_numpy(), dtype=float) for n in table.column_names}
    time = columns.pop("time", None)
    if time is None:
        time = np.arange(len(next(iter(columns.values()), [])), dtype=float)
    return SeriesData(run, time, columns, units)


@dataclass(frozen=True)
class ShownLimit:
    """A limit of the case as the JSON records it: bounds in the model's unit of
    ``variable`` or names of parameters (resolved per run)."""

    variable: str
    lower: float | str | None
    upper: float | str | None
    label: str = ""


def _presentation(data: Mapping[str, Any], path: Path) -> tuple[dict[str, str], tuple[Any, ...]]:
    """Display units and limits recorded in a JSON file of the folder (the case file
    itself is never read: a folder is data)."""
    units = data.get("display_units", {})
    limits = data.get("limits", [])
    if not isinstance(units, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in units.items()
    ):
        raise FolderError(path, "'display_units' is not a table of unit names")
    if not isinstance(limits, list):
        raise FolderError(path, "'limits' is not a list")
    out = []
    for item in limits:
        ok = isinstance(item, dict) and isinstance(item.get("variable"), str)
        bounds = (item.get("lower"), item.get("upper")) if ok else ()
        if not ok or not all(
            b is None
            or isinstance(b, str)
            or (isinstance(b, (int, float)) and not isinstance(b, bool))
            for b in bounds
        ):
            raise FolderError(path, f"an entry of 'limits' is not a limit: {str(item)[:80]}")
        out.append(
            ShownLimit(
                item["variable"], item.get("lower"), item.get("upper"), str(item.get("label", ""))
            )
        )
    return dict(units), tuple(out)


def _read_sweep(folder: Path) -> tuple[Any, dict[str, Any] | None]:
    manifest = _json(folder / "sweep.json")
    table = None
    if (folder / "sweep.parquet").is_file():
        table = _parquet(folder / "sweep.parquet").to_pandas()
    elif manifest is not None:
        try:
            from backsim.studies.sweep import load_table

            table = load_table(folder)
        except Exception:  # an unfinished sweep without parts: nothing to show
            table = None
    return table, manifest


def read_folder(folder: str | Path) -> FolderContents:
    """Everything the page shows, from ``folder`` (see the module docstring). Raises
    FileNotFoundError if the folder holds none of the files it knows."""
    folder = Path(folder)
    if not folder.is_dir():
        what = "is a file, not a folder" if folder.exists() else "no such folder"
        raise FileNotFoundError(f"{folder}: {what}")
    summary = _json(folder / "summary.json")
    optimum = _json(folder / "optimum.json")
    pareto = _json(folder / "pareto.json")
    sweep, manifest = _read_sweep(folder)
    runs: dict[str, Mapping[str, Any]] = {}
    phases: dict[str, Mapping[str, Any]] = {}
    title, case, baseline = folder.name, "", ""
    if summary is not None:
        runs.update(summary.get("variants", {}))
        phases.update(summary.get("phases", {}))
        title, case = summary.get("title", title), summary.get("case", case)
        baseline = summary.get("comparison", {}).get("baseline", "")
    if optimum is not None:
        best = {}  # no optimum run when no design of the search simulated
        if optimum.get("summary"):
            best = {"optimum": dict(optimum["summary"], label="optimum")}
        runs = {**best, **optimum.get("variant_summaries", {}), **runs}
        if not phases:
            phases = {
                name: {"start_s": b.get("start_s"), "end_s": b.get("end_s"), "label": name}
                for name, b in optimum.get("phases", {}).items()
            }
        title, case = optimum.get("title", title), optimum.get("case", case)
        baseline = baseline or optimum.get("base_variant", "")
    if manifest is not None:
        case = case or manifest.get("case", "")
    units: dict[str, str] = {}
    limits: tuple[Any, ...] = ()
    for name, data in (
        ("summary.json", summary),
        ("optimum.json", optimum),
        ("sweep.json", manifest),
    ):
        if data is not None and not limits and not units:
            units, limits = _presentation(data, folder / name)
    series = []
    for sub in sorted(p for p in folder.iterdir() if p.is_dir()):
        ts = sub / "timeseries.parquet"
        if ts.is_file():
            series.append(_read_series(ts, sub.name))
    order = list(runs)
    series.sort(key=lambda s: (order.index(s.run) if s.run in order else len(order), s.run))
    if not (runs or series or sweep is not None or pareto is not None):
        raise FileNotFoundError(
            f"{folder}: no summary.json, optimum.json, sweep.parquet, pareto.json or "
            "NAME/timeseries.parquet: not an output folder of backsim"
        )
    if summary is None and optimum is None and manifest is not None:
        title = str(manifest.get("title", title))
    return FolderContents(
        folder=folder,
        title=title,
        case=case,
        runs=runs,
        phases=phases,
        baseline=baseline,
        series=tuple(series),
        optimum=optimum,
        sweep=sweep,
        sweep_manifest=manifest,
        pareto=pareto,
        display_units=units,
        limits=limits,
    )


# -- units -----------------------------------------------------------------------------


def _factor(unit: str, shown: str) -> float:
    """How much 1 ``unit`` is in ``shown`` (1 if they cannot be converted)."""
    if not unit or not shown or unit == shown:
        return 1.0
    try:
        from backsim.studies.case import convert

        return convert(1.0, unit, shown)
    except Exception:
        return 1.0


def _shown_unit(c: FolderContents, name: str, unit: str) -> tuple[str, float]:
    shown = c.display_units.get(name, "")
    if not shown:
        return unit, 1.0
    factor = _factor(unit, shown)
    return (shown, factor) if factor != 1.0 or unit == shown else (unit, 1.0)


# -- figures (plotly JSON) -------------------------------------------------------------


def _layout(title: str, **more: Any) -> dict[str, Any]:
    layout: dict[str, Any] = {
        "title": {"text": title, "font": {"size": 15}},
        "margin": {"l": 70, "r": 30, "t": 50, "b": 60},
        "template": "plotly_white",
        "legend": {"orientation": "h", "y": -0.2},
        "height": 420,
    }
    layout.update(more)
    return layout


def _fig_json(fig: Any) -> str:
    import plotly.io as pio

    return pio.to_json(fig, validate=True, pretty=False, engine="json")


def _energy_figure(c: FolderContents) -> Any | None:
    """Energy in per phase and in total, one bar per run."""
    import plotly.graph_objects as go

    if not c.runs:
        return None
    labels = [str(c.phases[n].get("label") or n) for n in c.phases] + ["total"]
    fig = go.Figure()
    for k, (run, data) in enumerate(c.runs.items()):
        ph = data.get("phases", {})
        values = [ph.get(n, {}).get("energy_in_J") for n in c.phases]
        values.append(data.get("energy_in_J"))
        fig.add_bar(
            name=run,
            x=labels,
            y=[v if v is not None else None for v in values],
            marker_color=_COLORS[k % len(_COLORS)],
            text=[f"{v:.0f}" if isinstance(v, (int, float)) else "" for v in values],
            textposition="outside",
            hovertemplate=f"{run}<br>%{{x}}: %{{y:.1f}} J<extra></extra>",
        )
    fig.update_layout(
        **_layout("Energy drawn per phase", barmode="group", yaxis_title="energy in [J]")
    )
    return fig


def _balance_figure(c: FolderContents) -> Any | None:
    """Where the energy drawn goes: mechanical out and losses by kind, stacked per run."""
    import plotly.graph_objects as go

    runs = [(n, d) for n, d in c.runs.items() if d.get("losses_J")]
    if not runs:
        return None
    kinds = list(dict.fromkeys(k for _, d in runs for k in d["losses_J"]))
    fig = go.Figure()
    x = [n for n, _ in runs]
    if any(d.get("energy_mech_J") is not None for _, d in runs):
        fig.add_bar(name="mechanical out", x=x, y=[d.get("energy_mech_J") for _, d in runs])
    for kind in kinds:
        fig.add_bar(name=f"loss: {kind}", x=x, y=[d["losses_J"].get(kind) for _, d in runs])
    fig.add_scatter(
        name="energy in",
        x=x,
        y=[d.get("energy_in_J") for _, d in runs],
        mode="markers",
        marker={"symbol": "line-ew-open", "size": 40, "line": {"width": 3}, "color": "black"},
    )
    fig.update_layout(
        **_layout("Energy balance (whole cycle)", barmode="relative", yaxis_title="energy [J]")
    )
    return fig


def _sweep_columns(c: FolderContents) -> tuple[list[str], str | None]:
    """The swept parameters and the energy column of the sweep table."""
    t = c.sweep
    params: list[str] = []
    if c.sweep_manifest:
        for p in c.sweep_manifest.get("parameters", []):
            name = p.get("name") if isinstance(p, Mapping) else str(p)
            if name in t.columns:
                params.append(name)
    if not params:
        skip = {"variant_id", "index", "ok", "refused", "feasible", "violations", "error"}
        params = [
            col
            for col in t.columns
            if col not in skip and not str(col).startswith(("energy", "E_", "peak", "worst"))
        ][:4]
    energy = next((col for col in ("energy_in_J", "E_in") if col in t.columns), None)
    return params, energy


def _sweep_figures(c: FolderContents) -> list[Any]:
    """The energy drawn against each swept parameter (feasible / not), and the designs
    in parallel coordinates (SVG lines, feasible ones in five colour classes of energy)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    t = c.sweep
    if t is None or len(t) == 0:
        return []
    params, energy = _sweep_columns(c)
    if not params or energy is None:
        return []
    ok = t["ok"].astype(bool) if "ok" in t.columns else np.ones(len(t), dtype=bool)
    feas = t["feasible"].astype(bool) if "feasible" in t.columns else ok
    figs = []
    n = len(params)
    fig = make_subplots(rows=1, cols=n, shared_yaxes=True, horizontal_spacing=0.04)
    for j, p in enumerate(params):
        for mask, name, color in (
            (feas, "feasible", "#2ca02c"),
            (ok & ~feas, "breaks a limit", "#d62728"),
        ):
            sub = t[mask]
            fig.add_scatter(
                x=sub[p],
                y=sub[energy],
                mode="markers",
                name=name,
                legendgroup=name,
                showlegend=j == 0,
                marker={"color": color, "size": 6, "opacity": 0.75},
                hovertemplate=f"{p} = %{{x:.4g}}<br>energy in = %{{y:.1f}} J<extra>{name}</extra>",
                row=1,
                col=j + 1,
            )
        fig.update_xaxes(title_text=p, row=1, col=j + 1)
    fig.update_yaxes(title_text="energy in [J]", row=1, col=1)
    # A refused variant (a parameter outside its domain) was not run: not a failure.
    refused = t["refused"].eq(True) if "refused" in t.columns else np.zeros(len(t), dtype=bool)
    failed, n_refused = int((~ok & ~refused).sum()), int(refused.sum())
    title = f"Sweep: energy drawn against each parameter ({len(t)} variants"
    title += f", {failed} failed" if failed else ""
    title += f", {n_refused} refused)" if n_refused else ")"
    fig.update_layout(**_layout(title))
    figs.append(fig)

    axes = [*params, energy] + (["violations"] if "violations" in t.columns else [])
    data = t[ok]
    if len(data) and len(axes) >= 2:
        values = data[axes].apply(lambda s: s.astype(float)).to_numpy()
        lo, hi = np.nanmin(values, axis=0), np.nanmax(values, axis=0)
        span = np.where(hi > lo, hi - lo, 1.0)
        norm = (values - lo) / span
        pc = go.Figure()
        fe = feas[ok].to_numpy()
        e = data[energy].to_numpy(dtype=float)
        classes: list[tuple[str, np.ndarray, str, float]] = [
            ("breaks a limit", ~fe, "#bbbbbb", 1.0)
        ]
        if fe.any():
            edges = np.quantile(e[fe], [0, 0.2, 0.4, 0.6, 0.8, 1.0])
            shades = ("#1a9850", "#91cf60", "#fee08b", "#fc8d59", "#d73027")
            for k in range(5):
                upper = e <= edges[k + 1] if k == 4 else e < edges[k + 1]
                mask = fe & (e >= edges[k]) & upper
                label = f"feasible, {edges[k]:.0f}-{edges[k + 1]:.0f} J"
                classes.append((label, mask, shades[k], 1.6))
        x_axis = list(range(len(axes)))
        for label, mask, color, width in classes:
            xs: list[float | None] = []
            ys: list[float | None] = []
            for row in norm[mask]:
                xs += [*x_axis, None]
                ys += [*row.tolist(), None]
            if xs:
                pc.add_scatter(
                    x=xs,
                    y=ys,
                    mode="lines",
                    name=label,
                    line={"color": color, "width": width},
                    opacity=0.6,
                    hoverinfo="skip",
                )
        ticks = [f"{a}<br>{lo[i]:.3g} - {hi[i]:.3g}" for i, a in enumerate(axes)]
        pc.update_layout(
            **_layout(
                "Sweep: designs in parallel coordinates (each axis from its min to its max)",
                xaxis={"tickmode": "array", "tickvals": x_axis, "ticktext": ticks},
                yaxis={"title": "normalized", "range": [-0.05, 1.05]},
                height=460,
            )
        )
        figs.append(pc)
    return figs


def _pareto_figure(c: FolderContents) -> Any | None:
    import plotly.graph_objects as go

    p = c.pareto
    if not p:
        return None
    x, y = p.get("x", {}), p.get("y", {})
    (xname, xunit, fx), (yname, yunit, fy) = _pareto_axes(c)
    fig = go.Figure()
    pts = p.get("points", [])
    fig.add_scatter(
        x=[q["x"] * fx for q in pts],
        y=[q["y"] * fy for q in pts],
        mode="markers",
        name=f"designs ({len(pts)})",
        marker={"color": "#aaaaaa", "size": 6},
    )
    front = p.get("front", [])
    fig.add_scatter(
        x=[q["x"] * fx for q in front],
        y=[q["y"] * fy for q in front],
        mode="lines+markers",
        name=f"Pareto front ({len(front)})",
        marker={"color": "#d62728", "size": 8},
        line={"color": "#d62728"},
    )
    fig.update_layout(
        **_layout(
            f"Pareto front: {yname} ({y.get('goal', 'minimize')}) against {xname} "
            f"({x.get('goal', 'minimize')})",
            xaxis_title=f"{xname} [{xunit}]" if xunit not in ("", "1") else xname,
            yaxis_title=f"{yname} [{yunit}]" if yunit not in ("", "1") else yname,
        )
    )
    return fig


def _pareto_axes(c: FolderContents) -> tuple[tuple[str, str, float], tuple[str, str, float]]:
    """(name, unit shown, factor from the file's unit) of both axes of the front: the
    display unit of a design parameter (optimum.json) or of a variable (the case)."""
    out = []
    shown = (c.optimum or {}).get("design_display", {})
    for axis in ("x", "y"):
        a = (c.pareto or {}).get(axis, {})
        name, unit = str(a.get("name", axis)), str(a.get("unit", ""))
        target = shown.get(name, {}).get("unit") or c.display_units.get(name, "")
        factor = _factor(unit, target) if target else 1.0
        out.append((name, target if target and (factor != 1.0 or target == unit) else unit, factor))
        if out[-1][1] != target:
            out[-1] = (name, unit, 1.0)
    return out[0], out[1]


# -- time series (data for the page's own script) -----------------------------------------


def _thin(n: int) -> np.ndarray:
    if n <= MAX_POINTS:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, MAX_POINTS).round().astype(int))


def _round(values: np.ndarray) -> list[float | None]:
    """JSON-friendly values, 7 significant digits, non-finite as null."""
    out: list[float | None] = []
    for v in values.tolist():
        out.append(float(f"{v:.7g}") if math.isfinite(v) else None)
    return out


def _series_payload(c: FolderContents) -> dict[str, Any]:
    names: list[str] = []
    for s in c.series:
        names += [n for n in s.columns if n not in names]
    units: dict[str, str] = {}
    runs = []
    for s in c.series:
        idx = _thin(len(s.time))
        cols = {}
        for name, values in s.columns.items():
            unit, factor = _shown_unit(c, name, s.units.get(name, ""))
            units.setdefault(name, unit)
            cols[name] = _round(np.asarray(values)[idx] * factor)
        runs.append({"name": s.run, "time": _round(s.time[idx]), "columns": cols})
    first = next((n for n in ("x_V", "p_A", "u") if n in names), names[0] if names else "")
    return {
        "names": names,
        "units": units,
        "runs": runs,
        "initial": first,
        "colors": _COLORS,
        "bounds": _bounds(c, units),
    }


def _bounds(c: FolderContents, units: Mapping[str, str]) -> dict[str, list[dict[str, Any]]]:
    """Per variable, the limits of the case resolved for each run's parameters
    (display units), the same value for several runs once:
    ``{"x_V": [{"runs": ["table1"], "side": "upper", "value": 100, "label": "upper"}]}``."""
    out: dict[str, list[dict[str, Any]]] = {}
    for s in c.series:
        params = c.runs.get(s.run, {}).get("parameters", {})
        for lim in c.limits:
            if lim.variable not in s.columns:
                continue
            _, factor = _shown_unit(c, lim.variable, s.units.get(lim.variable, ""))
            for side, raw in (("lower", lim.lower), ("upper", lim.upper)):
                value = params.get(raw) if isinstance(raw, str) else raw
                if value is None:
                    continue
                shown = float(f"{float(value) * factor:.9g}")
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


# -- tables ----------------------------------------------------------------------------


def _e(value: Any) -> str:
    return html.escape(str(value))


def _num(value: Any, digits: int = 1) -> str:
    if value is None or isinstance(value, bool) or not isinstance(value, (int, float)):
        return "-" if value is None else _e(value)
    if not math.isfinite(value):
        return "-"
    return f"{value:.{digits}f}"


def _sig(value: Any) -> str:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        return "-"
    if value == 0:
        return "0"
    return f"{value:.5g}" if 1e-3 <= abs(value) < 1e6 else f"{value:.4e}"


def _scaled(value: Any, factor: float) -> Any:
    return value * factor if isinstance(value, (int, float)) else value


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], cls: str = "") -> str:
    head = "".join(f"<th>{h}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{v}</td>" for v in r) + "</tr>" for r in rows)
    return f'<table class="{cls}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def _runs_table(c: FolderContents) -> str:
    if not c.runs:
        return ""
    header = ["run", "label", "energy in [J]", "mechanical out [J]", "efficiency [%]"]
    header += ["violations"]
    rows = []
    for name, d in c.runs.items():
        eff = d.get("efficiency")
        nviol = len(d.get("violations", []))
        rows.append(
            [
                f"<b>{_e(name)}</b>" + (" (baseline)" if name == c.baseline else ""),
                _e(d.get("label", "")),
                _num(d.get("energy_in_J")),
                _num(d.get("energy_mech_J")),
                _num(None if eff is None else 100 * eff),
                f'<span class="{"bad" if nviol else "good"}">{nviol}</span>',
            ]
        )
    return _table(header, rows, "numbers")


def _violations_table(c: FolderContents) -> str:
    rows = []
    for name, d in c.runs.items():
        for v in d.get("violations", []):
            unit, factor = _shown_unit(c, v.get("variable", ""), v.get("unit", ""))
            unit_text = "" if unit in ("", "1") else f" {_e(unit)}"
            limit = _sig(_scaled(v.get("limit"), factor)) + unit_text
            if v.get("limit_parameter"):
                limit += f" ({_e(v['limit_parameter'])})"
            rows.append(
                [
                    _e(name),
                    _e(v.get("variable", "")),
                    _e(v.get("bound", "")),
                    limit,
                    _num(v.get("t_start_s"), 4),
                    _num(v.get("t_end_s"), 4),
                    _sig(_scaled(v.get("extreme"), factor)) + unit_text,
                    _num(v.get("t_extreme_s"), 4),
                    _e(", ".join(v.get("phases", [])) or "-"),
                    _e(v.get("label", "")),
                ]
            )
    if not rows:
        return '<p class="good">No violation: every limit holds in every run.</p>'
    header = ["run", "variable", "bound", "limit", "from [s]", "to [s]", "extreme", "at [s]"]
    header += ["phases", "limit label"]
    return _table(header, rows, "numbers")


def _optimum_section(c: FolderContents) -> str:
    o = c.optimum
    if o is None:
        return ""
    m = o.get("method", {})
    comp = o.get("comparison", {})
    names = list(comp)
    rows = []
    display = o.get("design_display", {})
    for name, value in o.get("design", {}).items():
        unit = o.get("design_units", {}).get(name, "")
        shown = display.get(name, {}).get("unit", unit)
        factor = _factor(unit, shown)
        lo, hi = o.get("bounds", {}).get(name, [None, None])
        unit_text = "" if shown in ("", "1") else f" [{_e(shown)}]"
        rows.append(
            [
                f"<b>{_e(name)}</b>{unit_text}",
                _sig(None if lo is None else lo * factor),
                f"<b>{_sig(value * factor)}</b>",
                _sig(None if hi is None else hi * factor),
                *(_sig(comp[n].get("design", {}).get(name, math.nan) * factor) for n in names),
            ]
        )
    rows.append(
        [
            "energy in [J]",
            "",
            f"<b>{_num(o.get('energy_in_J'))}</b>",
            "",
            *(_num(comp[n].get("energy_in_J")) for n in names),
        ]
    )
    rows.append(
        [
            "violations",
            "",
            str(len(o.get("violations", []))),
            "",
            *(_e(comp[n].get("violations", "-")) for n in names),
        ]
    )
    rows.append(
        [
            "optimum vs variant [%]",
            "",
            "",
            "",
            *(
                "-"
                if comp[n].get("optimum_change_pct") is None
                else f"{comp[n]['optimum_change_pct']:+.1f}"
                for n in names
            ),
        ]
    )
    design = _table(["", "lower", "optimum", "upper", *map(_e, names)], rows, "numbers")
    feasible = o.get("feasible")
    status = (
        '<span class="good">feasible: every limit holds</span>'
        if feasible
        else '<span class="bad">not feasible: no design without violations was found</span>'
    )
    active = o.get("active_constraints", [])
    cons_rows = [
        [
            _e(name),
            _sig(v.get("value")),
            '<span class="bad">active</span>' if v.get("active") else "",
        ]
        for name, v in o.get("constraints", {}).items()
    ]
    objective = o.get("objective", {})
    coords = ", ".join(f"{k}: {v}" for k, v in m.get("coordinates", {}).items())
    facts = [
        (
            "objective",
            f"minimize {_e(objective.get('figure', ''))} [{_e(objective.get('unit', ''))}]",
        ),
        ("status", status),
        ("method", f"{_e(m.get('name', ''))}: {_e(m.get('description', ''))}"),
        (
            "starts",
            f"{_e(m.get('starts', ''))} Latin-hypercube starts (seed {_e(m.get('seed', ''))}), "
            f"normalized coordinates ({_e(coords)})",
        ),
        (
            "evaluations",
            f"{_e(o.get('evaluations', ''))} simulations ({_e(o.get('failed_evaluations', 0))} "
            f"failed), best at evaluation {_e(o.get('best_evaluation', ''))}; "
            f"{_num(o.get('seconds'))} s in all",
        ),
        ("active constraints", _e(", ".join(active) or "none")),
        ("base variant", _e(o.get("base_variant", ""))),
    ]
    facts_html = "".join(f"<tr><th>{k}</th><td>{v}</td></tr>" for k, v in facts)
    return (
        '<section id="optimum"><h2>Optimum</h2>'
        f'<table class="facts">{facts_html}</table>'
        f"<h3>Design against the variants</h3>{design}"
        "<h3>Constraints at the optimum</h3>"
        '<p class="note">Normalized: the worst excess over the cycle divided by the '
        "variable's scale; &le; 0 holds.</p>"
        f"{_table(['constraint', 'value', ''], cons_rows, 'numbers')}</section>"
    )


def _sweep_table(c: FolderContents) -> str:
    t = c.sweep
    params, energy = _sweep_columns(c)
    if t is None or energy is None or "feasible" not in t.columns:
        return ""
    best = t[t["feasible"].astype(bool)].sort_values(energy).head(10)
    if best.empty:
        return '<p class="bad">No feasible variant in the sweep.</p>'
    header = ["variant", *map(_e, params), "energy in [J]"]
    rows = [
        [_e(r.get("variant_id", i)), *(_sig(r[p]) for p in params), _num(r[energy])]
        for i, r in best.iterrows()
    ]
    return "<h3>Best feasible variants</h3>" + _table(header, rows, "numbers")


# -- the page --------------------------------------------------------------------------

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0;
       color: #222; background: #fafafa; }
header { background: #24364b; color: #fff; padding: 18px 32px; }
header h1 { margin: 0 0 6px 0; font-size: 22px; }
header p { margin: 2px 0; font-size: 13px; color: #d6dde6; }
nav { padding: 8px 32px; background: #e8edf2; font-size: 14px; }
nav a { margin-right: 18px; color: #24364b; text-decoration: none; }
main { padding: 8px 32px 40px 32px; max-width: 1280px; }
section { background: #fff; border: 1px solid #e1e4e8; border-radius: 6px;
          padding: 12px 20px; margin: 18px 0; }
h2 { font-size: 18px; margin: 6px 0 10px 0; }
h3 { font-size: 15px; margin: 14px 0 6px 0; }
table { border-collapse: collapse; font-size: 13px; margin: 6px 0; }
th, td { border-bottom: 1px solid #e6e6e6; padding: 4px 10px; text-align: left; }
thead th { background: #f1f3f5; }
table.numbers td { text-align: right; font-variant-numeric: tabular-nums; }
table.numbers td:first-child { text-align: left; }
table.facts th { width: 170px; vertical-align: top; background: none; }
.good { color: #1a7f37; font-weight: 600; }
.bad { color: #c62828; font-weight: 600; }
.plot { width: 100%; min-height: 420px; }
.note { font-size: 12px; color: #666; }
label { font-size: 14px; margin-right: 8px; }
select { font-size: 14px; padding: 2px 4px; }
#js-errors { color: #c62828; white-space: pre-wrap; }
"""

_SCRIPT = """
(function () {
  var errors = [];
  window.addEventListener("error", function (ev) {
    errors.push(String(ev.message));
    var box = document.getElementById("js-errors");
    if (box) { box.textContent = "JavaScript error: " + errors.join("; "); }
  });
  var figures = JSON.parse(document.getElementById("figures-data").textContent);
  var series = JSON.parse(document.getElementById("series-data").textContent);
  var config = {"responsive": true, "displaylogo": false};
  var drawn = 0;
  figures.forEach(function (f) {
    Plotly.newPlot(f.id, f.figure.data, f.figure.layout, config);
    drawn += 1;
  });
  function unitOf(name) {
    var u = series.units[name] || "";
    return (u && u !== "1") ? " [" + u + "]" : "";
  }
  function drawSeries(name) {
    var traces = series.runs.filter(function (r) { return name in r.columns; })
      .map(function (r, k) {
        return {x: r.time, y: r.columns[name], mode: "lines", name: r.name,
                line: {color: series.colors[k % series.colors.length], width: 1.6}};
      });
    var layout = {title: {text: name + unitOf(name) + " over time", font: {size: 15}},
                  template: undefined, margin: {l: 70, r: 30, t: 50, b: 50}, height: 440,
                  xaxis: {title: {text: "time [s]"}, gridcolor: "#eee"},
                  yaxis: {title: {text: name + unitOf(name)}, gridcolor: "#eee"},
                  plot_bgcolor: "#fff", legend: {orientation: "h", y: -0.18}};
    var shapes = [], notes = [];
    (series.bounds[name] || []).forEach(function (b) {
      var k = series.runs.map(function (r) { return r.name; }).indexOf(b.runs[0]);
      var color = (k >= 0 && b.runs.length < series.runs.length) ?
        series.colors[k % series.colors.length] : "#c62828";
      shapes.push({type: "line", xref: "paper", x0: 0, x1: 1, y0: b.value, y1: b.value,
                   line: {color: color, width: 1, dash: "dash"}});
      notes.push({xref: "paper", x: 1, xanchor: "left", y: b.value, showarrow: false,
                  text: b.label,
                  font: {size: 9, color: color}});
    });
    layout.shapes = shapes;
    layout.annotations = notes;
    layout.margin.r = notes.length ? 110 : 30;
    Plotly.react("series-plot", traces, layout, config);
  }
  var select = document.getElementById("series-select");
  var wanted = decodeURIComponent((location.hash.match(/var=([^&]+)/) || [])[1] || "");
  if (select && series.names.indexOf(wanted) >= 0) { select.value = wanted; }
  if (select && series.names.length) {
    select.addEventListener("change", function () { drawSeries(select.value); });
    drawSeries(select.value);
    drawn += 1;
  }
  document.body.setAttribute("data-plots", String(drawn));
  document.body.setAttribute("data-ready", errors.length ? "error" : "yes");
})();
"""


def _safe_json(data: Any) -> str:
    """JSON for a ``<script type="application/json">`` element: no ``</`` inside."""
    text = json.dumps(data, allow_nan=False, separators=(",", ":"))
    return text.replace("</", "<\\/").replace("<!--", "<\\!--")


@dataclass
class _Page:
    """Sections and figures of the page being built (a working object)."""

    sections: list[tuple[str, str, str]] = field(default_factory=list)  # id, title, html
    figures: list[tuple[str, Any]] = field(default_factory=list)  # element id, figure

    def section(self, sid: str, title: str, body: str) -> None:
        self.sections.append(
            (sid, title, f'<section id="{sid}"><h2>{_e(title)}</h2>{body}</section>')
        )

    def plot(self, pid: str, fig: Any) -> str:
        self.figures.append((pid, fig))
        return f'<div id="{pid}" class="plot"></div>'


def _series_section(page: _Page, c: FolderContents, payload: Mapping[str, Any]) -> None:
    units = payload["units"]

    def option(n: str) -> str:
        selected = " selected" if n == payload["initial"] else ""
        unit = units.get(n, "")
        shown = f" [{unit}]" if unit not in ("", "1") else ""
        return f'<option value="{_e(n)}"{selected}>{_e(n + shown)}</option>'

    options = "".join(option(n) for n in payload["names"])
    runs_text = ", ".join(s.run for s in c.series)
    page.section(
        "series",
        "Time series",
        '<label for="series-select">variable</label>'
        f'<select id="series-select">{options}</select>'
        f'<span class="note"> runs: {_e(runs_text)}; dashed: the limits of the case</span>'
        '<div id="series-plot" class="plot"></div>',
    )


def _energy_section(page: _Page, c: FolderContents) -> None:
    energy = _energy_figure(c)
    if energy is None:
        return
    body = page.plot("energy-plot", energy)
    balance = _balance_figure(c)
    if balance is not None:
        body += page.plot("balance-plot", balance)
    page.section("energies", "Energies", body)


def _sweep_section(page: _Page, c: FolderContents) -> None:
    m = c.sweep_manifest or {}
    facts = f"<p>{len(c.sweep)} variants; method {_e(m.get('method', '?'))}"
    if m.get("method") not in (None, "grid"):
        facts += f", seed {_e(m.get('seed'))}"
    if m.get("base_variant"):
        facts += f"; base variant {_e(m.get('base_variant'))}"
    body = facts + "</p>"
    for k, fig in enumerate(_sweep_figures(c)):
        body += page.plot(f"sweep-plot-{k}", fig)
    page.section("sweep", "Sweep", body + _sweep_table(c))


def _pareto_section(page: _Page, c: FolderContents) -> None:
    fig = _pareto_figure(c)
    if fig is None:
        return
    axes = _pareto_axes(c)
    front = (c.pareto or {}).get("front", [])
    rows = [[_sig(q["x"] * axes[0][2]), _sig(q["y"] * axes[1][2])] for q in front]
    header = [_e(n) + (f" [{_e(u)}]" if u not in ("", "1") else "") for n, u, _ in axes]
    body = page.plot("pareto-plot", fig)
    page.section(
        "pareto",
        "Pareto front",
        body + "<h3>Designs on the front</h3>" + _table(header, rows, "numbers"),
    )


def _empty_series() -> dict[str, Any]:
    return {"names": [], "units": {}, "runs": [], "initial": "", "colors": _COLORS, "bounds": {}}


def build_report(contents: FolderContents) -> str:
    """The HTML page (a string) for ``contents``."""
    from plotly.offline import get_plotlyjs

    c = contents
    page = _Page()
    if c.optimum is not None:
        page.sections.append(("optimum", "Optimum", _optimum_section(c)))
    if c.runs:
        page.section("runs", "Runs", _runs_table(c))
    payload = _series_payload(c) if c.series else _empty_series()
    if c.series:
        _series_section(page, c, payload)
    _energy_section(page, c)
    if c.sweep is not None:
        _sweep_section(page, c)
    _pareto_section(page, c)
    if c.runs:
        page.section("violations", "Violations", _violations_table(c))

    fig_data = [{"id": pid, "figure": json.loads(_fig_json(fig))} for pid, fig in page.figures]
    nav = "".join(f'<a href="#{sid}">{_e(title)}</a>' for sid, title, _ in page.sections)
    now = _dt.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    notes = "".join(f'<p class="note">{_e(n)}</p>' for n in c.notes)
    units = "the case's display units where it names one" if c.display_units else "SI units"
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{_e(c.title)} - backsim report</title><style>{_CSS}</style>"
        f'<script type="text/javascript">{get_plotlyjs()}</script></head><body>'
        f"<header><h1>{_e(c.title)}</h1>"
        f"<p>case {_e(c.case or '-')} &middot; folder {_e(c.folder)} &middot; "
        f"{_e(', '.join(c.kinds))}</p>"
        f"<p>backsim {_e(__version__)} &middot; report written {_e(now)} &middot; "
        f"values in {units}</p></header>"
        f'<nav>{nav}</nav><main>{notes}<div id="js-errors"></div>'
        + "".join(body for _, _, body in page.sections)
        + "</main>"
        f'<script type="application/json" id="figures-data">{_safe_json(fig_data)}</script>'
        f'<script type="application/json" id="series-data">{_safe_json(payload)}</script>'
        f"<script>{_SCRIPT}</script></body></html>\n"
    )


def write_report(folder: str | Path) -> Path:
    """Build the page for ``folder`` and write ``folder/report.html`` atomically."""
    from backsim.io import atomic_write

    folder = Path(folder)
    text = build_report(read_folder(folder))
    return atomic_write(folder / "report.html", lambda tmp: tmp.write_text(text, encoding="utf-8"))


# -- command line ----------------------------------------------------------------------


def register(subparsers: Any) -> None:
    """Add the ``report`` command to the ``backsim`` command line."""
    p = subparsers.add_parser(
        "report",
        help="one self-contained HTML page for an output folder",
        description="Build DIR/report.html from what the folder holds (the output of "
        "run, compare, sweep or optimize): interactive plots of the time series with a "
        "selector for any variable, energies per phase, the sweep, the Pareto front and "
        "the violations. The page works offline (plotly's JavaScript is inlined).",
    )
    p.add_argument("folder", type=Path, metavar="DIR", help="an output folder of backsim")
    p.add_argument("--open", action="store_true", help="open the page in a web browser")
    p.set_defaults(command=_command)


def _command(args: argparse.Namespace) -> int:
    from backsim.studies.case import CaseError

    try:
        path = write_report(args.folder)
    except FileNotFoundError as err:
        raise CaseError(
            args.folder,
            "DIR",
            str(err).split(": ", 1)[-1],
            "an output folder of backsim run, compare, sweep or optimize",
        ) from None
    except FolderError as err:
        raise CaseError(
            err.path,
            "",
            err.problem,
            "a file as backsim writes it: run the "
            "command that wrote the folder again, or remove the file",
        ) from None
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as err:
        # Valid JSON of another shape (edited by hand, or not written by backsim).
        raise CaseError(
            args.folder,
            "DIR",
            f"its JSON files do not have the shape backsim writes ({type(err).__name__}: "
            f"{' '.join(str(err).split())[:200]})",
            "an output folder written by backsim run, compare, sweep or optimize",
        ) from None
    print(path)
    if args.open:
        import webbrowser

        webbrowser.open(path.resolve().as_uri())
    return 0
