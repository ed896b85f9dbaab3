"""The figure of a closed-loop run: ``NAME/tracking.png``.

Three stacked axes over the cycle: the tracked output and its reference, the tracking
error, and the command the controller demands beside what the actuator gives (with the
actuator's range dashed). Values in the case's display units; matplotlib objects only
(no pyplot state), as :mod:`backsim.studies.figures`.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from backsim.studies.case import Case, ControlSpec
from backsim.studies.figures import phase_lines, shown
from backsim.studies.track.loop import LoopSignals
from backsim.studies.track.runs import LoopRun

__all__ = ["tracking_figure"]


def tracking_figure(
    loop: LoopRun, signals: LoopSignals, case: Case, control: ControlSpec
) -> Figure:
    """The output against its reference, the tracking error and the command of ``loop``."""
    res = loop.run.result
    y, u = control.output, control.input
    fig = Figure(figsize=(8.0, 7.5), layout="constrained")
    ax_y, ax_e, ax_u = fig.subplots(3, 1, sharex=True)
    fig.suptitle(f"{loop.run.variant.label}: tracking of {y}", fontsize=11)
    y_unit, u_unit = case.display_unit(y), case.display_unit(u)

    ax_y.plot(res.time, shown(case, y, res[signals.setpoint]), lw=1.0, ls="--", label="reference")
    ax_y.plot(res.time, shown(case, y, res[signals.output]), lw=1.2, label=y)
    ax_y.set_ylabel(f"{y} [{y_unit}]")
    ax_y.legend(fontsize=8, frameon=False)

    error = res[signals.output] - res[signals.setpoint]
    ax_e.plot(res.time, shown(case, y, error), lw=1.0, color="tab:red")
    ax_e.set_ylabel(f"{y} - reference [{y_unit}]")

    ax_u.plot(res.time, shown(case, u, res[signals.demand]), lw=1.0, ls="--", label="demanded")
    ax_u.plot(res.time, shown(case, u, res[signals.command]), lw=1.2, label="actuator")
    for limit in (control.lower, control.upper):
        if limit is not None:
            ax_u.axhline(float(shown(case, u, limit)), color="tab:red", lw=0.8, ls="--")
    ax_u.set_ylabel(f"{u} [{u_unit}]")
    ax_u.set_xlabel("time [s]")
    ax_u.legend(fontsize=8, frameon=False)

    for k, ax in enumerate((ax_y, ax_e, ax_u)):
        phase_lines(ax, case, labels=k == 0)
        ax.grid(alpha=0.3)
    ax_u.set_xlim(float(np.min(res.time)), float(np.max(res.time)))
    return fig
