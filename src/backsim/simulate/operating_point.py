"""Operating points of a linearization: a time of a result, or a steady state.

An :class:`OperatingPoint` holds every value the open DAE (:mod:`.open_model`) is
evaluated at: time, states, tearing variables, parameters with ``t_seg`` and the modes,
the known signals' values, and for each opened signal (an input) its states and
reference value.

- :func:`on_result`: along a trajectory, at an output time of a result: the states,
  tearing variables and known values the run recorded there (after the jump, at a time
  the result holds twice), the result's parameters, the modes that the switching
  functions give there; an input's signal states are integrated from the run's start as
  the simulator does.
- :func:`steady_state`: at rest for given constant references: all state derivatives
  zero, ``0 = f(t, x, z, p, k)``, ``0 = g(t, x, z, p, k)`` and the opened signals'
  ``xs' = 0``, solved by a damped Newton iteration with the exact Jacobian of the
  compiled model's own expressions. The other known signals keep their values at the
  given time (their filters at rest for their value there). A state that no equation
  depends on (an energy meter, the position of a free mass) is not held at rest: it
  keeps its start value, and its rate is what the others give (a holding current's
  losses, a constant speed).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np

from backsim.model.signal import segment_time
from backsim.simulate.errors import LinearizationError
from backsim.simulate.events import modes_after_jump
from backsim.simulate.inputs import UnknownNameError, in_unit, unknown_name
from backsim.simulate.open_model import OpenModel, OpenSignal
from backsim.simulate.parameters import parameter_vector
from backsim.simulate.reference import state_values
from backsim.simulate.result import Result

__all__ = ["OperatingPoint", "on_result", "row_sizes", "settled_modes", "steady_state"]

#: Newton steps before a steady state is given up.
MAX_NEWTON = 60
#: A steady state is converged when the Newton step is this small relative to the
#: values (or their nominal sizes).
STEP_TOLERANCE = 1e-12
#: ... and its residual this small relative to the size of its row of the Jacobian.
RESIDUAL_TOLERANCE = 1e-9
#: Reciprocal condition number of the scaled Jacobian below which it is singular.
SINGULAR = 1e-12
#: Relative distance within which a time is taken to be a time of the result.
TIME_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class OperatingPoint:
    """Where a model is linearized: ``time`` [s], the model's states ``x`` and tearing
    variables ``z`` (in their units), ``p`` (parameters [SI], ``t_seg``, modes), the
    known values ``known``, and per opened block its signal states and reference value
    (``signals``); ``where`` says it in words for messages."""

    time: float
    x: np.ndarray
    z: np.ndarray
    p: np.ndarray
    known: np.ndarray
    signals: dict[int, tuple[np.ndarray, float]]
    where: str


def settled_modes(switching: Callable[[np.ndarray], np.ndarray], n: int) -> np.ndarray:
    """The modes (1 where a switching function is >= 0) that agree with the switching
    functions evaluated with them: nested switches settle in at most ``n`` rounds."""
    modes = np.zeros(n)
    for _ in range(n + 1):
        new = modes_after_jump(np.asarray(switching(modes), dtype=float).ravel(), modes)
        if np.array_equal(new, modes):
            break
        modes = new
    return modes


def on_result(
    model: OpenModel, result: Result, time: float, opened: Mapping[int, OpenSignal]
) -> OperatingPoint:
    """The point of ``result`` at ``time`` [s] (an output time of the result).

    Raises
    ------
    LinearizationError
        ``time`` is not a time of the result, or the result is not one of this model.
    """
    times = np.asarray(result.time, dtype=float)
    if not len(times):
        raise LinearizationError("the result holds no time points to linearize at")
    tol = TIME_TOLERANCE * max(1.0, float(np.max(np.abs(times))))
    hits = np.flatnonzero(np.abs(times - time) <= tol)
    if not len(hits):
        below, above = times[times < time], times[times > time]
        near = [f"{v:.9g} s" for v in (below[-1:].tolist() + above[:1].tolist())]
        raise LinearizationError(
            f"t = {time:.9g} s is not a time of the result (the nearest are "
            f"{' and '.join(near)}; the run covers {times[0]:g} .. {times[-1]:g} s): a result "
            "holds the values at its output points only. Take one of those, or give the time "
            "to build(output_times=...) and run again."
        )
    row = int(hits[-1])  # after the jump where the result holds the time twice
    t = float(times[row])

    def column(names: tuple[str, ...]) -> np.ndarray:
        try:
            return np.array([result[name][row] for name in names], dtype=float)
        except UnknownNameError:
            missing = next(name for name in names if name not in result)
            raise LinearizationError(
                f"the result has no values of {missing}, which the model needs at the point "
                "(a state, tearing variable or known signal of it): linearize at a result of "
                "this model, or of one with the same variables"
            ) from None

    c = model.compiled
    x, z = column(model.state_names), column(model.tear_names)
    known = column(model.value_names[len(model.value_names) - model.n_known :])
    p = np.concatenate([parameter_vector(c, result.parameters), [segment_time(t, c.breakpoints)]])
    t0 = float(times[0])
    signals = {
        i: (state_values(model.blocks[i].signal, t0, t), float(s.leaf.evaluate(np.array([t]))[0]))
        for i, s in opened.items()
    }
    switching = ca.Function(
        "switching", [model.t, model.x, model.z, model.p, model.k], [model.equations()[3]]
    )
    modes = settled_modes(
        lambda m: switching(t, x, z, np.concatenate([p, m]), known), model.n_modes
    )
    where = f"on the result at t = {t:.9g} s"
    return OperatingPoint(t, x, z, np.concatenate([p, modes]), known, signals, where)


def steady_state(
    model: OpenModel,
    opened: Mapping[int, OpenSignal],
    references: Mapping[int, float],
    time: float,
    parameters: np.ndarray,
    guess: Mapping[str, object],
) -> OperatingPoint:
    """The steady state with the opened signals at the constant ``references`` (block
    -> reference value), the other known signals as at ``time`` [s], the parameter
    vector ``parameters`` [SI]; ``guess``: start values of the Newton iteration by
    state or tearing-variable name (numbers in their unit, or quantities; the others
    start at their start values).

    Raises
    ------
    LinearizationError
        No steady state is found, or it is not unique (a singular Jacobian).
    UnknownNameError
        A name in ``guess`` that is no state or tearing variable.
    """
    c = model.compiled
    p = np.concatenate([parameters, [segment_time(time, c.breakpoints)]])
    known = np.zeros(model.n_known)
    for i, block in enumerate(model.blocks):
        if i not in opened:
            state = np.asarray(block.signal.initial_state(time), dtype=float)
            known[block.positions] = block.values(time, float(p[-1]), state)
    order = sorted(opened)
    r = ca.vertcat(*[opened[i].reference for i in order]) if order else ca.SX(0, 1)
    unknowns = ca.vertcat(model.x, model.z, *[opened[i].states for i in order])
    k_open = model.known(opened)
    f, g, _, switching = model.equations(k_open)
    residual = ca.vertcat(f, g, *[opened[i].rhs for i in order])
    jacobian = ca.jacobian(residual, unknowns)
    fun = ca.Function(
        "steady",
        [unknowns, model.t, model.p, model.k, r],
        [residual, jacobian, switching, k_open],
    )
    # A state that no equation depends on (an energy meter, the integral of a flow) does
    # not hold the rest: it keeps its start value, and its rate is what the rest gives.
    columns = jacobian.sparsity().colind()
    held = np.array(
        [j for j in range(unknowns.numel()) if j >= model.n_states or columns[j + 1] > columns[j]],
        dtype=int,
    )
    r_value = np.array([references[i] for i in order], dtype=float)
    names = [*model.state_names, *model.tear_names] + [
        f"{model.blocks[i].name}.signal[{j}]"
        for i in order
        for j in range(opened[i].states.numel())
    ]
    n, nz = model.n_states, len(model.tear_names)
    scale = np.concatenate([c.x_scale[:n], c.z_scale, np.ones(len(names) - n - nz)])
    rows = _row_labels(model, opened, order)

    def evaluate(w: np.ndarray, modes: np.ndarray) -> list[np.ndarray]:
        """Residual, its Jacobian (rows by unknowns), switching functions, known values."""
        res, jac, sw, k = fun(w, time, np.concatenate([p, modes]), known, r_value)
        flat = [np.asarray(v, dtype=float).ravel() for v in (res, sw, k)]
        return [flat[0], np.asarray(jac, dtype=float).reshape(-1, len(w)), *flat[1:]]

    w = _start(model, names, guess)

    def system(modes: np.ndarray, v: np.ndarray) -> list[np.ndarray]:
        """Residual and Jacobian of the rows and unknowns that hold the rest."""
        full = w.copy()
        full[held] = v
        res, jac = evaluate(full, modes)[:2]
        return [res[held], jac[np.ix_(held, held)]]

    def switching_at(w: np.ndarray, modes: np.ndarray) -> np.ndarray:
        return evaluate(w, modes)[2]

    modes = settled_modes(functools.partial(switching_at, w), model.n_modes)
    held_rows, held_names = [rows[j] for j in held], [names[j] for j in held]
    for _ in range(model.n_modes + 2):
        w[held] = _newton(functools.partial(system, modes), w[held], scale[held], held_rows)
        new = settled_modes(functools.partial(switching_at, w), model.n_modes)
        if np.array_equal(new, modes):
            break
        modes = new
    else:
        raise LinearizationError(
            "no steady state found: the switches of the model change at every solution "
            "(the steady state would lie on a switching point); choose other inputs"
        )
    _check_unique(system(modes, w[held])[1], scale[held], held_names)
    signals, pos = {}, n + nz
    for i, value in zip(order, r_value, strict=True):
        size = opened[i].states.numel()
        signals[i] = (w[pos : pos + size], float(value))
        pos += size
    known = evaluate(w, modes)[3]
    given = ", ".join(
        f"{model.blocks[i].name} = {v:g}" for i, v in zip(order, r_value, strict=True)
    )
    where = f"at the steady state for {given or 'the known signals'} at t = {time:g} s"
    return OperatingPoint(
        time, w[:n], w[n : n + nz], np.concatenate([p, modes]), known, signals, where
    )


def _start(model: OpenModel, names: list[str], guess: Mapping[str, object]) -> np.ndarray:
    """The first Newton iterate: start values, ``guess`` (name -> value) over them."""
    c = model.compiled
    start = dict(zip(c.init_nodes, c.init_guess.tolist()))
    w = np.array([start.get(name, 0.0) for name in names], dtype=float)
    units = model.state_units + model.tear_units
    index = {name: i for i, name in enumerate(names[: len(units)])}
    for name, value in guess.items():
        if name not in index:
            raise unknown_name("state or tearing variable in guess", name, index)
        w[index[name]] = in_unit(value, units[index[name]], f"guess {name!r}")
    return w


def _row_labels(model: OpenModel, opened: Mapping[int, OpenSignal], order: list[int]) -> list[str]:
    """What each row of the steady-state residual says, for messages."""
    rows = [f"d/dt {name} = 0" for name in model.state_names]
    loops = [""] * len(model.tear_names)
    for label, alg_rows, _ in model.compiled.torn_blocks:
        for row in alg_rows:
            loops[row] = label
    rows += loops
    for i in order:
        rows += [f"the filter of {model.blocks[i].name} at rest"] * opened[i].states.numel()
    return rows


def _newton(
    evaluate: Callable[[np.ndarray], list[np.ndarray]],
    w: np.ndarray,
    scale: np.ndarray,
    rows: list[str],
) -> np.ndarray:
    """A damped Newton iteration for ``residual(w) = 0`` (``evaluate`` gives the residual
    and its Jacobian); the steps are least-squares solutions of the column-scaled
    system, so that a singular Jacobian is found afterwards, by :func:`_check_unique`."""
    if not len(w):
        return w

    def merit(res: np.ndarray, row_scale: np.ndarray) -> float:
        return float(np.linalg.norm(res / row_scale)) if np.all(np.isfinite(res)) else np.inf

    for _ in range(MAX_NEWTON):
        res, jac = evaluate(w)
        if not (np.all(np.isfinite(res)) and np.all(np.isfinite(jac))):
            bad = rows[int(np.flatnonzero(~np.isfinite(res) | ~np.isfinite(jac).all(axis=1))[0])]
            raise LinearizationError(
                f"no steady state found: [{bad}] cannot be evaluated on the way to it (a "
                "division by zero or a root of a negative number); give a guess nearer to "
                "it (guess={name: value})"
            )
        scaled = jac * scale
        row_scale = row_sizes(scaled)
        step = scale * np.linalg.lstsq(scaled / row_scale[:, None], -res / row_scale, rcond=None)[0]
        now, lam = merit(res, row_scale), 1.0
        while lam > 1e-3 and merit(evaluate(w + lam * step)[0], row_scale) > (1 - 1e-4 * lam) * now:
            lam /= 2
        w = w + lam * step
        if np.max(np.abs(lam * step) / np.maximum(np.abs(w), scale)) <= STEP_TOLERANCE:
            break
    res, jac = evaluate(w)
    scaled = jac * scale
    row_scale = row_sizes(scaled)
    worst = int(np.argmax(np.abs(res) / row_scale))
    if abs(res[worst]) / row_scale[worst] <= RESIDUAL_TOLERANCE:
        return w
    left, sv, _ = np.linalg.svd(scaled / row_scale[:, None])
    if sv[-1] <= SINGULAR * sv[0]:  # the rest conditions contradict each other
        weight = np.abs(left[:, -1])
        clash = [f"[{rows[i]}]" for i in np.flatnonzero(weight > 0.1 * np.max(weight))]
        why = f"{', '.join(clash)} cannot hold" + (" together" if len(clash) > 1 else "")
    else:
        why = f"[{rows[worst]}] stays at {res[worst]:.6g} instead of 0"
    raise LinearizationError(
        f"no steady state found for these inputs: at rest {why} (nothing is at rest there: "
        "a constant force on a mass that nothing holds, a flow into a closed volume). "
        "Choose inputs that admit a rest, or give a guess nearer to one (guess={name: value})."
    )


def _check_unique(jac: np.ndarray, scale: np.ndarray, names: list[str]) -> None:
    """The Jacobian at a steady state must be regular: else the rest does not fix some
    unknowns (a free integrator), named in the message."""
    n = len(names)
    if not n:
        return
    scaled = jac * scale
    scaled = scaled / row_sizes(scaled)[:, None]
    _, sv, vt = np.linalg.svd(scaled)
    if sv[-1] > SINGULAR * sv[0]:
        return
    free = [names[j] for j in np.flatnonzero(np.abs(vt[-1]) > 0.1 * np.max(np.abs(vt[-1])))]
    raise LinearizationError(
        f"the steady state is not unique: at rest the equations do not fix {', '.join(free)} "
        "(a free integrator, such as a position that no spring holds: any value of it is a "
        "steady state). Linearize along a run instead (at=result, time=...)."
    )


def row_sizes(matrix: np.ndarray) -> np.ndarray:
    """The largest magnitude in each row (1 for a row of zeros): a row scaling."""
    size = np.max(np.abs(matrix), axis=1) if matrix.size else np.ones(len(matrix))
    return np.where(size > 0, size, 1.0)
