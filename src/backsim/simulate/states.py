"""The solver vector of a state set, and what dynamic state selection needs from it.

The integrator works on ``y = [x / x_scale, z / z_scale]``: the states of the model and
of the sources (filters), then the tearing variables, each divided by its nominal value.
A point of the model in its own units (every node's value, ``w``) becomes a solver
vector with :func:`solver_vector`, at the start and whenever the state set changes.
"""

from __future__ import annotations

import numpy as np

from backsim.compiler.codegen import CompiledModel

__all__ = [
    "model_outputs",
    "selection_point",
    "solver_vector",
    "state_watch_negative",
    "unscaled",
]


def solver_vector(c: CompiledModel, w: np.ndarray, signal_states: np.ndarray) -> np.ndarray:
    """The scaled solver vector of ``c`` at the node values ``w`` (the model's units)
    with the sources' states ``signal_states``; one dummy state if there is none."""
    x = np.concatenate([w[list(c.init_state_pos)], signal_states])
    if x.size == 0:
        x = np.zeros(1)  # (the integrator needs one state)
    z = w[list(c.init_tear_pos)]
    return np.concatenate([x / c.x_scale, z / c.z_scale])


def unscaled(c: CompiledModel, y: np.ndarray, nx: int) -> tuple[np.ndarray, np.ndarray]:
    """States and tearing variables of the solver vector ``y`` (``nx`` states) in the
    model's units."""
    return y[:nx] * c.x_scale, y[nx:] * c.z_scale


def model_outputs(
    c: CompiledModel, t: float, xu: np.ndarray, zu: np.ndarray, p_all: np.ndarray
) -> np.ndarray:
    """Every output of ``c`` at time ``t`` [s] from unscaled states ``xu`` and tearing
    variables ``zu`` (non-finite values are left for the caller to judge)."""
    with np.errstate(all="ignore"):
        return np.asarray(c.outputs(t, xu, zu, p_all)).ravel()


def selection_point(
    c: CompiledModel, t: float, outputs: np.ndarray, p: np.ndarray, modes: np.ndarray
) -> dict[str, float]:
    """The point at which the state set is chosen again: every output, parameter, mode
    and the time by symbol name."""
    flat = c.sorted.model.flat
    point: dict[str, float] = dict(zip(c.output_names, outputs.tolist()))
    point.update({s.name(): v for s, v in zip(flat.parameter_symbols, p.tolist())})
    point.update({m.symbol.name(): v for m, v in zip(flat.modes, modes.tolist())})
    point[flat.time.name()] = t
    return point


def state_watch_negative(
    c: CompiledModel, t: float, x: np.ndarray, z: np.ndarray, p_all: np.ndarray
) -> bool:
    """Whether a state selection watch of ``c`` is negative at the scaled ``(x, z)``: an
    alternative state set is already far better conditioned there."""
    if not c.state_watch_labels:
        return False
    with np.errstate(all="ignore"):
        g = np.asarray(c.state_watch(t, x, z, p_all), dtype=float).ravel()
    return bool(np.any(g < 0))
