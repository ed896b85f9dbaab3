"""Figures of a study (matplotlib, no GUI): each function returns a Figure to save.

- :func:`duty_cycle_figure`: the prescribed signals over time with their unfiltered
  references (paper Fig. 8: position, velocity, load);
- :func:`drive_figure`: what a variant's drive does over the cycle on stacked axes: a
  hydraulic drive's valve opening and chamber pressures (paper Figs. 9 and 10), the
  freed inputs, the limited variables with their bounds, and the cumulated energies;
  :func:`variant_figures` names the files (``valve.png`` where the case names a valve or
  pressures, else ``drive.png``);
- :func:`friction_figure`: friction force over velocity as the model computes it (Fig. 6),
  from a velocity sweep of the case's model (:func:`friction_curve`);
- :func:`comparison_figure`: the variants side by side.

Which variables each panel shows comes from the case's ``[figures]``, or, where it
leaves a key out, from the model (:class:`~backsim.studies.case.FigureSpec`). Values are
shown in the case's display units (``report.display_units``: bar, %, kN...).
The functions build :class:`matplotlib.figure.Figure` objects directly (no pyplot state),
so they work without a display.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from backsim.library.signals import Constant, Expression
from backsim.model.model import Model
from backsim.simulate import build
from backsim.studies.case import Case, CaseError, convert
from backsim.studies.evaluate import CompareOutcome, VariantRun

__all__ = [
    "FrictionCurve",
    "comparison_figure",
    "drive_figure",
    "duty_cycle_figure",
    "friction_curve",
    "friction_figure",
    "phase_lines",
    "shown",
    "stacked_bars",
    "variant_figures",
]

_WIDTH = 8.0  # in
_PANEL = 2.4  # in per stacked axis


def shown(case: Case, name: str, values: np.ndarray | float) -> np.ndarray:
    """``values`` of variable ``name`` converted to its display unit."""
    scale = convert(1.0, case.unit(name), case.display_unit(name))
    return np.asarray(values, dtype=float) * scale


def _axis_label(case: Case, names: Sequence[str]) -> str:
    units = {case.display_unit(n) for n in names}
    unit = units.pop() if len(units) == 1 else "mixed"
    return f"{', '.join(names)} [{unit}]"


def phase_lines(ax: Axes, case: Case, *, labels: bool) -> None:
    """Phase boundaries as dotted lines; phase names along the top of ``ax``."""
    for i, p in enumerate(case.phases):
        if i > 0 or p.start > case.simulation.t_start:
            ax.axvline(p.start, color="0.6", lw=0.8, ls=":")
        if labels:
            ax.text(
                0.5 * (p.start + p.end),
                1.02,
                p.label or p.name,
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="bottom",
                fontsize=8,
                color="0.35",
            )


def _bounds(ax: Axes, run: VariantRun, case: Case, name: str) -> None:
    """Draw the bounds the study checked on variable ``name`` as dashed lines."""
    for b in run.bounds:
        if b.variable == name:
            y = float(shown(case, name, b.limit))
            ax.axhline(y, color="tab:red", lw=0.8, ls="--", alpha=0.7)
            text = b.parameter or f"{y:g} {case.display_unit(name)}"
            ax.text(
                1.0,
                y,
                f" {text}",
                transform=ax.get_yaxis_transform(),
                color="tab:red",
                fontsize=7,
                va="center",
                ha="left",
            )


def _stacked(n: int, title: str) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(_WIDTH, 0.8 + _PANEL * n), layout="constrained")
    axes = list(np.atleast_1d(fig.subplots(n, 1, sharex=True)))
    fig.suptitle(title, fontsize=11)
    return fig, axes


def duty_cycle_figure(run: VariantRun, case: Case) -> Figure:
    """Each variable of ``figures.duty_cycle`` over time; a prescribed one together with
    its reference before the filter (dashed)."""
    names = case.figures.duty_cycle
    fig, axes = _stacked(len(names), f"Duty cycle ({run.variant.label})")
    t = run.result.time
    refs = {s.variable: s for s in case.duty_cycle}
    for i, (ax, name) in enumerate(zip(axes, names, strict=True)):
        ax.plot(t, shown(case, name, run.result[name]), lw=1.4, label=name)
        sig = refs.get(name)
        if sig is not None and sig.filter is not None:
            raw = sig.raw_signal().evaluate(t)
            ax.plot(
                t,
                shown(case, name, raw),
                lw=0.9,
                ls="--",
                color="0.45",
                label=f"{sig.label} (before filter)",
            )
            ax.legend(loc="best", fontsize=8, frameon=False)
        ax.set_ylabel(_axis_label(case, [name]))
        ax.grid(alpha=0.3)
        phase_lines(ax, case, labels=i == 0)
    axes[-1].set_xlabel("time [s]")
    return fig


def variant_figures(run: VariantRun, case: Case) -> list[tuple[str, Figure]]:
    """The figures of one variant, each with its file name: ``duty_cycle.png`` (if the
    case shows duty-cycle variables) and the :func:`drive_figure`, ``valve.png`` for a
    case that names a valve or pressures, else ``drive.png``."""
    figures = []
    if case.figures.duty_cycle:
        figures.append(("duty_cycle.png", duty_cycle_figure(run, case)))
    name = "valve.png" if case.figures.hydraulic else "drive.png"
    figures.append((name, drive_figure(run, case)))
    return figures


#: The words of each kind of panel in a figure's title.
_PANEL_WORDS = {
    "valve": "valve",
    "pressures": "pressures",
    "input": "freed inputs",
    "limited": "limited variables",
    "energies": "energies",
}


def drive_figure(run: VariantRun, case: Case) -> Figure:
    """What the drive does over the cycle, one stacked axis per panel the case's
    ``[figures]`` gives (or the model's defaults): the valve opening and the pressures
    (with their bounds), each freed input, each limited variable with its bounds as
    dashed red lines, and the cumulated energies."""
    spec = case.figures
    panels: list[tuple[str, tuple[str, ...]]] = []
    if spec.valve:
        panels.append(("valve", (spec.valve,)))
    if spec.pressures:
        panels.append(("pressures", spec.pressures))
    panels += [("input", (name,)) for name in spec.inputs]
    panels += [("limited", (name,)) for name in spec.limited]
    if spec.energies:
        panels.append(("energies", ()))
    kinds = dict.fromkeys(_PANEL_WORDS[kind] for kind, _ in panels) or {"energies": None}
    title = ", ".join(kinds).capitalize()
    fig, axes = _stacked(max(1, len(panels)), f"{title} ({run.variant.label})")
    res, t = run.result, run.result.time
    for i, (ax, (kind, names)) in enumerate(zip(axes, panels, strict=False)):
        if kind == "energies":
            unit = case.display_unit(spec.energies[0][0])
            for parts in spec.energies:
                total = sum(np.asarray(res[p], dtype=float) for p in parts)
                ax.plot(t, shown(case, parts[0], total), lw=1.2, label=" + ".join(parts))
            ax.set_ylabel(f"cumulated energy [{unit}]")
        else:
            for name in names:
                ax.plot(t, shown(case, name, res[name]), lw=1.2, label=name)
            _bounds(ax, run, case, names[0])
            ax.set_ylabel(_axis_label(case, names))
            if kind in ("input", "limited"):
                ax.set_title(_panel_title(case, kind, names[0]), fontsize=9, loc="left")
        ax.legend(loc="best", fontsize=8, frameon=False)
        ax.grid(alpha=0.3)
        phase_lines(ax, case, labels=i == 0)
    axes[-1].set_xlabel("time [s]")
    return fig


def _panel_title(case: Case, kind: str, name: str) -> str:
    """``freed input: u``, ``limited: i (current limit)``: the label of the case's
    limit on ``name``, else the model's description of it."""
    label = next((lim.label for lim in case.limits if lim.variable == name and lim.label), "")
    text = label or case.model.variables[name].description
    head = "freed input" if kind == "input" else "limited"
    return f"{head}: {name}" + (f" ({text})" if text else "")


# -- friction curve --------------------------------------------------------------------


@dataclass(frozen=True)
class FrictionCurve:
    """Friction force [``force_unit``] over velocity [``velocity_unit``], as computed by
    the model's own equations in a backward simulation with a prescribed velocity sweep."""

    velocity: np.ndarray
    force: np.ndarray
    velocity_name: str
    force_name: str
    velocity_unit: str
    force_unit: str
    variant: str
    simulate_s: float


#: Shape of the sweep: v(t) = -v_max*sinh(a*(2t/T - 1))/sinh(a), slow near v = 0.
_SWEEP_SHAPE = 4.0


def friction_curve(case: Case, variant: str | None = None) -> FrictionCurve:
    """Sweep the case's friction velocity from ``+v_max`` to ``-v_max`` and record the
    friction force: a backward simulation of the case's model in which the velocity is
    prescribed instead of the duty cycle's outputs, and every prescribed input (a load)
    is held at its initial value. Raises CaseError if the case has no
    ``[figures.friction]`` entry; SimulationError/BuildError if the sweep fails."""
    sweep = case.figures.friction
    if sweep is None:
        raise CaseError(
            case.path, "figures.friction", "no friction entry", "a [figures.friction] table"
        )
    v = case.baseline if variant is None else case.variant(variant)
    t_start = case.simulation.t_start
    model = Model(case.model.factory())
    for sig in case.duty_cycle:
        is_input = case.model.variables[sig.variable].causality == "input"
        if is_input and sig.variable != sweep.velocity:
            held = float(sig.signal().evaluate(np.array([t_start]))[0])
            model = model.prescribe(sig.variable, Constant(held))
    v_max, T, a = sweep.v_max, sweep.duration, _SWEEP_SHAPE

    def velocity(t: ca.SX) -> ca.SX:
        return -v_max * ca.sinh(a * (2.0 * (t - t_start) / T - 1.0)) / math.sinh(a)

    model = model.prescribe(
        sweep.velocity, Expression(velocity, f"a velocity sweep over +-{v_max:g}")
    )
    s = case.simulation
    tic = time.perf_counter()
    sim = build(
        model,
        t_start + T,
        t_start=t_start,
        init=s.init,
        n_points=sweep.points,
        rtol=s.rtol,
        atol=s.atol,
    )
    result = sim.run(dict(v.parameters))
    return FrictionCurve(
        velocity=np.asarray(result[sweep.velocity]),
        force=np.asarray(result[sweep.force]),
        velocity_name=sweep.velocity,
        force_name=sweep.force,
        velocity_unit=case.unit(sweep.velocity),
        force_unit=case.unit(sweep.force),
        variant=v.name,
        simulate_s=time.perf_counter() - tic,
    )


def friction_figure(curve: FrictionCurve, case: Case) -> Figure:
    """Friction force over velocity, from the model's equations (paper Fig. 6)."""
    fig = Figure(figsize=(6.0, 4.2), layout="constrained")
    ax = fig.subplots()
    v = shown(case, curve.velocity_name, curve.velocity)
    f = shown(case, curve.force_name, curve.force)
    ax.plot(v, f, lw=1.4)
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.axvline(0.0, color="0.6", lw=0.6)
    ax.set_xlabel(_axis_label(case, [curve.velocity_name]))
    ax.set_ylabel(_axis_label(case, [curve.force_name]))
    ax.set_title(
        f"Friction {curve.force_name}({curve.velocity_name}) as the model computes it", fontsize=10
    )
    ax.grid(alpha=0.3)
    return fig


def stacked_bars(
    ax: Axes, x: np.ndarray, layers: Sequence[tuple[str, np.ndarray]], width: float
) -> np.ndarray:
    """Bars of ``layers`` (label, heights) stacked at ``x``: positive heights upwards from
    0, negative ones downwards, a missing one (NaN) as 0. Returns the tops of the
    positive stacks."""
    pos = np.zeros(len(x))
    neg = np.zeros(len(x))
    # tab20 without its greys (the bars of energy drawn are grey): a colour of its own
    # for up to 18 layers, the dark shades first (the default cycle repeats after 10).
    tab20 = matplotlib.colormaps["tab20"]
    order = [k for k in (*range(0, 20, 2), *range(1, 20, 2)) if k not in (14, 15)]
    colors = [tab20(k) for k in order]
    for k, (label, heights) in enumerate(layers):
        h = np.nan_to_num(np.asarray(heights, dtype=float))
        color = colors[k % len(colors)]
        ax.bar(x, h, width, bottom=np.where(h >= 0, pos, neg), label=label, color=color)
        pos += np.where(h >= 0, h, 0.0)
        neg += np.where(h < 0, h, 0.0)
    return pos


def comparison_figure(study: CompareOutcome) -> Figure:
    """Variants side by side: cumulated energy drawn over time, energy drawn per phase,
    and where the energy goes (mechanical work, losses by kind and the energy
    regenerated, where the case names it)."""
    case = study.case
    e_in = case.report.energy_in
    unit = case.display_unit(e_in)
    fig = Figure(figsize=(15.0, 4.8), layout="constrained")
    ax_t, ax_p, ax_b = fig.subplots(1, 3)
    names = [r.variant.label for r in study.runs]

    for r in study.runs:
        ax_t.plot(r.result.time, shown(case, e_in, r.result[e_in]), lw=1.4, label=r.variant.label)
    phase_lines(ax_t, case, labels=True)
    ax_t.set_xlabel("time [s]")
    ax_t.set_ylabel(f"{e_in} (cumulated) [{unit}]")
    ax_t.legend(fontsize=8, frameon=False)
    ax_t.grid(alpha=0.3)

    groups = [*(p.name for p in case.phases), "total"]
    width = 0.8 / max(1, len(study.runs))
    x = np.arange(len(groups))
    for k, r in enumerate(study.runs):
        vals = [r.phases[g].energy_in for g in groups[:-1]] + [r.total.energy_in]
        bars = ax_p.bar(
            x + (k - (len(study.runs) - 1) / 2) * width,
            shown(case, e_in, np.array(vals)),
            width,
            label=r.variant.label,
        )
        ax_p.bar_label(bars, fmt="%.0f", fontsize=7)
    ax_p.set_xticks(x, [next((p.label for p in case.phases if p.name == g), g) for g in groups])
    ax_p.set_ylabel(f"energy drawn [{unit}]")
    ax_p.legend(fontsize=8, frameon=False)
    ax_p.grid(alpha=0.3, axis="y")

    runs = study.runs
    layers: list[tuple[str, list[float]]] = []
    if case.report.energy_mech:
        layers.append(("mechanical", [r.total.energy_out or 0.0 for r in runs]))
    layers += [(kind, [r.total.losses[kind] for r in runs]) for kind in case.report.losses]
    if case.report.regenerated:
        layers.append(("regenerated", [r.total.regenerated or 0.0 for r in runs]))
    xb = np.arange(len(runs))
    pos = stacked_bars(ax_b, xb, [(k, shown(case, e_in, np.array(v))) for k, v in layers], 0.6)
    for k, r in enumerate(study.runs):
        text = f"{float(shown(case, e_in, r.total.energy_in)):.0f} {unit}"
        if r is not study.baseline:
            text += f"\n{-study.reduction(r.name):+.1f} %"
        ax_b.text(xb[k], pos[k], text, ha="center", va="bottom", fontsize=8)
    ax_b.set_xticks(xb, names)
    ax_b.set_ylabel(f"where the energy goes [{unit}]")
    ax_b.set_ylim(top=1.15 * max(pos.max(), 1e-12))
    ax_b.legend(fontsize=7, frameon=False, ncols=2)
    ax_b.grid(alpha=0.3, axis="y")
    fig.suptitle(f"{case.title}: variants compared", fontsize=11)
    return fig
