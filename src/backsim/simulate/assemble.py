"""The :class:`~backsim.simulate.result.Result` of a run, complete or up to a failure.

The one place a result is put together: the recorded columns of every output, the
eliminated aliases beside them, the located crossings and extremes (``critical``), the
solver's counts, and the run's events, warnings and limits.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from backsim.simulate.result import Result

if TYPE_CHECKING:
    from backsim.simulate.run import Run
    from backsim.simulate.simulator import Simulator

__all__ = ["assemble_result"]


def assemble_result(sim: Simulator, run: Run, tic: float, complete: bool, message: str) -> Result:
    """The result of ``run`` of ``sim``, begun at ``tic`` (``time.perf_counter()`` [s]);
    ``complete``: it reached the end, else ``message`` says why it stopped."""
    c = sim.compiled
    info = sim.info
    if run.columns:
        data = np.concatenate(run.columns, axis=1)
        tvec = np.concatenate(run.times)
    else:
        data = np.zeros((len(c.output_names), 0))
        tvec = np.zeros(0)
    values = {name: data[i] for i, name in enumerate(c.output_names)}
    for name, target, sign in info.get("aliases", ()):
        if target in values:
            values.setdefault(name, sign * values[target])
    critical = {}
    if run.critical_t:
        ct = np.array(run.critical_t)
        cv = np.column_stack(run.critical_v)  # watched x points
        row = {int(i): k for k, i in enumerate(sim.watched_index)}
        for name, (i, sign) in sim.watch.names.items():
            if i in row:
                critical[name] = (ct, sign * cv[row[i]])
    stats: dict[str, object] = {}
    for solver in sim.solvers():
        for key, value in solver.counts().items():
            stats[key] = int(stats.get(key, 0)) + value  # type: ignore[call-overload]
    stats.update(
        restarts=run.restarts,
        roots_located=run.roots,
        step_chunks_resumed=run.resumed,
        events=len(run.events),
        output_points=len(tvec),
        compiled_code=sim.compiled_code,
        solver_messages=tuple(run.messages),
        state_switches=tuple(run.state_switches),
    )
    return Result(
        time=tvec,
        series=values,
        units=info.get("units", {}),
        states=c.state_names,
        prescribed=tuple(info.get("prescribed", ())),
        parameters=dict(zip(c.parameter_names, run.p.tolist())),
        complete=complete,
        message=message,
        simulate_s=time.perf_counter() - tic,
        events=tuple(run.events),
        warnings=tuple(run.warnings),
        critical=critical,
        stats=stats,
        model=sim.model_name,
        bounds=sim.resolved_bounds(run.p),
        energy_flows=sim.energy_flows,
    )
