"""A quick look at a result: variables over time, one stacked axes each (matplotlib).

The curves are the *dense* data of each variable (:meth:`Result.dense
<backsim.simulate.result.Result.dense>`: the output points plus every extreme and limit
crossing located between them), so a peak between two output points shows. The limits
of a variable are drawn as dashed lines. The figure is a
:class:`matplotlib.figure.Figure` made without pyplot (no global state, no display
needed); a notebook shows it, ``fig.savefig("run.png")`` writes it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from backsim.errors import BacksimError

if TYPE_CHECKING:
    from backsim.simulate.result import Result

__all__ = ["PlotError", "plot_result"]

_WIDTH = 8.0  # in
_PANEL = 2.2  # in per stacked axes


class PlotError(BacksimError, ValueError):
    """Nothing to plot: no variable named, and the result has no states to show."""


def _label(name: str, unit: str) -> str:
    """``"p_A [Pa]"``; a dimensionless variable ``"x_V [-]"``."""
    return f"{name} [{unit if unit not in ('', '1') else '-'}]"


def plot_result(result: Result, names: Sequence[str], *, title: str | None = None) -> Any:
    """A Figure with ``names`` of ``result`` over time [s], one axes per variable.

    Raises :class:`~backsim.simulate.inputs.UnknownNameError` (a KeyError, with close
    names) for a name the result does not hold, :class:`PlotError` for no names.
    """
    from matplotlib.figure import Figure

    if not names:
        raise PlotError("plot: name the variables to show, such as result.plot('x', 'v')")
    for name in names:
        result[name]  # a KeyError naming close names, before anything is drawn
    fig = Figure(figsize=(_WIDTH, 0.8 + _PANEL * len(names)), layout="constrained")
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, names, strict=True):
        t, y = result.dense(name)
        ax.plot(t, y, lw=1.2)
        for b in result.bounds:
            if b.variable == name:
                ax.axhline(b.limit, color="0.4", lw=0.8, ls="--")
        ax.set_ylabel(_label(name, result.unit(name)))
        ax.grid(True, lw=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title if title is not None else (result.model or ""))
    return fig
