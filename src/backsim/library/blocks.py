"""Signal blocks as components: sources, inversion constraints, gains and sums.

:class:`Source` drives its output by a known :class:`~backsim.model.signal.Signal`
(a filtered table, a step...). :class:`InverseBlockConstraints` has the meaning of
Modelica's ``Blocks.Math.InverseBlockConstraints``: it equates its two inputs and its two
outputs without fixing causality, so connecting a reference to ``u1``, a plant output to
``u2`` and a plant input to ``y2`` turns the plant into its own inverse.
"""

from __future__ import annotations

from backsim.model.component import Component
from backsim.model.signal import Signal

__all__ = ["Source", "InverseBlockConstraints", "Gain", "Add"]


class Source(Component):
    """A signal source: output ``y`` follows the known ``signal`` exactly.

    Index reduction may differentiate ``y``; the signal supplies those derivatives (a
    filter from its states, an analytic expression from its formula).
    """

    def __init__(self, name: str, signal: Signal, *, unit: str = "", nominal: float = 1.0):
        super().__init__(name, f"source: {signal.describe()}")
        if not isinstance(signal, Signal):
            raise TypeError(f"Source {name!r}: expected a Signal, got {signal!r}")
        self.signal = signal
        self.y = self.output("y", unit=unit, nominal=nominal)
        self.bind(self.y, signal)


class InverseBlockConstraints(Component):
    """Inputs ``u1 == u2`` and outputs ``y1 == y2`` (Modelica's InverseBlockConstraints).

    Use: ``connect(reference.y, ibc.u1)``, ``connect(plant.output, ibc.u2)``,
    ``connect(ibc.y2, plant.input)``; ``ibc.y1`` then carries the computed input.
    """

    def __init__(self, name: str, *, unit: str = "", nominal: float = 1.0):
        super().__init__(name, "inverse block constraints")
        self.u1 = self.input("u1", unit=unit, nominal=nominal)
        self.u2 = self.input("u2", unit=unit, nominal=nominal)
        self.y1 = self.output("y1", nominal=nominal)
        self.y2 = self.output("y2", nominal=nominal)
        self.equations(self.u1 == self.u2, self.y1 == self.y2)


class Gain(Component):
    """``y = k*u`` with a parameter ``k`` (Modelica ``Blocks.Math.Gain``)."""

    def __init__(self, name: str, k: float = 1.0, *, unit: str = ""):
        super().__init__(name, "gain")
        self.k = self.parameter("k", k, unit=unit)
        self.u = self.input("u")
        self.y = self.output("y")
        self.equations(self.y == self.k * self.u)


class Add(Component):
    """``y = k1*u1 + k2*u2`` (Modelica ``Blocks.Math.Add``)."""

    def __init__(self, name: str, k1: float = 1.0, k2: float = 1.0):
        super().__init__(name, "sum of two signals")
        self.k1 = self.parameter("k1", k1)
        self.k2 = self.parameter("k2", k2)
        self.u1 = self.input("u1")
        self.u2 = self.input("u2")
        self.y = self.output("y")
        self.equations(self.y == self.k1 * self.u1 + self.k2 * self.u2)
