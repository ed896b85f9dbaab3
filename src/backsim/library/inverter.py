"""Average-value power converters with conduction and switching losses: an H-bridge for
a DC motor and a three-phase inverter for a machine in dq coordinates.

*Average value*: the quantities are the averages over one switching period, so the
switching ripple is not simulated; the losses it causes are. Pins are those of
:mod:`backsim.library.electrical` (a pin's current is positive into the component), the
dq port that of :mod:`backsim.library.dq`.

Losses of the semiconductors, each device (transistor or diode) described by its
threshold voltage ``V_T0`` [V] and on-resistance ``r_T`` [Ohm], and each half bridge
(*leg*) by its switching energy ``E_sw`` [J] (turn-on plus turn-off, per switching
period) measured at the current ``I_ref`` [A] and DC voltage ``U_ref`` [V]. In each leg
one device conducts the leg current ``i_k`` at any instant, so with ``S1 = sum of mean
|i_k|`` [A] and ``S2 = sum of mean i_k^2`` [A^2] over the legs::

    P_cond = V_T0*S1 + r_T*S2                                  [W]  conduction
    P_sw = f_sw*E_sw*(S1/I_ref)*(u_dc/U_ref)                   [W]  switching
    P_dc = P_ac + P_cond + P_sw                                [W]  power balance

(the switching energy scaled linearly with current and voltage, as datasheets suggest
in the range of use). ``P_dc = u_dc*i_dc`` is the power drawn from the DC side,
``P_ac`` the power delivered to the load (negative while the load regenerates); the
losses are drawn from the DC side, the output voltage stays that of ideal switches. With
``V_T0 = r_T = E_sw = 0`` the converter is ideal: ``P_dc = P_ac``.

``|i|`` is smoothed (:func:`~backsim.library.dq.magnitude` with ``i_small`` [A], within
``i_small`` below the true magnitude, exactly 0 at no current) rather than switched by
an event: the loss then stays differentiable where the current reverses, which a
backward model may have to differentiate, and a current that dwells at zero makes no
chattering events.

Each loss kind is metered (:class:`~backsim.library.energy.EnergyMeter`
``meter_conduction`` and ``meter_switching``), as are the DC and AC energies
(``meter_dc``, ``meter_ac``), and listed in ``books``, an
:class:`~backsim.model.energy.EnergyFlows` named from the converter: a drive that holds
it declares its own ``energy_flows`` and may take these from it
(``converter.books.under("bridge")``). The converter does not declare them as its
``energy_flows``: a model holding it must never report the converter's balance as the
drive's. Limits, reported by the simulator where broken: the current magnitude ``i_abs``
<= ``I_max`` [A], and the modulation (the duty ``d``, or the modulation index ``m``)
within what ``u_dc`` allows.
"""

from __future__ import annotations

import math
from typing import TypedDict, Unpack

from backsim.library.dq import DQPort, dq_power, magnitude
from backsim.library.electrical import Pin
from backsim.library.energy import EnergyMeter
from backsim.library.mechanics import ParameterLike, shared_parameter
from backsim.model.component import Component
from backsim.model.energy import EnergyFlows
from backsim.model.expr import ExprLike
from backsim.model.variables import NON_NEGATIVE, POSITIVE

__all__ = ["AverageInverter", "HBridge", "InverterParameters", "ThreePhaseInverter"]

#: The energies an inverter meters, by the power they integrate (the meters' names).
METERED = ("meter_dc", "meter_ac", "meter_conduction", "meter_switching")


class InverterParameters(TypedDict, total=False):
    """The keyword parameters every converter of this module takes beside ``I_max``
    (:class:`AverageInverter`, where their defaults are)."""

    V_T0: ParameterLike
    r_T: ParameterLike
    E_sw: ParameterLike
    f_sw: ParameterLike
    I_ref: ParameterLike
    U_ref: ParameterLike
    i_small: ParameterLike
    nominal: float


class AverageInverter(Component):
    """What every average-value converter of this module has: the DC side, the loss
    parameters, the loss powers, the meters and the current limit (module docstring).

    DC pins ``dc_p`` (+) and ``dc_n``. Equations::

        u_dc = dc_p.v - dc_n.v,  dc_p.i + dc_n.i = 0,  i_dc = dc_p.i     [V], [A]
        P_dc = u_dc*i_dc                                                 [W]  drawn

    and, written by a subclass through :meth:`book_losses`, the losses and the power
    balance. Parameters (keyword): ``V_T0`` [V] >= 0, ``r_T`` [Ohm] >= 0, ``E_sw`` [J]
    >= 0 (0 each by default: an ideal converter), ``f_sw`` [Hz] > 0 (10 kHz), ``I_ref``
    [A] > 0 and ``U_ref`` [V] > 0 (where ``E_sw`` was measured; 1 each by default),
    ``I_max`` [A] > 0 the upper limit of ``i_abs``, ``i_small`` [A] > 0 the smoothing of
    ``|i|`` (1e-3). ``nominal`` [J] scales the metered energies.
    """

    def __init__(
        self,
        name: str,
        description: str,
        *,
        I_max: ParameterLike,
        V_T0: ParameterLike = 0.0,
        r_T: ParameterLike = 0.0,
        E_sw: ParameterLike = 0.0,
        f_sw: ParameterLike = 10e3,
        I_ref: ParameterLike = 1.0,
        U_ref: ParameterLike = 1.0,
        i_small: ParameterLike = 1e-3,
        nominal: float = 1e3,
    ):
        super().__init__(name, description)
        par, pos, nonneg = shared_parameter, POSITIVE, NON_NEGATIVE
        self.V_T0 = par(self, "V_T0", V_T0, unit="V", description="threshold", domain=nonneg)
        self.r_T = par(self, "r_T", r_T, unit="Ohm", description="on-resistance", domain=nonneg)
        self.E_sw = par(self, "E_sw", E_sw, unit="J", description="switching energy", domain=nonneg)
        self.f_sw = par(self, "f_sw", f_sw, unit="Hz", description="switching rate", domain=pos)
        self.I_ref = par(self, "I_ref", I_ref, unit="A", description="E_sw current", domain=pos)
        self.U_ref = par(self, "U_ref", U_ref, unit="V", description="E_sw voltage", domain=pos)
        self.I_max = par(self, "I_max", I_max, unit="A", description="current limit", domain=pos)
        self.i_small = par(
            self, "i_small", i_small, unit="A", description="smoothing of |i|", domain=pos
        )
        self.dc_p = Pin("dc_p")
        self.add(self.dc_p)
        self.dc_n = Pin("dc_n")
        self.add(self.dc_n)
        self.u_dc = self.variable("u_dc", unit="V", nominal=100.0, description="DC voltage")
        self.i_dc = self.variable("i_dc", unit="A", nominal=1.0, description="DC current in")
        self.i_abs = self.variable(
            "i_abs", unit="A", nominal=1.0, max=self.I_max, description="current magnitude"
        )
        self.P_dc = self.variable("P_dc", unit="W", nominal=1e2, description="power from DC")
        self.P_ac = self.variable("P_ac", unit="W", nominal=1e2, description="power to load")
        self.P_cond = self.variable("P_cond", unit="W", nominal=1.0, description="conduction")
        self.P_sw = self.variable("P_sw", unit="W", nominal=1.0, description="switching")
        self.P_loss = self.variable("P_loss", unit="W", nominal=1.0, description="all losses")
        self.equations(
            (self.u_dc == self.dc_p.v - self.dc_n.v).named("DC voltage"),
            (self.dc_p.i + self.dc_n.i == 0.0).named("DC current balance"),
            self.i_dc == self.dc_p.i,
            (self.P_dc == self.u_dc * self.i_dc).named("DC power"),
        )
        powers = (self.P_dc, self.P_ac, self.P_cond, self.P_sw)
        for meter_name, power in zip(METERED, powers, strict=True):
            meter = EnergyMeter(meter_name, nominal=nominal)
            self.add(meter)
            self.equations((meter.P == power).named(f"{meter_name}: {power.description}"))
        #: The converter's own energy balance (module docstring), not the drive's.
        self.books = EnergyFlows(
            energy_in="meter_dc.E",
            energy_out="meter_ac.E",
            losses={"conduction": "meter_conduction.E", "switching": "meter_switching.E"},
        )

    def book_losses(self, S1: ExprLike, S2: ExprLike) -> None:
        """Write the losses and the power balance (module docstring) for the sums over
        the legs ``S1`` of the mean ``|i_k|`` [A] and ``S2`` of the mean ``i_k^2`` [A^2]."""
        self.equations(
            (self.P_cond == self.V_T0 * S1 + self.r_T * S2).named("conduction losses"),
            (
                self.P_sw == self.f_sw * self.E_sw * (S1 / self.I_ref) * (self.u_dc / self.U_ref)
            ).named("switching losses"),
            (self.P_loss == self.P_cond + self.P_sw).named("inverter losses"),
            (self.P_dc == self.P_ac + self.P_loss).named("inverter power balance"),
        )


class HBridge(AverageInverter):
    """Four-quadrant chopper (H-bridge, two legs, bipolar PWM) feeding a DC motor.

    DC pins ``dc_p``, ``dc_n``; output pins ``ac_p``, ``ac_n``; signal input the duty
    ``d`` [1], limited to [-1, 1] (the modulation limit: ``|v| <= u_dc``). Freed in a
    backward run, it is the duty the load needs. Equations::

        v = ac_p.v - ac_n.v = d*u_dc                       [V]  output voltage
        ac_p.v + ac_n.v = dc_p.v + dc_n.v                        (centred on the DC side)
        i = -ac_p.i                                        [A]  output current, into the load
        P_ac = v*i                                         [W]
        i_abs = |i| (smoothed),  i_abs <= I_max            [A]

    The output feeds a two-pin load (a motor's armature), whose current returns at
    ``ac_n`` (``ac_n.i = -ac_p.i``, said by the load); the output potentials follow the
    DC side, so the output must not be grounded as well.
    Both legs carry ``|i|``, so ``S1 = 2*i_abs`` and ``S2 = 2*i^2`` (module docstring):
    the current flows through two devices in series. Parameters as
    :class:`AverageInverter`.
    """

    def __init__(self, name: str, *, I_max: ParameterLike, **options: Unpack[InverterParameters]):
        super().__init__(name, "H-bridge (average value)", I_max=I_max, **options)
        self.ac_p = Pin("ac_p")
        self.add(self.ac_p)
        self.ac_n = Pin("ac_n")
        self.add(self.ac_n)
        self.d = self.input(
            "d", unit="1", nominal=1.0, min=-1.0, max=1.0, description="duty (modulation)"
        )
        self.v = self.variable("v", unit="V", nominal=10.0, description="output voltage")
        self.i = self.variable("i", unit="A", nominal=1.0, description="output current")
        self.equations(
            (self.v == self.ac_p.v - self.ac_n.v).named("output voltage"),
            (self.v == self.d * self.u_dc).named("H-bridge modulation"),
            (self.ac_p.v + self.ac_n.v == self.dc_p.v + self.dc_n.v).named("common mode"),
            self.i == -self.ac_p.i,
            (self.P_ac == self.v * self.i).named("output power"),
            (self.i_abs == magnitude(self.i, delta=self.i_small)).named("current magnitude"),
        )
        self.book_losses(2.0 * self.i_abs, 2.0 * self.i**2)


class ThreePhaseInverter(AverageInverter):
    """Three-phase two-level inverter (three legs, space-vector modulation) feeding a
    machine in dq coordinates (:class:`~backsim.library.pmsm.PMSM`).

    DC pins ``dc_p``, ``dc_n``; the dq port ``ac`` (its currents flow into the inverter,
    so ``i_d = -ac.i_d`` is the current it delivers). The voltages are what the
    machine's ideal current loop commands: no equation on them here. Equations::

        v_d = ac.v_d,  v_q = ac.v_q,  i_d = -ac.i_d,  i_q = -ac.i_q     [V], [A]
        P_ac = 3/2*(v_d*i_d + v_q*i_q)                                  [W]  to the machine
        i_abs = |i_dq| (smoothed),  i_abs <= I_max                      [A]  phase amplitude
        v_abs = |v_dq| (smoothed by v_small [V])                        [V]  phase amplitude
        m = sqrt(3)*v_abs/u_dc,  m <= 1                                 [1]  modulation index

    ``m <= 1`` is the linear range of space-vector modulation (a phase amplitude of
    ``u_dc/sqrt(3)``). Averaged over an electrical period of sinusoidal phase currents
    of amplitude ``i_abs``, each leg carries a mean ``|i_k| = 2*i_abs/pi`` and a mean
    ``i_k^2 = i_abs^2/2``: ``S1 = 6*i_abs/pi``, ``S2 = 3/2*(i_d^2 + i_q^2)`` (module
    docstring). This average is the loss at speed; at standstill (DC phase currents) the
    real loss depends on the rotor angle. Parameters as :class:`AverageInverter`, and
    ``v_small`` [V] > 0 (1e-3).
    """

    def __init__(
        self,
        name: str,
        *,
        I_max: ParameterLike,
        v_small: ParameterLike = 1e-3,
        **options: Unpack[InverterParameters],
    ):
        description = "three-phase inverter (average value)"
        super().__init__(name, description, I_max=I_max, **options)
        self.v_small = shared_parameter(
            self, "v_small", v_small, unit="V", description="smoothing of |v|", domain=POSITIVE
        )
        self.ac = DQPort("ac")
        self.add(self.ac)
        self.i_d = self.variable("i_d", unit="A", nominal=1.0, description="d current out")
        self.i_q = self.variable("i_q", unit="A", nominal=1.0, description="q current out")
        self.v_d = self.variable("v_d", unit="V", nominal=10.0, description="d voltage")
        self.v_q = self.variable("v_q", unit="V", nominal=10.0, description="q voltage")
        self.v_abs = self.variable("v_abs", unit="V", nominal=10.0, description="|v_dq|")
        self.m = self.variable("m", unit="1", nominal=1.0, max=1.0, description="modulation index")
        i_d, i_q, v_d, v_q = self.i_d, self.i_q, self.v_d, self.v_q
        self.equations(
            self.v_d == self.ac.v_d,
            self.v_q == self.ac.v_q,
            self.i_d == -self.ac.i_d,
            self.i_q == -self.ac.i_q,
            (self.P_ac == dq_power(v_d, v_q, i_d, i_q)).named("power to the machine"),
            (self.i_abs == magnitude(i_d, i_q, delta=self.i_small)).named("current amplitude"),
            (self.v_abs == magnitude(v_d, v_q, delta=self.v_small)).named("voltage amplitude"),
            (self.m * self.u_dc == math.sqrt(3.0) * self.v_abs).named("modulation index"),
        )
        self.book_losses(6.0 / math.pi * self.i_abs, 1.5 * (i_d**2 + i_q**2))
