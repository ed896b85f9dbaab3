"""Pareto fronts: the designs no other design beats in two figures at once.

A design *dominates* another if it is at least as good in every objective and strictly
better in one; the Pareto front of a table of evaluated designs is the set of designs
that no other design of the table dominates (:func:`non_dominated`). Objectives are
minimized; a flag per objective turns it into a maximization. :func:`pareto_front`
computes the front of two columns of a table (the optimizer's evaluations, a sweep:
energy in against piston area or valve size), optionally only over the feasible rows;
:func:`pareto_figure` plots it (matplotlib, no GUI).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from backsim.errors import BacksimError
from backsim.simulate import UnknownNameError

__all__ = ["ParetoError", "ParetoFront", "non_dominated", "pareto_figure", "pareto_front"]


class ParetoError(BacksimError, ValueError):
    """Points that have no Pareto front: not a table of designs x objectives, or a
    maximize flag too many or too few."""


def non_dominated(points: Any, maximize: Sequence[bool] | None = None) -> np.ndarray:
    """A boolean mask of the rows of ``points`` (n designs x k objectives) that no other
    row dominates. Objectives are minimized unless ``maximize[j]``; rows with a NaN are
    never on the front. Equal rows do not dominate each other (both are kept)."""
    p = np.asarray(points, dtype=float)
    if p.ndim != 2:
        raise ParetoError(f"points must be a 2-d array (designs x objectives), got {p.shape}")
    flags = [False] * p.shape[1] if maximize is None else list(maximize)
    if len(flags) != p.shape[1]:
        raise ParetoError(f"{len(flags)} maximize flags for {p.shape[1]} objectives")
    sign = np.where(np.asarray(flags, dtype=bool), -1.0, 1.0)
    q = p * sign  # every objective minimized
    valid = ~np.isnan(q).any(axis=1)
    mask = valid.copy()
    idx = np.flatnonzero(valid)
    for i in idx:
        others = q[idx]
        no_worse = (others <= q[i]).all(axis=1)
        better = (others < q[i]).any(axis=1)
        if (no_worse & better).any():
            mask[i] = False
    return mask


@dataclass(frozen=True)
class ParetoFront:
    """The front of objectives ``x`` and ``y`` (column names, units) over a table:
    ``points`` holds every considered row (x, y), ``front`` the indices of the rows on
    the front (into the table), sorted by x; ``maximize`` the flag of each objective;
    ``considered`` the table indices of the rows that took part (feasible ones)."""

    x: str
    y: str
    x_unit: str
    y_unit: str
    maximize: tuple[bool, bool]
    x_values: tuple[float, ...]
    y_values: tuple[float, ...]
    considered: tuple[int, ...]
    front: tuple[int, ...]
    source: str = ""

    def front_points(self) -> list[tuple[float, float]]:
        """(x, y) of the front, sorted by x."""
        pos = {i: k for k, i in enumerate(self.considered)}
        return [(self.x_values[pos[i]], self.y_values[pos[i]]) for i in self.front]

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``pareto.json``."""
        goal = ("maximize" if m else "minimize" for m in self.maximize)
        gx, gy = goal
        return {
            "x": {"name": self.x, "unit": self.x_unit, "goal": gx},
            "y": {"name": self.y, "unit": self.y_unit, "goal": gy},
            "source": self.source,
            "points": [
                {"row": i, "x": x, "y": y}
                for i, x, y in zip(self.considered, self.x_values, self.y_values, strict=True)
            ],
            "front": [
                {"row": i, "x": x, "y": y}
                for i, (x, y) in zip(self.front, self.front_points(), strict=True)
            ],
        }


def pareto_front(
    table: Any,
    x: str,
    y: str,
    *,
    maximize: tuple[bool, bool] = (False, False),
    feasible: str | None = "feasible",
    units: Mapping[str, str] | None = None,
    source: str = "",
) -> ParetoFront:
    """The Pareto front of columns ``x`` and ``y`` of ``table`` (a pandas DataFrame or a
    mapping of column name -> values). Rows where column ``feasible`` is false (if the
    table has it; None: use every row) or where x or y is missing take no part."""
    import pandas as pd

    frame = table if isinstance(table, pd.DataFrame) else pd.DataFrame(dict(table))
    for name in (x, y):
        if name not in frame.columns:
            columns = ", ".join(map(str, frame.columns))
            raise UnknownNameError(f"no column {name!r}; the columns: {columns}")
    keep = np.ones(len(frame), dtype=bool)
    if feasible is not None and feasible in frame.columns:
        keep &= frame[feasible].fillna(False).astype(bool).to_numpy()
    xs = pd.to_numeric(frame[x], errors="coerce").to_numpy(dtype=float)
    ys = pd.to_numeric(frame[y], errors="coerce").to_numpy(dtype=float)
    keep &= np.isfinite(xs) & np.isfinite(ys)
    rows = np.flatnonzero(keep)
    mask = non_dominated(np.column_stack([xs[rows], ys[rows]]), maximize)
    on = rows[mask]
    on = on[np.lexsort((ys[on], xs[on]))]
    u = units or {}
    return ParetoFront(
        x=x,
        y=y,
        x_unit=u.get(x, ""),
        y_unit=u.get(y, ""),
        maximize=(bool(maximize[0]), bool(maximize[1])),
        x_values=tuple(float(v) for v in xs[rows]),
        y_values=tuple(float(v) for v in ys[rows]),
        considered=tuple(int(i) for i in rows),
        front=tuple(int(i) for i in on),
        source=source,
    )


def _label(name: str, unit: str, goal: bool) -> str:
    arrow = "maximized" if goal else "minimized"
    return f"{name} [{unit}] ({arrow})" if unit else f"{name} ({arrow})"


def pareto_figure(
    front: ParetoFront,
    *,
    x_scale: float = 1.0,
    y_scale: float = 1.0,
    x_unit: str | None = None,
    y_unit: str | None = None,
    title: str = "",
) -> Figure:
    """Every considered design as a grey dot, the front as a line with red markers.
    ``x_scale``/``y_scale`` multiply the values for display (in ``x_unit``/``y_unit``)."""
    fig = Figure(figsize=(7.0, 4.5), layout="constrained")
    ax = fig.add_subplot()
    xs = np.asarray(front.x_values) * x_scale
    ys = np.asarray(front.y_values) * y_scale
    ax.scatter(xs, ys, s=10, color="0.65", label=f"designs ({len(xs)})", zorder=1)
    pts = np.asarray(front.front_points(), dtype=float).reshape(-1, 2)
    ax.plot(
        pts[:, 0] * x_scale,
        pts[:, 1] * y_scale,
        "-o",
        color="tab:red",
        ms=5,
        lw=1.2,
        label=f"Pareto front ({len(pts)})",
        zorder=2,
    )
    ax.set_xlabel(
        _label(front.x, x_unit if x_unit is not None else front.x_unit, front.maximize[0])
    )
    ax.set_ylabel(
        _label(front.y, y_unit if y_unit is not None else front.y_unit, front.maximize[1])
    )
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    return fig
