"""The page's plotly figures: energies per phase, the energy balance, the sweep and
the Pareto front. Each function returns a ``plotly.graph_objects.Figure`` (or None
when the folder holds nothing to draw); only SVG traces are used (no WebGL), so the
page renders in any browser, headless ones included.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from backsim.studies.report.presentation import COLORS, pareto_axes, sweep_columns, unit_suffix
from backsim.studies.report.reading import FolderContents

__all__ = [
    "balance_figure",
    "energy_figure",
    "figure_json",
    "pareto_figure",
    "sweep_figures",
]

#: The colours of the energy classes of feasible designs, lowest energy first.
ENERGY_SHADES = ("#1a9850", "#91cf60", "#fee08b", "#fc8d59", "#d73027")


def _layout(title: str, **more: Any) -> dict[str, Any]:
    """The layout every figure shares, with ``more`` on top."""
    layout: dict[str, Any] = {
        "title": {"text": title, "font": {"size": 15}},
        "margin": {"l": 70, "r": 30, "t": 50, "b": 60},
        "template": "plotly_white",
        "legend": {"orientation": "h", "y": -0.2},
        "height": 420,
    }
    layout.update(more)
    return layout


def figure_json(fig: Any) -> str:
    """``fig`` as plotly's JSON (validated), for the page's script."""
    import plotly.io as pio

    return pio.to_json(fig, validate=True, pretty=False, engine="json")


def energy_figure(c: FolderContents) -> Any | None:
    """Energy in [J] per phase and in total, one bar per run."""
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
            marker_color=COLORS[k % len(COLORS)],
            text=[f"{v:.0f}" if isinstance(v, (int, float)) else "" for v in values],
            textposition="outside",
            hovertemplate=f"{run}<br>%{{x}}: %{{y:.1f}} J<extra></extra>",
        )
    fig.update_layout(
        **_layout("Energy drawn per phase", barmode="group", yaxis_title="energy in [J]")
    )
    return fig


def balance_figure(c: FolderContents) -> Any | None:
    """Where the energy drawn goes [J]: mechanical out and losses by kind, stacked per run."""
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


# -- the sweep -------------------------------------------------------------------------


def sweep_figures(c: FolderContents) -> list[Any]:
    """The energy drawn against each swept parameter (feasible / not), and the designs
    in parallel coordinates; none for an empty sweep or one without an energy column."""
    t = c.sweep
    if t is None or len(t) == 0:
        return []
    params, energy = sweep_columns(c)
    if not params or energy is None:
        return []
    ok = t["ok"].astype(bool) if "ok" in t.columns else np.ones(len(t), dtype=bool)
    feas = t["feasible"].astype(bool) if "feasible" in t.columns else ok
    figs = [_scatter_figure(t, params, energy, ok, feas)]
    parallel = _parallel_figure(t, params, energy, ok, feas)
    if parallel is not None:
        figs.append(parallel)
    return figs


def _scatter_figure(t: Any, params: list[str], energy: str, ok: Any, feas: Any) -> Any:
    """Energy in [J] against each parameter, one panel per parameter, shared y axis."""
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=1, cols=len(params), shared_yaxes=True, horizontal_spacing=0.04)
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
    return fig


def _energy_classes(fe: np.ndarray, e: np.ndarray) -> list[tuple[str, np.ndarray, str, float]]:
    """(label, mask, colour, line width) of the designs that break a limit and of the
    feasible ones in five classes of energy ``e`` [J] (quintiles)."""
    classes: list[tuple[str, np.ndarray, str, float]] = [("breaks a limit", ~fe, "#bbbbbb", 1.0)]
    if fe.any():
        edges = np.quantile(e[fe], [0, 0.2, 0.4, 0.6, 0.8, 1.0])
        for k, shade in enumerate(ENERGY_SHADES):
            upper = e <= edges[k + 1] if k == 4 else e < edges[k + 1]
            mask = fe & (e >= edges[k]) & upper
            label = f"feasible, {edges[k]:.0f}-{edges[k + 1]:.0f} J"
            classes.append((label, mask, shade, 1.6))
    return classes


def _parallel_figure(t: Any, params: list[str], energy: str, ok: Any, feas: Any) -> Any | None:
    """The designs that ran in parallel coordinates (each axis from its min to its max),
    as SVG lines coloured by energy class; None with fewer than two axes or no run."""
    import plotly.graph_objects as go

    axes = [*params, energy] + (["violations"] if "violations" in t.columns else [])
    data = t[ok]
    if not len(data) or len(axes) < 2:
        return None
    values = data[axes].apply(lambda s: s.astype(float)).to_numpy()
    lo, hi = np.nanmin(values, axis=0), np.nanmax(values, axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    norm = (values - lo) / span
    pc = go.Figure()
    classes = _energy_classes(feas[ok].to_numpy(), data[energy].to_numpy(dtype=float))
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
    return pc


# -- the Pareto front ------------------------------------------------------------------


def pareto_figure(c: FolderContents) -> Any | None:
    """Every design evaluated and the Pareto front, in display units; None without a
    ``pareto.json``."""
    import plotly.graph_objects as go

    p = c.pareto
    if not p:
        return None
    x, y = p.get("x", {}), p.get("y", {})
    (xname, xunit, fx), (yname, yunit, fy) = pareto_axes(c)
    fig = go.Figure()
    pts, front = p.get("points", []), p.get("front", [])
    for points, mode, label, style in (
        (pts, "markers", "designs", {"marker": {"color": "#aaaaaa", "size": 6}}),
        (
            front,
            "lines+markers",
            "Pareto front",
            {"marker": {"color": "#d62728", "size": 8}, "line": {"color": "#d62728"}},
        ),
    ):
        fig.add_scatter(
            x=[q["x"] * fx for q in points],
            y=[q["y"] * fy for q in points],
            mode=mode,
            name=f"{label} ({len(points)})",
            **style,
        )
    fig.update_layout(
        **_layout(
            f"Pareto front: {yname} ({y.get('goal', 'minimize')}) against {xname} "
            f"({x.get('goal', 'minimize')})",
            xaxis_title=xname + unit_suffix(xunit),
            yaxis_title=yname + unit_suffix(yunit),
        )
    )
    return fig
