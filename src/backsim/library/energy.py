"""Energy meters: cumulated energy of a power signal, and in-line power meters; the
declaration of which energies of a model are its input, its output and its losses.

Every domain has an in-line meter: :class:`HydraulicPowerMeter`,
:class:`MechanicalPowerMeter` (translational), :class:`RotationalPowerMeter` and
:class:`~backsim.library.electrical.ElectricalEnergyMeter`. Each books the net energy
that passed from its side ``a`` to its side ``b`` (``pc`` to ``nc`` for the electrical
one) and, split by the direction of the power (:func:`split_by_direction`), the energy
*drawn* (passed a -> b) and the energy *regenerated* (sent back b -> a), so that ``net
= drawn - regenerated``. Losses by kind are the integrals of the components' ``P_loss``
powers (an :class:`EnergyMeter` each).

Energies are integrated by the model itself (a state with fixed start 0), so an energy
balance closes to the integrator's tolerance instead of to the output grid's
quadrature error (paper section 5: the energy flows of the duty cycle).

A component that meters its energies says which is which with an
:class:`~backsim.model.energy.EnergyFlows` (a declaration of the modeling language,
importable from here too, with an example there) in its attribute ``energy_flows``;
``bs.simulate(model, ...).summary()`` then needs no arguments
(:meth:`backsim.simulate.Result.summary`).
"""

from __future__ import annotations

from typing import NamedTuple

from backsim.library import rotational
from backsim.library.hydraulics import HydraulicPort
from backsim.library.mechanics import Flange
from backsim.model.component import Component
from backsim.model.energy import EnergyFlows  # public here too: declared with meters
from backsim.model.functions import max
from backsim.model.variables import Variable, der

__all__ = [
    "DirectionMeters",
    "EnergyFlows",
    "EnergyMeter",
    "HydraulicPowerMeter",
    "MechanicalPowerMeter",
    "RotationalPowerMeter",
    "split_by_direction",
]


class EnergyMeter(Component):
    """Cumulated energy of a power: ``der(E) = P``, ``E(t0) = 0``.

    Signal input ``P`` [W], signal output ``E`` [J] (a state, ``fixed`` at 0). ``nominal``
    [J] scales ``E`` for the solver. Modelica equivalent: ``Blocks.Continuous.Integrator``
    with ``y_start = 0``.
    """

    def __init__(self, name: str, *, nominal: float = 1e3):
        super().__init__(name, "energy meter")
        self.P = self.input("P", unit="W", nominal=nominal, description="power")
        self.E = self.output(
            "E", unit="J", nominal=nominal, start=0.0, fixed=True, description="energy"
        )
        self.equations((der(self.E) == self.P).named("energy integral"))


class DirectionMeters(NamedTuple):
    """What :func:`split_by_direction` adds to a meter: the two powers [W] and their
    :class:`EnergyMeter` integrals [J]."""

    P_drawn: Variable
    P_regen: Variable
    drawn: EnergyMeter
    regen: EnergyMeter


def split_by_direction(meter: Component, P: Variable, *, nominal: float) -> DirectionMeters:
    """Add to ``meter`` the power ``P`` [W] split by its direction, and its integrals::

        P_drawn = max(P, 0),  P_regen = max(-P, 0)            [W]   (signal outputs)
        der(drawn.E) = P_drawn,  der(regen.E) = P_regen        [J]   (from 0)

    so that ``P = P_drawn - P_regen`` and the net energy ``drawn.E - regen.E``. A meter
    measuring the power from a supply into a drive books with ``drawn`` the energy the
    drive took and with ``regen`` the energy it sent back (regenerated). The kinks of
    ``max`` at ``P = 0`` are events, so each integral is exact across a reversal.
    ``nominal`` [J] scales the energies for the solver.
    """
    P_drawn = meter.output("P_drawn", unit="W", nominal=10.0, description="power a -> b")
    P_regen = meter.output("P_regen", unit="W", nominal=10.0, description="power b -> a")
    meter.equations(
        (P_drawn == max(P, 0.0)).named("drawn power"),
        (P_regen == max(-P, 0.0)).named("regenerated power"),
    )
    drawn = EnergyMeter("drawn", nominal=nominal)
    regen = EnergyMeter("regen", nominal=nominal)
    for power, integral in ((P_drawn, drawn), (P_regen, regen)):
        meter.add(integral)
        meter.connect(power, integral.P)
    return DirectionMeters(P_drawn, P_regen, drawn, regen)


class HydraulicPowerMeter(Component):
    """In-line hydraulic power meter between ports ``a`` and ``b``.

    Equations::

        a.p = b.p,   a.q + b.q = 0        (ideal: no pressure drop, no storage)
        Q = a.q                           [m^3/s] flow from a to b
        P = a.p*a.q                       [W]     hydraulic power from a to b
        der(E) = P,  E(t0) = 0            [J]

    and, split by direction (:func:`split_by_direction`), ``P_drawn``, ``P_regen`` [W]
    and their integrals ``drawn.E``, ``regen.E`` [J] (``E = drawn.E - regen.E``).
    Modelica equivalent: a volume-flow sensor times a pressure sensor
    (cf. ``Modelica.Fluid.Sensors``).
    """

    def __init__(self, name: str, *, nominal: float = 1e3):
        super().__init__(name, "hydraulic power meter")
        self.a = HydraulicPort("a")
        self.add(self.a)
        self.b = HydraulicPort("b")
        self.add(self.b)
        self.Q = self.variable("Q", unit="m^3/s", nominal=1e-4, description="flow a -> b")
        self.P = self.variable("P", unit="W", nominal=nominal, description="power a -> b")
        self.E = self.variable(
            "E", unit="J", nominal=nominal, start=0.0, fixed=True, description="energy a -> b"
        )
        self.equations(
            self.a.p == self.b.p,
            self.a.q + self.b.q == 0.0,
            self.Q == self.a.q,
            (self.P == self.a.p * self.a.q).named("hydraulic power"),
            (der(self.E) == self.P).named("energy integral"),
        )
        self.P_drawn, self.P_regen, self.drawn, self.regen = split_by_direction(
            self, self.P, nominal=nominal
        )


class MechanicalPowerMeter(Component):
    """In-line translational power meter between flanges ``a`` and ``b``.

    Equations::

        a.s = b.s,   a.f + b.f = 0        (rigid, massless)
        f = a.f                           [N]    force transmitted
        v = der(a.s)                      [m/s]
        P = f*v                           [W]    power from a to b
        der(E) = P,  E(t0) = 0            [J]

    and, split by direction (:func:`split_by_direction`), ``P_drawn``, ``P_regen`` [W]
    and their integrals ``drawn.E``, ``regen.E`` [J] (``E = drawn.E - regen.E``).
    Modelica equivalent: ``Mechanics.Translational.Sensors.PowerSensor`` plus an
    integrator.
    """

    def __init__(self, name: str, *, nominal: float = 1e3):
        super().__init__(name, "mechanical power meter")
        self.a = Flange("a")
        self.add(self.a)
        self.b = Flange("b")
        self.add(self.b)
        self.f = self.variable("f", unit="N", nominal=1e3, description="force a -> b")
        self.v = self.variable("v", unit="m/s", nominal=0.1)
        self.P = self.variable("P", unit="W", nominal=nominal, description="power a -> b")
        self.E = self.variable(
            "E", unit="J", nominal=nominal, start=0.0, fixed=True, description="energy a -> b"
        )
        self.equations(
            self.a.s == self.b.s,
            self.a.f + self.b.f == 0.0,
            self.f == self.a.f,
            self.v == der(self.a.s),
            (self.P == self.f * self.v).named("mechanical power"),
            (der(self.E) == self.P).named("energy integral"),
        )
        self.P_drawn, self.P_regen, self.drawn, self.regen = split_by_direction(
            self, self.P, nominal=nominal
        )


class RotationalPowerMeter(Component):
    """In-line rotational power meter between flanges ``flange_a`` and ``flange_b``
    (:class:`backsim.library.rotational.Flange`).

    Equations::

        flange_a.phi = flange_b.phi,  flange_a.tau + flange_b.tau = 0   (rigid, massless)
        tau = flange_a.tau                [N.m]  torque transmitted a -> b
        w = der(flange_a.phi)             [rad/s]
        P = tau*w                         [W]    power from a to b
        der(net.E) = P                    [J]    net energy a -> b, from 0

    and, split by direction (:func:`split_by_direction`), ``P_drawn``, ``P_regen`` [W]
    and their integrals ``drawn.E`` (passed a -> b) and ``regen.E`` (sent back b -> a)
    [J], as :class:`~backsim.library.electrical.ElectricalEnergyMeter` books them:
    ``net.E = drawn.E - regen.E``. Between a motor (a) and its load (b), ``regen.E`` is
    the energy the load gave back while braking. Modelica equivalent:
    ``Mechanics.Rotational.Sensors.PowerSensor`` plus integrators.
    """

    def __init__(self, name: str, *, nominal: float = 1e3):
        super().__init__(name, "rotational power meter")
        self.flange_a = rotational.Flange("flange_a")
        self.add(self.flange_a)
        self.flange_b = rotational.Flange("flange_b")
        self.add(self.flange_b)
        self.tau = self.variable("tau", unit="N.m", nominal=1.0, description="torque a -> b")
        self.w = self.variable("w", unit="rad/s", nominal=10.0, description="shaft speed")
        self.P = self.variable("P", unit="W", nominal=nominal, description="power a -> b")
        self.net = EnergyMeter("net", nominal=nominal)
        self.add(self.net)
        self.equations(
            self.flange_a.phi == self.flange_b.phi,
            self.flange_a.tau + self.flange_b.tau == 0.0,
            self.tau == self.flange_a.tau,
            self.w == der(self.flange_a.phi),
            (self.P == self.tau * self.w).named("rotational power"),
            (self.net.P == self.P).named("net power"),
        )
        self.P_drawn, self.P_regen, self.drawn, self.regen = split_by_direction(
            self, self.P, nominal=nominal
        )
