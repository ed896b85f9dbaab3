"""The reference of a known signal: the input a linearization perturbs.

A model's inputs are known signals (:class:`~backsim.model.signal.Signal`). The input of
a linearization (:mod:`backsim.simulate.linearize`) is the signal's *reference*: for a
signal without states (a step, a table, a spline) the driven variable's value itself;
for a filter (or a gain of one) the signal it smooths, followed through the chain of
filters and gains down to the first signal without states. So the backward model of
paper section 3.2, whose output ``y`` follows the filter 25/(s^2 + 10 s + 25) of a step
``r``, is linearized from ``r``, and its input ``u`` answers eq. (9):
U(s) = 25 (s^2 + 2 s + 1) / (s^2 + 10 s + 25) R(s).

:func:`with_reference` rebuilds the signal with its reference replaced by a symbol; the
model then gets the reference's value, never its derivatives: where index reduction
needs one, the response to the reference is not proper (it would need the input's
derivatives, paper eq. 7) and :class:`Reference` says so.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, is_dataclass, replace

import casadi as ca
import numpy as np

from backsim.model.signal import Signal
from backsim.simulate.errors import LinearizationError

__all__ = ["Reference", "SignalState", "state_values", "with_reference"]


class Reference(Signal):
    """A reference value ``symbol`` (an SX scalar) standing for the innermost signal of
    the known signal that drives ``name``; ``order`` is the order of the filters between
    the reference and ``name`` (0: none)."""

    supplies = 0

    def __init__(self, symbol: ca.SX, name: str, order: int) -> None:
        self.symbol = symbol
        self.name = name
        self.order = order

    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        if k == 0:
            return self.symbol
        needed = self.order + k
        raise LinearizationError(
            f"the model uses derivative {needed} of {self.name} (index reduction "
            f"differentiates it {needed} times), so its response to {self.name} is not "
            "proper: it needs the derivatives of the input, and no state-space model exists "
            "(the inverse of a strictly proper system, paper eq. 7). Prescribe "
            f"{self.name} through a filter of order >= {needed} (Filter(..., "
            f"order={needed})) and linearize from the filter's reference."
        )

    def describe(self) -> str:
        return f"the reference of {self.name}"


def with_reference(
    signal: Signal, symbol: ca.SX, name: str, order: int = 0
) -> tuple[Signal, Signal]:
    """``signal`` (the known signal of ``name``) with its reference replaced by
    ``symbol``, and the reference signal it replaced.

    A signal without states is its own reference. A signal with states must have one
    inner signal (a dataclass field holding a :class:`Signal`, as
    :class:`~backsim.library.signals.Filter` and ``Gain`` do), which is rebuilt with its
    own reference replaced; ``order`` counts the states passed on the way.

    Raises
    ------
    LinearizationError
        A signal with states whose reference is not one signal (a sum of filters).
    """
    if signal.n_states == 0:
        return Reference(symbol, name, order), signal
    inner: list[str] = (
        [f.name for f in fields(signal) if f.init and isinstance(getattr(signal, f.name), Signal)]
        if is_dataclass(signal)
        else []
    )
    if len(inner) != 1:
        raise LinearizationError(
            f"{name} is driven by {signal.describe()}, a signal with states whose reference "
            "is not one signal, so there is no one input to linearize from. Prescribe "
            f"{name} through one filter of one signal (Filter(Sum(...), ...)), or linearize "
            "with other inputs."
        )
    inner_signal = getattr(signal, inner[0])
    rebuilt, leaf = with_reference(
        inner_signal, symbol, name, order + signal.n_states - inner_signal.n_states
    )
    return replace(signal, **{inner[0]: rebuilt}), leaf  # type: ignore[type-var]


@dataclass(frozen=True, eq=False)
class SignalState(Signal):
    """State ``index`` of ``signal`` read as a signal of its own: its value is that
    state, and it has the states, initial state and breakpoints of ``signal``, so that
    :meth:`Signal.evaluate` integrates the states the way the simulator does."""

    signal: Signal
    index: int

    @property
    def n_states(self) -> int:
        return self.signal.n_states

    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        return x[self.index]

    def state_rhs(self, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        return self.signal.state_rhs(t, t_seg, x)

    def initial_state(self, t0: float) -> np.ndarray:
        return self.signal.initial_state(t0)

    def breakpoints(self) -> tuple[float, ...]:
        return self.signal.breakpoints()


def state_values(signal: Signal, t0: float, t: float) -> np.ndarray:
    """The states of ``signal`` at time ``t`` [s] of a run that started at ``t0`` [s]
    with the signal's initial state (the signal's states depend on time only)."""
    times = np.array([t0, t], dtype=float)
    return np.array(
        [SignalState(signal, i).evaluate(times)[-1] for i in range(signal.n_states)], dtype=float
    )
