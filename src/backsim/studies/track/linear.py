"""The linear model a controller is designed on and checked with.

:func:`backsim.linearize` gives every state of a model, the energy meters included; a
meter feeds no other state, so it is neither controllable nor of any use to a
controller (its eigenvalue 0 would only stall a pole placement). :func:`tracked_part`
keeps the states the tracked output depends on: those the output reads, and every state
those depend on, transitively. With ``S`` that set, ``A[S, not S] = 0`` by
construction, so the output's response to the input is that of ``(A[S, S], B[S],
C[:, S])`` exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from backsim.simulate.linearize import Linearization
from backsim.simulate.result import Result

__all__ = ["TrackedPart", "nearest_output_time", "tracked_part"]


@dataclass(frozen=True, eq=False)
class TrackedPart:
    """``dx/dt = A dx + B du``, ``dy = C dx`` over the states the output depends on
    (``states``, units ``units``; ``x0``: their values at the point), from one input to
    one output, in the model's units."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    states: tuple[str, ...]
    units: tuple[str, ...]
    x0: np.ndarray

    def poles(self, K: np.ndarray | None = None) -> np.ndarray:
        """The eigenvalues [1/s] of ``A`` (open loop), or of ``A - B K`` (the state
        feedback ``du = -K dx``), sorted by real part."""
        a = self.A if K is None else self.A - self.B @ K
        return np.sort_complex(np.linalg.eigvals(a))


def tracked_part(lin: Linearization, skip: tuple[str, ...] = ()) -> TrackedPart:
    """The part of ``lin`` (one input, one output) that the output depends on; the
    states named in ``skip`` are left out (they must not feed the others: an input
    signal's own filter, say, which is no part of the loop)."""
    A, B, C = lin.A, lin.B, lin.C
    keep = {j for j in np.flatnonzero(C[0]) if lin.states[j] not in skip}
    grown = True
    while grown:  # every state that a kept one depends on
        found = {j for i in keep for j in np.flatnonzero(A[i]) if lin.states[j] not in skip}
        grown = not found <= keep
        keep |= found
    idx = sorted(int(j) for j in keep)
    return TrackedPart(
        A=A[np.ix_(idx, idx)],
        B=B[idx],
        C=C[:, idx],
        states=tuple(lin.states[j] for j in idx),
        units=tuple(lin.state_units[j] for j in idx),
        x0=lin.x0[idx],
    )


def nearest_output_time(result: Result, t: float) -> float:
    """The output time of ``result`` nearest to ``t`` [s] (a linearization along a run
    is taken at one of its output times)."""
    return float(result.time[int(np.argmin(np.abs(result.time - t)))])
