"""Why a run stops early, in words: its work guards and the failure of its integrator.

A run that cannot go on keeps its results so far; these errors say where (t [s]) and
why, and what to try. The work guards are deterministic (evaluations of the model, the
same on every machine) except the wall-clock limit, a last resort.
"""

from __future__ import annotations

import numpy as np

from backsim.compiler.codegen import CompiledModel
from backsim.simulate.errors import NotInvertibleError, SimulationError

__all__ = ["integrator_failure", "time_limit_passed", "work_exceeded"]


def work_exceeded(t: float, work: int, max_work: int) -> SimulationError:
    """The error of a run stopped at ``t`` [s] after ``work`` evaluations of the model,
    more than ``max_work``."""
    # The work limit says nothing about the design: a long interval or a tight
    # tolerance needs more work, so the message names the limit and how to raise it.
    return SimulationError(
        f"the run was stopped at t = {t:.6g} s by its work limit: {work:,} evaluations "
        f"of the model, more than max_work = {max_work:,}. If the run is merely long (a "
        "tight tolerance, a long interval), raise max_work (build(max_work=...)); if it "
        f"crawls, look at the partial result near t = {t:.6g} s. Results up to "
        f"t = {t:.6g} s are kept.",
        time=t,
    )


def time_limit_passed(t: float, max_wall_s: float) -> SimulationError:
    """The error of a run stopped at ``t`` [s] by its wall-clock limit ``max_wall_s`` [s]."""
    return SimulationError(
        f"the run took longer than its time limit of {max_wall_s:g} s of "
        f"wall-clock time (max_wall_s; --time-limit of sweep and optimize) and was "
        f"stopped at t = {t:.6g} s: a last-resort guard whose outcome depends on the "
        "machine's load; the work limit (max_work) and the crawl checks stop "
        f"hopeless runs the same way everywhere. Results up to t = {t:.6g} s are kept.",
        time=t,
    )


def integrator_failure(
    c: CompiledModel,
    span: tuple[float, float],
    reason: str,
    t_fail: float,
    xz: tuple[np.ndarray, np.ndarray],
    where: str,
    broken: str,
    lost: str,
) -> SimulationError:
    """The error of an integrator that failed between the output points ``span`` [s],
    having reached ``t_fail`` [s] with the scaled states and tearing variables ``xz``;
    ``where``: the diagnosis of the point, ``broken``: the limits broken before it,
    ``lost``: the freed input that lost its influence there ("" if none; the error is
    then a :class:`NotInvertibleError`, a property of the duty cycle)."""
    t_last, t_target = span
    x, z = xz
    named = list(zip(c.state_names, (x[: c.n_model_states] * c.x_scale[: c.n_model_states])))
    named += list(zip(c.tear_names, z * c.z_scale))
    values = ", ".join(f"{n} = {v:.6g}" for n, v in named[:10] if np.isfinite(v))
    if values:
        values = f" Values there: {values}{', ...' if len(named) > 10 else ''}."
    hint = ""
    if not where and not broken:
        hint = (
            " Try a looser tolerance (rtol/atol), better start values, or a filter of "
            "lower cut-off frequency on the prescribed signals."
        )
    # Where no inverse exists the failure is a property of the duty cycle, at the
    # point the integrator reached (not at the last output point).
    error = NotInvertibleError if lost else SimulationError
    return error(
        f"the integrator failed between t = {t_last:.6g} s and {t_target:.6g} s "
        f"(reached t = {t_fail:.6g} s): {reason.rstrip('. ')}.{where}{broken}{values}{hint} "
        f"Results up to t = {t_last:.6g} s are kept.",
        time=t_fail if lost else t_last,
    )
