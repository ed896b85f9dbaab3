"""Energy meters: cumulated energy of a power signal, and in-line power meters; the
declaration of which energies of a model are its input, its output and its losses.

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

from backsim.library.hydraulics import HydraulicPort
from backsim.library.mechanics import Flange
from backsim.model.component import Component
from backsim.model.energy import EnergyFlows  # public here too: declared with meters
from backsim.model.variables import der

__all__ = ["EnergyFlows", "EnergyMeter", "HydraulicPowerMeter", "MechanicalPowerMeter"]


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


class HydraulicPowerMeter(Component):
    """In-line hydraulic power meter between ports ``a`` and ``b``.

    Equations::

        a.p = b.p,   a.q + b.q = 0        (ideal: no pressure drop, no storage)
        Q = a.q                           [m^3/s] flow from a to b
        P = a.p*a.q                       [W]     hydraulic power from a to b
        der(E) = P,  E(t0) = 0            [J]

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


class MechanicalPowerMeter(Component):
    """In-line translational power meter between flanges ``a`` and ``b``.

    Equations::

        a.s = b.s,   a.f + b.f = 0        (rigid, massless)
        f = a.f                           [N]    force transmitted
        v = der(a.s)                      [m/s]
        P = f*v                           [W]    power from a to b
        der(E) = P,  E(t0) = 0            [J]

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
