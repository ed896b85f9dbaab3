"""Signal blocks as components: sources, inversion constraints, gains and sums.

:class:`Source` drives its output by a known :class:`~backsim.model.signal.Signal`
(a filtered table, a step...). :class:`InverseBlockConstraints` has the meaning of
Modelica's ``Blocks.Math.InverseBlockConstraints``: it equates its two inputs and its two
outputs without fixing causality, so connecting a reference to ``u1``, a plant output to
``u2`` and a plant input to ``y2`` turns the plant into its own inverse.
"""

from __future__ import annotations

from backsim.model.component import Component
from backsim.model.errors import ModelError, ModelTypeError
from backsim.model.signal import Signal
from backsim.model.variables import der

__all__ = ["Source", "InverseBlockConstraints", "Gain", "Add", "TransferFunction"]


class Source(Component):
    """A signal source: output ``y`` follows the known ``signal`` exactly.

    Index reduction may differentiate ``y``; the signal supplies those derivatives (a
    filter from its states, an analytic expression from its formula).
    """

    def __init__(self, name: str, signal: Signal, *, unit: str = "", nominal: float = 1.0):
        super().__init__(name, f"source: {signal.describe()}")
        if not isinstance(signal, Signal):
            raise ModelTypeError(f"Source {name!r}: expected a Signal, got {signal!r}")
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


class TransferFunction(Component):
    """A linear SISO block ``y = N(s)/D(s) u`` (Modelica ``Blocks.Continuous.TransferFunction``).

    ``b`` and ``a`` are the numerator and denominator coefficients, highest power first
    (``a = [1, 2, 1]`` is s^2 + 2s + 1); the block must be proper (len(b) <= len(a)).
    Realized in controllable canonical form: with D(s) z = u, the states are
    x_k = z^(k-1), k = 1..n, and y = N(s) z.
    """

    def __init__(self, name: str, b: list[float], a: list[float], *, nominal: float = 1.0):
        super().__init__(name, "transfer function")
        b = [float(v) for v in b]
        a = [float(v) for v in a]
        if not a or a[0] == 0:
            raise ModelError(f"TransferFunction {name!r}: a[0] (highest power) must not be 0")
        if len(b) > len(a):
            raise ModelError(f"TransferFunction {name!r}: improper (len(b) > len(a))")
        n = len(a) - 1
        self.u = self.input("u", nominal=nominal)
        self.y = self.output("y", nominal=nominal)
        if n == 0:
            self.equations(a[0] * self.y == b[-1] * self.u)
            return
        x = [self.variable(f"x{k + 1}", nominal=nominal) for k in range(n)]
        self.x = x
        low = list(reversed(a))  # a_0, a_1, ..., a_n
        num = list(reversed(b)) + [0.0] * (n + 1 - len(b))  # b_0 ... b_n
        top = der(x[-1])
        eqs = [der(x[k]) == x[k + 1] for k in range(n - 1)]
        eqs.append(low[n] * top + sum(low[k] * x[k] for k in range(n)) == self.u)
        y = sum(num[k] * x[k] for k in range(n)) + num[n] * top
        eqs.append(self.y == y)
        self.equations(*eqs)
