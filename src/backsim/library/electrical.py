"""Analog electrical circuits: pins, ground, R, L, C, signal-driven sources, sensors.

Sign conventions (Modelica's ``Modelica.Electrical.Analog``): a :class:`Pin` carries the
electric potential ``v`` [V] (potential) and the current ``i`` [A] (flow), positive when
it flows *into* the component that owns the pin. A two-pin component's voltage is
``v = p.v - n.v`` and its current ``i = p.i`` flows through it from ``p`` to ``n``; it
absorbs the power ``v*i`` [W] (negative for a source that delivers power).

Parameters may be given as a number or as a parameter of an enclosing component, as in
:mod:`backsim.library.mechanics` (:func:`~backsim.library.mechanics.shared_parameter`),
and declare their physical domain (R, L, C > 0).
"""

from __future__ import annotations

from typing import Literal

from backsim.library.mechanics import ParameterLike, shared_parameter
from backsim.model.component import Component, Connector
from backsim.model.variables import POSITIVE, Variable, der

__all__ = [
    "Capacitor",
    "CurrentSensor",
    "CurrentSource",
    "Ground",
    "Inductor",
    "Pin",
    "PowerSensor",
    "Resistor",
    "TwoPin",
    "VoltageSensor",
    "VoltageSource",
]


class Pin(Connector):
    """Electrical pin: potential ``v`` [V] (potential), current ``i`` [A] (flow).

    ``i`` is positive when it flows into the component owning the pin (Modelica's
    ``Analog.Interfaces.Pin``).
    """

    def __init__(self, name: str):
        super().__init__(name)
        self.v = self.potential("v", unit="V", nominal=10.0, description="electric potential")
        self.i = self.flow("i", unit="A", nominal=1.0, description="current into the pin")


def _pin(component: Component, name: str) -> Pin:
    """A new pin ``name`` of ``component``."""
    pin = Pin(name)
    component.add(pin)
    return pin


class Ground(Component):
    """Ground node (Modelica ``Analog.Basic.Ground``).

    Equation: ``p.v = 0`` [V]; the pin takes whatever current the circuit returns.
    Every circuit needs one, or its potentials are undetermined.
    """

    def __init__(self, name: str):
        super().__init__(name, "ground")
        self.p = _pin(self, "p")
        self.equations(self.p.v == 0.0)


class TwoPin(Component):
    """Base of the components with two pins and one branch (Modelica ``OnePort``).

    Equations::

        v = p.v - n.v        [V]  voltage drop from p to n
        p.i + n.i = 0             (no charge stored in the branch)
        i = p.i              [A]  current through the branch from p to n

    ``signal_input``: ``"v"`` or ``"i"`` makes that variable a signal input (a source
    driven by a signal, Modelica's ``SignalVoltage``/``SignalCurrent``); ``None``
    (default) keeps both internal. ``v_start`` [V], ``i_start`` [A]: start values;
    ``fixed``: ``"v"`` or ``"i"`` makes that one's start value an initial condition (a
    capacitor's voltage, an inductor's current in a forward run).
    """

    def __init__(
        self,
        name: str,
        description: str,
        *,
        signal_input: Literal["v", "i"] | None = None,
        v_start: float = 0.0,
        i_start: float = 0.0,
        fixed: Literal["v", "i"] | None = None,
    ):
        super().__init__(name, description)
        self.p = _pin(self, "p")
        self.n = _pin(self, "n")
        v_kind = self.input if signal_input == "v" else self.variable
        i_kind = self.input if signal_input == "i" else self.variable
        self.v: Variable = v_kind(
            "v",
            unit="V",
            nominal=10.0,
            start=v_start,
            fixed=fixed == "v",
            description="voltage p -> n",
        )
        self.i: Variable = i_kind(
            "i",
            unit="A",
            nominal=1.0,
            start=i_start,
            fixed=fixed == "i",
            description="current p -> n",
        )
        self.equations(
            self.v == self.p.v - self.n.v,
            (self.p.i + self.n.i == 0.0).named("current balance (Kirchhoff)"),
            self.i == self.p.i,
        )


class Resistor(TwoPin):
    """Linear resistor (Modelica ``Analog.Basic.Resistor``, no temperature dependence).

    Equations: ``v = R*i`` (Ohm's law); ``P_loss = v*i`` [W] (dissipated, >= 0).
    ``R`` [Ohm] > 0.
    """

    def __init__(self, name: str, R: ParameterLike):
        super().__init__(name, "resistor")
        self.R = shared_parameter(
            self, "R", R, unit="Ohm", description="resistance", domain=POSITIVE
        )
        self.P_loss = self.variable(
            "P_loss", unit="W", nominal=10.0, description="dissipated power"
        )
        self.equations(
            (self.v == self.R * self.i).named("Ohm's law"),
            (self.P_loss == self.v * self.i).named("resistor power loss"),
        )


class Inductor(TwoPin):
    """Ideal linear inductor (Modelica ``Analog.Basic.Inductor``).

    Equations: ``L*der(i) = v``; ``E_magnetic = L*i^2/2`` [J]. ``L`` [H] > 0.
    ``i_start`` [A], ``fixed=True`` makes it the initial current (a forward run).
    """

    def __init__(self, name: str, L: ParameterLike, *, i_start: float = 0.0, fixed: bool = False):
        super().__init__(name, "inductor", i_start=i_start, fixed="i" if fixed else None)
        self.L = shared_parameter(self, "L", L, unit="H", description="inductance", domain=POSITIVE)
        self.E_magnetic = self.variable(
            "E_magnetic", unit="J", nominal=1.0, description="magnetic energy"
        )
        self.equations(
            (self.L * der(self.i) == self.v).named("induction law"),
            self.E_magnetic == 0.5 * self.L * self.i**2,
        )


class Capacitor(TwoPin):
    """Ideal linear capacitor (Modelica ``Analog.Basic.Capacitor``).

    Equations: ``C*der(v) = i``; ``E_electric = C*v^2/2`` [J]. ``C`` [F] > 0.
    ``v_start`` [V], ``fixed=True`` makes it the initial voltage (a forward run).
    """

    def __init__(self, name: str, C: ParameterLike, *, v_start: float = 0.0, fixed: bool = False):
        super().__init__(name, "capacitor", v_start=v_start, fixed="v" if fixed else None)
        self.C = shared_parameter(
            self, "C", C, unit="F", description="capacitance", domain=POSITIVE
        )
        self.E_electric = self.variable(
            "E_electric", unit="J", nominal=1.0, description="electric field energy"
        )
        self.equations(
            (self.C * der(self.v) == self.i).named("capacitor charge law"),
            self.E_electric == 0.5 * self.C * self.v**2,
        )


class VoltageSource(TwoPin):
    """Ideal voltage source driven by a signal (Modelica ``Sources.SignalVoltage``).

    Signal input ``v`` [V] = ``p.v - n.v`` (``p`` is the + terminal). ``P = -v*i`` [W]:
    the power delivered to the circuit (``i`` flows into ``p``, so a source feeding a
    load has ``i < 0``). In a backward model ``v`` can be freed: it then becomes the
    voltage the prescribed behaviour requires.
    """

    def __init__(self, name: str):
        super().__init__(name, "voltage source", signal_input="v")
        self.P = self.variable("P", unit="W", nominal=10.0, description="delivered power")
        self.equations((self.P == -self.v * self.i).named("delivered power"))


class CurrentSource(TwoPin):
    """Ideal current source driven by a signal (Modelica ``Sources.SignalCurrent``).

    Signal input ``i`` [A], the current through the source from ``p`` to ``n`` (it
    enters the circuit at ``n``). ``P = -v*i`` [W]: the power delivered to the circuit.
    """

    def __init__(self, name: str):
        super().__init__(name, "current source", signal_input="i")
        self.P = self.variable("P", unit="W", nominal=10.0, description="delivered power")
        self.equations((self.P == -self.v * self.i).named("delivered power"))


class VoltageSensor(Component):
    """Ideal voltmeter between pins ``p`` and ``n`` (Modelica ``Sensors.VoltageSensor``).

    Signal output ``v`` [V]; equations ``v = p.v - n.v``, ``p.i = 0``, ``n.i = 0``.
    """

    def __init__(self, name: str):
        super().__init__(name, "voltage sensor")
        self.p = _pin(self, "p")
        self.n = _pin(self, "n")
        self.v: Variable = self.output("v", unit="V", nominal=10.0)
        self.equations(self.v == self.p.v - self.n.v, self.p.i == 0.0, self.n.i == 0.0)


class CurrentSensor(Component):
    """Ideal in-line ammeter from ``p`` to ``n`` (Modelica ``Sensors.CurrentSensor``).

    Signal output ``i`` [A]; equations ``p.v = n.v``, ``p.i + n.i = 0``, ``i = p.i``.
    """

    def __init__(self, name: str):
        super().__init__(name, "current sensor")
        self.p = _pin(self, "p")
        self.n = _pin(self, "n")
        self.i: Variable = self.output("i", unit="A", nominal=1.0)
        self.equations(self.p.v == self.n.v, self.p.i + self.n.i == 0.0, self.i == self.p.i)


class PowerSensor(Component):
    """Ideal power meter (Modelica ``Sensors.PowerSensor``): a current path ``pc`` ->
    ``nc`` in series and a voltage path ``pv`` -> ``nv`` in parallel with the load.

    Equations::

        pc.v = nc.v,   pc.i + nc.i = 0     (ideal ammeter)
        pv.i = 0,      nv.i = 0            (ideal voltmeter)
        P = (pv.v - nv.v)*pc.i             [W]  signal output

    Connected as in Modelica (``pv`` to ``pc``, ``nv`` to the load's other pin), ``P`` is
    the power flowing into the load.
    """

    def __init__(self, name: str):
        super().__init__(name, "power sensor")
        self.pc = _pin(self, "pc")
        self.nc = _pin(self, "nc")
        self.pv = _pin(self, "pv")
        self.nv = _pin(self, "nv")
        self.P: Variable = self.output("P", unit="W", nominal=10.0)
        self.equations(
            self.pc.v == self.nc.v,
            self.pc.i + self.nc.i == 0.0,
            self.pv.i == 0.0,
            self.nv.i == 0.0,
            (self.P == (self.pv.v - self.nv.v) * self.pc.i).named("electric power"),
        )
