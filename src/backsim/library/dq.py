"""Rotor-fixed dq coordinates: the connector between a three-phase machine and its
inverter, the power it carries, and the smooth magnitude of a vector.

A three-phase quantity ``x_a, x_b, x_c`` (no zero sequence) is written in the frame
turning with the rotor's electrical angle ``theta_el`` by the *amplitude-invariant* Park
transform::

    x_d + j*x_q = (2/3)*(x_a + a*x_b + a^2*x_c)*exp(-j*theta_el),   a = exp(j*2*pi/3)

so that a balanced sinusoidal system of amplitude ``X`` has ``|x_dq| = X``. The power
of the three phases is then ``P = 3/2*(v_d*i_d + v_q*i_q)`` (:func:`dq_power`), not the
plain dot product: the factor 3/2 is the price of keeping amplitudes.

A :class:`DQPort` carries the voltages ``v_d``, ``v_q`` [V] (potentials) and the currents
``i_d``, ``i_q`` [A] (flows, positive *into* the component owning the port, as a pin's
current in :mod:`backsim.library.electrical`). Connecting two ports makes their voltages
equal and their currents sum to zero.
"""

from __future__ import annotations

from backsim.model.component import Component, Connector
from backsim.model.expr import Expr, ExprLike
from backsim.model.functions import sqrt

__all__ = ["DQPort", "DQSupply", "dq_power", "magnitude"]


class DQPort(Connector):
    """dq connector of a three-phase machine: voltages ``v_d``, ``v_q`` [V] (potentials),
    currents ``i_d``, ``i_q`` [A] (flows, positive into the component owning the port).

    Amplitude-invariant (module docstring): ``sqrt(v_d^2 + v_q^2)`` is the amplitude of
    the phase voltage, and the power into the component is :func:`dq_power`.
    """

    def __init__(self, name: str):
        super().__init__(name)
        self.v_d = self.potential("v_d", unit="V", nominal=10.0, description="d-axis voltage")
        self.v_q = self.potential("v_q", unit="V", nominal=10.0, description="q-axis voltage")
        self.i_d = self.flow("i_d", unit="A", nominal=1.0, description="d-axis current in")
        self.i_q = self.flow("i_q", unit="A", nominal=1.0, description="q-axis current in")


def dq_power(v_d: ExprLike, v_q: ExprLike, i_d: ExprLike, i_q: ExprLike) -> Expr:
    """The three-phase power ``3/2*(v_d*i_d + v_q*i_q)`` [W] of dq voltages [V] and
    currents [A] in amplitude-invariant coordinates (module docstring)."""
    return 1.5 * (v_d * i_d + v_q * i_q)  # type: ignore[operator, return-value]


def magnitude(*parts: ExprLike, delta: ExprLike) -> Expr:
    """The length of the vector ``parts``, smoothed: ``sqrt(x_1^2 + ... + delta^2) - delta``.

    Within ``delta`` of the true length ``|x|`` (below it; relatively ``delta/|x|``
    far from 0), exactly 0 at ``x = 0``, and differentiable there: the plain
    ``sqrt(x_1^2 + ...)`` has no derivative at 0, where a drive at rest carries no
    current, and its Jacobian would be 0/0 there. ``delta`` > 0 in the unit of the parts
    (a current [A] for a current's magnitude).
    """
    total: ExprLike = delta * delta
    for part in parts:
        total = total + part * part
    return sqrt(total) - delta


class DQSupply(Component):
    """Ideal dq voltage supply: the dq voltages are whatever the connected machine's
    current loop demands (an inverter without DC side and without losses).

    A machine with an ideal inner current loop (:class:`backsim.library.pmsm.PMSM`)
    sets both the currents and the voltages of its port; its supply therefore adds no
    equation on the port, only the power it delivers::

        P = -3/2*(port.v_d*port.i_d + port.v_q*port.i_q)        [W]  delivered, >= 0 motoring

    Use it to study the machine alone, or :class:`backsim.library.inverter.ThreePhaseInverter`
    to add the DC side and the inverter's losses.
    """

    def __init__(self, name: str):
        super().__init__(name, "ideal dq voltage supply")
        self.port = DQPort("port")
        self.add(self.port)
        self.P = self.variable("P", unit="W", nominal=1e2, description="delivered power")
        port = self.port
        self.equations(
            (self.P == -dq_power(port.v_d, port.v_q, port.i_d, port.i_q)).named(
                "delivered dq power"
            )
        )
