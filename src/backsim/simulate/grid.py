"""The output grid, the segments between the sources' discontinuities, and the memory
the results on it will take."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from backsim.compiler.errors import BuildError
from backsim.resources import available_memory, format_bytes

__all__ = ["RESULT_BYTES_PER_VALUE", "OutputGrid", "check_result_memory", "output_grid"]

#: Most output points a run may record (memory: a few hundred bytes per point and
#: variable); a finer grid is refused before anything is allocated.
MAX_OUTPUT_POINTS = 2_000_000


@dataclass(frozen=True, eq=False)
class OutputGrid:
    """Where results are recorded, and where the integration must restart.

    ``edges`` [s] are the start, every source breakpoint inside the interval and the end:
    the integration restarts at each (a source or one of its derivatives jumps there).
    ``segments[k]`` holds the output times in ``(edges[k], edges[k + 1]]``; the start
    ``edges[0]`` is recorded by itself, and at an inner edge the values just after the
    jump are recorded too (the same time twice: left and right limit).
    """

    edges: np.ndarray
    segments: tuple[np.ndarray, ...]


def output_grid(
    t_start: float,
    t_end: float,
    breakpoints: tuple[float, ...],
    output_step: float | None = None,
    n_points: int = 501,
    output_times: tuple[float, ...] = (),
) -> OutputGrid:
    """The grid of a run over ``[t_start, t_end]`` [s]: every ``output_step`` (or
    ``n_points`` equally spaced points), and every one of ``output_times`` (such as
    phase bounds, so that values there are read, not interpolated).

    Output times within 1e-9 s of an edge are dropped (the edge is recorded instead),
    and grid times within 1e-9 s of one of ``output_times`` give way to it.
    Raises :class:`BuildError` for a non-positive step or a grid of more than
    :data:`MAX_OUTPUT_POINTS` points.
    """
    if not (np.isfinite(t_start) and np.isfinite(t_end) and t_end > t_start):
        raise BuildError(f"t_end ({t_end}) must be after t_start ({t_start})")
    span = t_end - t_start
    if output_step is not None:
        if not (np.isfinite(output_step) and output_step > 0):
            raise BuildError(f"output_step must be a positive time, got {output_step}")
        count = span / output_step
    else:
        if int(n_points) < 2:
            raise BuildError(f"n_points must be at least 2, got {n_points}")
        count = int(n_points) - 1
    if count > MAX_OUTPUT_POINTS:
        raise BuildError(
            f"the output grid would have {count:.3g} points (over {MAX_OUTPUT_POINTS:,}): "
            f"choose a larger output step than {span / count:.3g} s; the integration, the "
            "events, the limit checks and the extremes do not depend on the output step"
        )
    if output_step is not None:
        n = round(count)
        grid = t_start + output_step * np.arange(n + 1)
        grid = grid[grid <= t_end + 1e-12]
    else:
        grid = np.linspace(t_start, t_end, int(n_points))
    extra = np.clip(np.array(sorted(set(output_times)), dtype=float), t_start, t_end)
    if len(extra):
        # (an output time outside the interval is refused by the options)
        near = np.min(np.abs(grid[:, None] - extra[None, :]), axis=1) <= 1e-9
        grid = np.union1d(grid[~near], extra)
    edges = np.array([t_start, *sorted(b for b in breakpoints if t_start < b < t_end), t_end])
    segments = []
    for a, b in itertools.pairwise(edges):
        inside = grid[(grid > a + 1e-9) & (grid < b - 1e-9)]
        segments.append(np.concatenate([inside, [b]]))
    return OutputGrid(edges=edges, segments=tuple(segments))


#: Bytes a recorded value costs, all copies counted: the result's arrays, the
#: interpolation of tearing variables at output points, and a table written from it.
RESULT_BYTES_PER_VALUE = 32


def check_result_memory(grid: OutputGrid, columns: int) -> None:
    """Refuse, before anything is allocated, a run whose results would not fit in the
    memory left (output points of ``grid`` times ``columns`` recorded variables);
    raises :class:`BuildError`."""
    points = 1 + sum(len(seg) for seg in grid.segments)
    need = points * max(columns, 1) * RESULT_BYTES_PER_VALUE
    avail = available_memory()
    if avail is not None and need > avail:
        raise BuildError(
            f"the results would take about {format_bytes(need)} ({points:,} output points "
            f"x {columns} variables), but {format_bytes(avail)} of memory is available: "
            "choose a larger output step; limits and extremes are found between output "
            "points whatever the step"
        )
