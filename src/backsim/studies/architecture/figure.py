"""The figure of an architecture comparison (``architecture.png``).

Left, per architecture, two bars [J]: the energy drawn, and where it went: the mechanical
work delivered, the losses by kind and the energy sent back, stacked; right, the
power drawn [W] over time of each on the shared duty cycle, with the phases. Built as
a :class:`matplotlib.figure.Figure` (no pyplot state), like
:mod:`backsim.studies.figures`.
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from backsim.studies.architecture.table import Architecture, loss_column, loss_kinds
from backsim.studies.case import convert
from backsim.studies.figures import phase_lines, stacked_bars

__all__ = ["architecture_figure"]


def architecture_figure(
    architectures: Sequence[Architecture], rows: Sequence[Mapping[str, Any]]
) -> Figure:
    """Energy drawn, where it goes and what comes back, and the power drawn over time,
    of each of ``architectures`` (their table ``rows``, :mod:`.table`)."""
    fig = Figure(figsize=(15.0, 5.2), layout="constrained")
    ax_e, ax_p = fig.subplots(1, 2, width_ratios=(1.0, 1.3))
    n = len(architectures)
    x = np.arange(n)
    width = 0.8 / 2
    drawn = np.array([r["energy_in_J"] for r in rows], dtype=float)
    bars = ax_e.bar(x - width / 2, drawn, width, label="energy drawn", color="0.35")
    ax_e.bar_label(bars, fmt="%.0f", fontsize=7)
    # Where the energy drawn went: the work on the load, each loss and (on top, as in
    # the comparison figure of one case) what was sent back, so the stack is as high as
    # the bar of energy drawn.
    layers = [("mechanical out", np.array([r["energy_mech_J"] for r in rows], dtype=float))]
    layers += [
        (f"loss: {kind}", np.array([r[loss_column(kind)] for r in rows], dtype=float))
        for kind in loss_kinds(architectures)
    ]
    layers.append(("regenerated", np.array([r["regenerated_J"] for r in rows], dtype=float)))
    tops = stacked_bars(ax_e, x + width / 2, layers, width)
    ax_e.set_xticks(x, [_tick(a) for a in architectures], fontsize=8)
    highest = np.nanmax([*np.nan_to_num(drawn), *tops, 1e-12])
    ax_e.set_ylim(top=1.15 * highest)  # room for the numbers over the bars
    ax_e.set_ylabel("energy [J]")
    ax_e.set_title("energy drawn | where it went (delivered, lost, sent back)", fontsize=9)
    ax_e.legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax_e.grid(alpha=0.3, axis="y")

    for a in architectures:
        result, power = a.run.result, a.power
        if power is None or power not in result.series:
            continue
        t, p = result.dense(power)  # the output points and the located peaks
        ax_p.plot(t, convert(1.0, result.unit(power) or "W", "W") * p, lw=1.2, label=a.short_label)
    phase_lines(ax_p, architectures[0].case, labels=True)
    ax_p.axhline(0.0, color="0.6", lw=0.6)
    ax_p.set_xlabel("time [s]")
    ax_p.set_ylabel("power drawn [W] (below 0: sent back)")
    ax_p.legend(fontsize=8, frameon=False)
    ax_p.grid(alpha=0.3)
    fig.suptitle("Architectures on one duty cycle", fontsize=11)
    return fig


def _tick(a: Architecture) -> str:
    """The case's short name (its subfolder) over the variant's label, wrapped to fit
    under a bar group (the printed table says which case file each name stands for)."""
    lines = [
        *textwrap.wrap(a.folder, 18, break_on_hyphens=True),
        *textwrap.wrap(a.run.variant.label, 18),
    ]
    return "\n".join(lines)
