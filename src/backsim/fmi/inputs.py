"""The known signal that stands for an FMU input while the model is compiled.

An FMU's inputs are set by the importer at run time, so the compiler must not know
their values: :class:`FmuInput` is a signal whose value and derivatives are its own
states, ``y^(k) = x[k]`` for ``k = 0 .. order``, with zero time derivative. The
compiled initialization problem then reads the inputs from the signal states, and the
generated FMU passes its input values there (see :mod:`backsim.fmi.source`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from backsim.model.errors import ModelError
from backsim.model.signal import Signal

__all__ = ["FmuInput"]


@dataclass(frozen=True)
class FmuInput(Signal):
    """A variable set from outside: its value and its first ``order`` time derivatives.

    ``start`` holds their values at the start time (the compiler's numerical checks
    evaluate the model there); missing ones are 0.
    """

    name: str
    order: int = 0
    start: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.order < 0:
            raise ModelError(f"FMU input {self.name}: order must be >= 0, got {self.order}")

    @property
    def supplies(self) -> float:  # type: ignore[override]
        return float(self.order)

    @property
    def n_states(self) -> int:
        return self.order + 1

    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        return x[k]

    def state_rhs(self, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        return ca.SX.zeros(self.n_states)

    def initial_state(self, t0: float) -> np.ndarray:
        values = np.zeros(self.n_states)
        given = self.start[: self.n_states]
        values[: len(given)] = given
        return values

    def describe(self) -> str:
        return f"the FMU input {self.name}"

    def advice(self, needed: int) -> str:
        if self.order == 0:
            return (
                "an FMU input supplies no derivatives; this model cannot be exported with "
                "it as an input"
            )
        return f"the FMU gives {self.order} derivatives of it"
