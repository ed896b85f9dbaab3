"""Energy meters: cumulated energy of a power signal, and in-line power meters; the
declaration of which energies of a model are its input, its output and its losses.

Energies are integrated by the model itself (a state with fixed start 0), so an energy
balance closes to the integrator's tolerance instead of to the output grid's
quadrature error (paper section 5: the energy flows of the duty cycle).

A component that meters its energies says which is which with an :class:`EnergyFlows`
in its attribute ``energy_flows``; ``bs.simulate(model, ...).summary()`` then needs no
arguments (:meth:`backsim.simulate.Result.summary`)::

    class Drive(Component):
        def __init__(self, name="drive"):
            ...
            self.energy_flows = EnergyFlows(
                energy_in="meter_in.E", energy_out="meter_out.E",
                losses={"friction": "meter_friction.E"},
            )
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from backsim.library.hydraulics import HydraulicPort
from backsim.library.mechanics import Flange
from backsim.model.component import Component, ModelError
from backsim.model.variables import der

__all__ = ["EnergyFlows", "EnergyMeter", "HydraulicPowerMeter", "MechanicalPowerMeter"]


@dataclass(frozen=True)
class EnergyFlows:
    """Which cumulated energies [J] of a component are what: the energy drawn
    (``energy_in``), the energy delivered (``energy_out``, None: none is metered) and the
    losses by kind (kind -> variable). Names are relative to the component that declares
    them (its own variables: ``"E_in"``; a meter's: ``"meter_in.E"``).

    A loss may also be an energy *stored* (kinetic, compression): its change over an
    interval counts, as for every entry. Raises ModelError for an empty name.
    """

    energy_in: str
    energy_out: str | None = None
    losses: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = [("energy_in", self.energy_in)]
        if self.energy_out is not None:
            names.append(("energy_out", self.energy_out))
        names += [(f"losses[{kind!r}]", var) for kind, var in self.losses.items()]
        for key, name in names:
            if not isinstance(name, str) or not name.strip():
                raise ModelError(f"EnergyFlows: {key} must name an energy variable, got {name!r}")
        object.__setattr__(self, "losses", MappingProxyType(dict(self.losses)))

    def __reduce__(self) -> tuple[type, tuple[str, str | None, dict[str, str]]]:
        # A mapping proxy does not pickle; results travel to and from worker processes.
        return (EnergyFlows, (self.energy_in, self.energy_out, dict(self.losses)))

    def names(self) -> tuple[str, ...]:
        """Every variable named, input first."""
        out = [self.energy_in, *([self.energy_out] if self.energy_out else [])]
        return (*out, *self.losses.values())

    def under(self, path: str) -> EnergyFlows:
        """The same flows named from an enclosing component, for a component at
        ``path`` (``"drive"``: ``E_in`` becomes ``drive.E_in``)."""
        if not path:
            return self

        def full(name: str) -> str:
            return f"{path}.{name}"

        return EnergyFlows(
            full(self.energy_in),
            None if self.energy_out is None else full(self.energy_out),
            {kind: full(var) for kind, var in self.losses.items()},
        )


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
