"""Analog electrical circuits: pins, ground, R, L, C, signal-driven sources, sensors,
ideal diode and switch (event-based and smooth), a DC link with braking resistor, and an
energy meter.

Sign conventions (Modelica's ``Modelica.Electrical.Analog``): a :class:`Pin` carries the
electric potential ``v`` [V] (potential) and the current ``i`` [A] (flow), positive when
it flows *into* the component that owns the pin. A two-pin component's voltage is
``v = p.v - n.v`` and its current ``i = p.i`` flows through it from ``p`` to ``n``; it
absorbs the power ``v*i`` [W] (negative for a source that delivers power).

Parameters may be given as a number or as a parameter of an enclosing component, as in
:mod:`backsim.library.mechanics` (:func:`~backsim.library.mechanics.shared_parameter`),
and declare their physical domain (R, L, C > 0).

The ideal diode and switch are *event-based*, not smoothed: each is a piecewise-linear
conductance written with ``if_else`` on its voltage (diode) or control signal (switch).
Both branches are equal where the diode switches (``i = 0`` at ``v = 0``), so the
characteristic is continuous; the compiler locks the relation into a mode and the
simulator stops at each sign change and restarts in the other branch (an event, as a
Modelica tool handles ``IdealDiode``). This keeps the exact on/off characteristic (no
smoothing parameter that would leak current or distort the closed forms) at the price
of one event per switching.

:class:`SmoothDiode` and :class:`SmoothSwitch` are the *smooth* variants: the same two
conductances ``1/Ron`` and ``Goff``, blended by a tanh over a small width instead of
switched (:func:`blended_conductance`). No event, and differentiable, so that index
reduction may differentiate them and a chattering switch costs nothing; the price is a
transition band where the element is neither on nor off.
"""

from __future__ import annotations

from typing import Literal

from backsim.library.energy import EnergyMeter, split_by_direction
from backsim.library.mechanics import ParameterLike, shared_parameter
from backsim.model.component import Component, Connector, ModelError
from backsim.model.expr import Expr, ExprLike
from backsim.model.functions import if_else, max, tanh
from backsim.model.variables import NON_NEGATIVE, POSITIVE, Parameter, Variable, der

__all__ = [
    "Capacitor",
    "ConstantVoltage",
    "CurrentSensor",
    "CurrentSource",
    "DCLink",
    "ElectricalEnergyMeter",
    "Ground",
    "IdealDiode",
    "IdealSwitch",
    "Inductor",
    "Pin",
    "PowerSensor",
    "Resistor",
    "SmoothDiode",
    "SmoothSwitch",
    "TwoPin",
    "VoltageSensor",
    "VoltageSource",
    "blended_conductance",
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


class ConstantVoltage(TwoPin):
    """Ideal constant voltage source, a supply (Modelica ``Sources.ConstantVoltage``).

    ``v = V`` [V] (``p`` the + terminal), whatever current the circuit takes or gives
    back: a supply that accepts regenerated energy (a battery, an active front end).
    ``P = -v*i`` [W]: the power delivered to the circuit (negative while the circuit
    sends energy back). ``V`` [V] > 0.
    """

    def __init__(self, name: str, V: ParameterLike):
        super().__init__(name, "constant voltage source")
        self.V = shared_parameter(self, "V", V, unit="V", description="voltage", domain=POSITIVE)
        self.P = self.variable("P", unit="W", nominal=10.0, description="delivered power")
        self.equations(
            (self.v == self.V).named("supply voltage"),
            (self.P == -self.v * self.i).named("delivered power"),
        )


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


def _conductance_parameters(
    component: TwoPin, Ron: ParameterLike, Goff: ParameterLike
) -> tuple[Parameter, Parameter]:
    """The on-resistance ``Ron`` [Ohm] > 0 and off-conductance ``Goff`` [S] >= 0 of an
    ideal switching element; ModelError if both are numbers and ``Ron*Goff >= 1`` (the
    element would conduct better off than on)."""
    if isinstance(Ron, float | int) and isinstance(Goff, float | int) and Ron * Goff >= 1.0:
        raise ModelError(
            f"{component.path_or_name}: Ron*Goff = {Ron * Goff:g} must be < 1 (the element "
            "would conduct better open than closed)"
        )
    ron = shared_parameter(
        component, "Ron", Ron, unit="Ohm", description="on-resistance", domain=POSITIVE
    )
    goff = shared_parameter(
        component, "Goff", Goff, unit="S", description="off-conductance", domain=NON_NEGATIVE
    )
    return ron, goff


class IdealDiode(TwoPin):
    """Ideal diode, piecewise linear (Modelica ``Analog.Ideal.IdealDiode``, ``Vknee = 0``).

    Equation: ``i = if v > 0 then v/Ron else Goff*v`` [A]: conducting (on-resistance
    ``Ron`` [Ohm] > 0) in the forward direction ``p -> n``, leaking ``Goff`` [S] >= 0 in
    reverse. Event-based (module docstring): the switch is at ``v = 0``, where both
    branches give ``i = 0``. ``P_loss = v*i`` [W] >= 0. Defaults as Modelica's
    (``Ron = 1e-5``, ``Goff = 1e-5``).
    """

    def __init__(self, name: str, Ron: ParameterLike = 1e-5, Goff: ParameterLike = 1e-5):
        super().__init__(name, "ideal diode")
        self.Ron, self.Goff = _conductance_parameters(self, Ron, Goff)
        self.P_loss = self.variable(
            "P_loss", unit="W", nominal=10.0, description="dissipated power"
        )
        self.equations(
            (self.i == if_else(self.v > 0.0, self.v / self.Ron, self.Goff * self.v)).named(
                "diode characteristic"
            ),
            (self.P_loss == self.v * self.i).named("diode power loss"),
        )


class IdealSwitch(TwoPin):
    """Ideal switch controlled by a signal (Modelica ``Analog.Ideal.IdealClosingSwitch``
    with a real control: closed where ``control > 0.5``).

    Signal input ``control`` [1]. Equation: ``i = if control > 0.5 then v/Ron else
    Goff*v`` [A]; ``Ron`` [Ohm] > 0, ``Goff`` [S] >= 0 (defaults as Modelica's, 1e-5).
    Event-based: the simulator stops where ``control`` crosses 0.5 (a prescribed step is a
    breakpoint anyway). ``P_loss = v*i`` [W] >= 0.
    """

    def __init__(self, name: str, Ron: ParameterLike = 1e-5, Goff: ParameterLike = 1e-5):
        super().__init__(name, "ideal switch")
        self.Ron, self.Goff = _conductance_parameters(self, Ron, Goff)
        self.control = self.input(
            "control", unit="1", nominal=1.0, description="closed where > 0.5"
        )
        self.P_loss = self.variable(
            "P_loss", unit="W", nominal=10.0, description="dissipated power"
        )
        self.equations(
            (self.i == if_else(self.control > 0.5, self.v / self.Ron, self.Goff * self.v)).named(
                "switch characteristic"
            ),
            (self.P_loss == self.v * self.i).named("switch power loss"),
        )


def blended_conductance(Ron: ExprLike, Goff: ExprLike, x: ExprLike) -> Expr:
    """``Goff + (1/Ron - Goff)*(1 + tanh(x))/2`` [S]: the conductance of a smooth
    switching element at the dimensionless distance ``x`` from its switching point.

    ``1/Ron`` (on) for ``x >> 1``, ``Goff`` (off) for ``x << -1``, their mean at
    ``x = 0``. The weight of the on conductance, ``(1 + tanh(x))/2``, differs from 1 (0)
    by about ``exp(-2*|x|)``: 1 % at ``|x| = 2.3``, 1e-6 at ``|x| = 6.9``. On, that is
    the relative error; off, the remaining ``exp(2*x)/Ron`` adds to ``Goff``, relatively
    ``1/(Ron*Goff)`` times more. ``Ron`` [Ohm] > 0, ``Goff`` [S] >= 0.
    """
    return Goff + (1.0 / Ron - Goff) * (1.0 + tanh(x)) / 2.0


class SmoothDiode(TwoPin):
    """Diode with a smooth on/off characteristic (no event; compare :class:`IdealDiode`).

    Equation (:func:`blended_conductance`)::

        i = v*(Goff + (1/Ron - Goff)*(1 + tanh(v/V_smooth))/2)        [A]

    so ``i = v/Ron`` forward (``v >> V_smooth``), ``i = Goff*v`` in reverse (``v <<
    -V_smooth``), and ``i = 0`` at ``v = 0``. The element is passive everywhere
    (``P_loss = v*i = v^2*G >= 0`` [W]). Around ``v = 0``, within a few ``V_smooth``
    [V] > 0, it conducts both ways (``1/(2*Ron)`` at ``v = 0``): choose ``V_smooth``
    well below the reverse voltage it must block. Defaults: ``Ron = 1e-5``, ``Goff =
    1e-5`` (as :class:`IdealDiode`), ``V_smooth = 1e-3``.
    """

    def __init__(
        self,
        name: str,
        Ron: ParameterLike = 1e-5,
        Goff: ParameterLike = 1e-5,
        V_smooth: ParameterLike = 1e-3,
    ):
        super().__init__(name, "smooth diode")
        self.Ron, self.Goff = _conductance_parameters(self, Ron, Goff)
        self.V_smooth = shared_parameter(
            self, "V_smooth", V_smooth, unit="V", description="transition width", domain=POSITIVE
        )
        self.P_loss = self.variable(
            "P_loss", unit="W", nominal=10.0, description="dissipated power"
        )
        G = blended_conductance(self.Ron, self.Goff, self.v / self.V_smooth)
        self.equations(
            (self.i == G * self.v).named("smooth diode characteristic"),
            (self.P_loss == self.v * self.i).named("diode power loss"),
        )


class SmoothSwitch(TwoPin):
    """Switch controlled by a signal, with a smooth on/off transition (no event;
    compare :class:`IdealSwitch`).

    Signal input ``control`` [1], closed for ``control > 0.5``. Equation
    (:func:`blended_conductance`)::

        i = v*(Goff + (1/Ron - Goff)*(1 + tanh((control - 0.5)/c_smooth))/2)   [A]

    ``Ron`` [Ohm] > 0, ``Goff`` [S] >= 0 (defaults 1e-5, as :class:`IdealSwitch`),
    ``c_smooth`` [1] > 0 the width of the transition in the control (default 0.01: a
    control of 0 or 1 is off or on to machine precision). ``P_loss = v*i`` [W] >= 0.
    """

    def __init__(
        self,
        name: str,
        Ron: ParameterLike = 1e-5,
        Goff: ParameterLike = 1e-5,
        c_smooth: ParameterLike = 0.01,
    ):
        super().__init__(name, "smooth switch")
        self.Ron, self.Goff = _conductance_parameters(self, Ron, Goff)
        self.c_smooth = shared_parameter(
            self, "c_smooth", c_smooth, unit="1", description="transition width", domain=POSITIVE
        )
        self.control = self.input(
            "control", unit="1", nominal=1.0, description="closed where > 0.5"
        )
        self.P_loss = self.variable(
            "P_loss", unit="W", nominal=10.0, description="dissipated power"
        )
        G = blended_conductance(self.Ron, self.Goff, (self.control - 0.5) / self.c_smooth)
        self.equations(
            (self.i == G * self.v).named("smooth switch characteristic"),
            (self.P_loss == self.v * self.i).named("switch power loss"),
        )


class DCLink(TwoPin):
    """DC link: a stiff supply ``U_dc`` [V] that cannot take energy back, and a braking
    resistor ``R_brake`` [Ohm] that takes it instead (average-value brake chopper).

    ``p`` is the + terminal; ``i = p.i`` flows into the link at ``p``, so a link feeding
    a drive has ``i < 0`` and a regenerating drive drives ``i > 0``. Equations::

        v = U_dc                                 [V]  link voltage, held
        i_brake = max(i, 0)                      [A]  diode-like: only returned current
        i_supply = i_brake - i                   [A]  delivered by the supply, >= 0
        P_supply = U_dc*i_supply                 [W]  drawn from the supply, >= 0
        P_brake = U_dc*i_brake                   [W]  dissipated in R_brake, >= 0
        d_brake = R_brake*i_brake/U_dc           [1]  chopper duty, max 1

    The supply is behind a diode (a rectifier): current flowing back switches the brake
    in, at the kink ``i = 0`` (an event). The chopper holds the link at ``U_dc`` by
    switching ``R_brake`` with duty ``d_brake`` (average value: ``U_dc**2*d/R_brake =
    U_dc*i_brake``), so all regenerated energy is dissipated there; ``d_brake > 1`` (a
    returned current above ``U_dc/R_brake``) is beyond the resistor and is reported as a
    broken limit. ``U_dc``, ``R_brake`` > 0.
    """

    def __init__(self, name: str, U_dc: ParameterLike, R_brake: ParameterLike):
        super().__init__(name, "DC link")
        self.U_dc = shared_parameter(
            self, "U_dc", U_dc, unit="V", description="supply voltage", domain=POSITIVE
        )
        self.R_brake = shared_parameter(
            self, "R_brake", R_brake, unit="Ohm", description="braking resistor", domain=POSITIVE
        )
        self.i_brake = self.variable(
            "i_brake", unit="A", nominal=1.0, description="current into the braking resistor"
        )
        self.i_supply = self.variable(
            "i_supply", unit="A", nominal=1.0, description="current delivered by the supply"
        )
        self.P_supply = self.variable(
            "P_supply", unit="W", nominal=10.0, description="power drawn from the supply"
        )
        self.P_brake = self.variable(
            "P_brake", unit="W", nominal=10.0, description="power dissipated in R_brake"
        )
        self.d_brake = self.variable(
            "d_brake", unit="1", nominal=1.0, max=1.0, description="brake chopper duty"
        )
        self.equations(
            (self.v == self.U_dc).named("link voltage"),
            (self.i_brake == max(self.i, 0.0)).named("brake diode"),
            (self.i_supply == self.i_brake - self.i).named("supply current"),
            (self.P_supply == self.U_dc * self.i_supply).named("supply power"),
            (self.P_brake == self.U_dc * self.i_brake).named("braking power"),
            (self.d_brake * self.U_dc == self.R_brake * self.i_brake).named("chopper duty"),
        )


class ElectricalEnergyMeter(PowerSensor):
    """A :class:`PowerSensor` (pins ``pc``, ``nc``, ``pv``, ``nv``, power ``P`` [W] into
    the load) that also meters the energies [J] of that power path::

        P_drawn = max(P, 0),  P_regen = max(-P, 0)            [W]
        net.E = integral of P                                  [J]  net electric energy
        drawn.E = integral of P_drawn                          [J]  energy drawn by the load
        regen.E = integral of P_regen                          [J]  energy it sent back

    so that ``net.E = drawn.E - regen.E``. The three integrals are
    :class:`~backsim.library.energy.EnergyMeter` sub-components, the split by direction
    that of :func:`~backsim.library.energy.split_by_direction`; the kinks of ``max`` at
    ``P = 0`` are events. ``nominal`` [J] scales the energies for the solver.
    """

    def __init__(self, name: str, *, nominal: float = 1e3):
        super().__init__(name)
        self.description = "electrical energy meter"
        self.net = EnergyMeter("net", nominal=nominal)
        self.add(self.net)
        self.connect(self.P, self.net.P)
        self.P_drawn, self.P_regen, self.drawn, self.regen = split_by_direction(
            self, self.P, nominal=nominal
        )
