"""Rotational mechanics: flanges, inertias, springs, dampers, torques, sensors, gears, screws.

Sign conventions (Modelica's ``Modelica.Mechanics.Rotational``): a :class:`Flange`
carries the absolute angle ``phi`` [rad] (potential) and the cut torque ``tau`` [N.m]
(flow), positive when it acts *into* the component that owns the flange. The torque a
component exerts on the body attached to its flange is therefore ``-flange.tau``.

Parameters are given as a number or as a parameter of an enclosing component, with a
physical domain, exactly as in :mod:`backsim.library.mechanics` (see
:func:`~backsim.library.mechanics.shared_parameter`).

:class:`IdealScrew` converts between this domain and the translational one of
:mod:`backsim.library.mechanics`.
"""

from __future__ import annotations

import math

from backsim.library import mechanics
from backsim.library.mechanics import ParameterLike, shared_parameter, stribeck
from backsim.model.component import Component, Connector
from backsim.model.expr import Expr, ExprLike
from backsim.model.functions import exp, log, tanh
from backsim.model.variables import FRACTION, NON_NEGATIVE, POSITIVE, Parameter, Variable, der

__all__ = [
    "AngleSensor",
    "BearingFriction",
    "Damper",
    "Fixed",
    "Flange",
    "GearWithEfficiency",
    "IdealGear",
    "IdealScrew",
    "Inertia",
    "ScrewWithEfficiency",
    "SpeedSensor",
    "SpeedSource",
    "Spring",
    "TorqueSource",
    "efficiency_factor",
]


class Flange(Connector):
    """Rotational flange: angle ``phi`` [rad] (potential), torque ``tau`` [N.m] (flow).

    ``tau`` is positive when it acts into the component owning the flange (Modelica's
    ``Rotational.Interfaces.Flange_a/_b``).
    """

    def __init__(self, name: str):
        super().__init__(name)
        self.phi = self.potential("phi", unit="rad", nominal=1.0, description="angle")
        self.tau = self.flow("tau", unit="N.m", nominal=1.0, description="cut torque")


def _two_flanges(component: Component) -> tuple[Flange, Flange]:
    """Add ``flange_a`` and ``flange_b`` to ``component`` and return them."""
    flange_a, flange_b = Flange("flange_a"), Flange("flange_b")
    component.add(flange_a)
    component.add(flange_b)
    return flange_a, flange_b


class Inertia(Component):
    """Rigid rotating body with two flanges (Modelica ``Rotational.Components.Inertia``).

    Equations::

        flange_a.phi = phi,   flange_b.phi = phi
        w = der(phi)                                  [rad/s]
        J*der(w) = flange_a.tau + flange_b.tau        (Euler's law of rotation)
        E_kinetic = J*w^2/2                           [J]

    ``J`` [kg.m^2] > 0. ``phi_start`` [rad], ``w_start`` [rad/s]: start values;
    ``fixed=True`` makes them initial conditions.
    """

    def __init__(
        self,
        name: str,
        J: ParameterLike = 1.0,
        *,
        phi_start: float = 0.0,
        w_start: float = 0.0,
        fixed: bool = False,
    ):
        super().__init__(name, "rotational inertia")
        self.J = shared_parameter(
            self, "J", J, unit="kg.m^2", description="moment of inertia", domain=POSITIVE
        )
        self.flange_a, self.flange_b = _two_flanges(self)
        self.phi = self.variable("phi", unit="rad", nominal=1.0, start=phi_start, fixed=fixed)
        self.w = self.variable("w", unit="rad/s", nominal=10.0, start=w_start, fixed=fixed)
        self.E_kinetic = self.variable(
            "E_kinetic", unit="J", nominal=1.0, description="kinetic energy"
        )
        self.equations(
            self.flange_a.phi == self.phi,
            self.flange_b.phi == self.phi,
            (der(self.phi) == self.w).named("angular velocity"),
            (self.J * der(self.w) == self.flange_a.tau + self.flange_b.tau).named(
                "torque balance (Euler)"
            ),
            (self.E_kinetic == 0.5 * self.J * self.w**2).named("kinetic energy"),
        )


class Fixed(Component):
    """Flange fixed at ``phi0`` [rad] (Modelica ``Rotational.Components.Fixed``).

    Equation: ``flange.phi = phi0``; the flange takes whatever torque the rest exerts.
    """

    def __init__(self, name: str, phi0: ParameterLike = 0.0):
        super().__init__(name, "fixed flange")
        self.phi0 = shared_parameter(self, "phi0", phi0, unit="rad", description="fixed angle")
        self.flange = Flange("flange")
        self.add(self.flange)
        self.equations(self.flange.phi == self.phi0)


class Spring(Component):
    """Linear torsional spring (Modelica ``Rotational.Components.Spring``).

    Equations::

        phi_rel = flange_b.phi - flange_a.phi         [rad]
        tau = c*(phi_rel - phi_rel0)                  [N.m]  (twist positive)
        flange_b.tau = tau,   flange_a.tau = -tau
        E_potential = c*(phi_rel - phi_rel0)^2/2      [J]

    ``c`` [N.m/rad] > 0, ``phi_rel0`` [rad] untwisted relative angle.
    """

    def __init__(self, name: str, c: ParameterLike, phi_rel0: ParameterLike = 0.0):
        super().__init__(name, "torsional spring")
        self.c = shared_parameter(
            self, "c", c, unit="N.m/rad", description="torsional stiffness", domain=POSITIVE
        )
        self.phi_rel0 = shared_parameter(
            self, "phi_rel0", phi_rel0, unit="rad", description="untwisted relative angle"
        )
        self.flange_a, self.flange_b = _two_flanges(self)
        self.phi_rel = self.variable("phi_rel", unit="rad", nominal=1.0)
        self.tau = self.variable("tau", unit="N.m", nominal=1.0, description="spring torque")
        self.E_potential = self.variable("E_potential", unit="J", nominal=1.0)
        twist = self.phi_rel - self.phi_rel0
        self.equations(
            self.phi_rel == self.flange_b.phi - self.flange_a.phi,
            (self.tau == self.c * twist).named("Hooke's law (torsion)"),
            self.flange_b.tau == self.tau,
            self.flange_a.tau == -self.tau,
            self.E_potential == 0.5 * self.c * twist**2,
        )


class Damper(Component):
    """Linear rotational damper (Modelica ``Rotational.Components.Damper``).

    Equations::

        w_rel = der(flange_b.phi) - der(flange_a.phi) [rad/s]
        tau = d*w_rel                                 [N.m]
        flange_b.tau = tau,   flange_a.tau = -tau
        P_loss = tau*w_rel                            [W]  (dissipated, >= 0)

    ``d`` [N.m.s/rad] >= 0. The damper adds no state of its own.
    """

    def __init__(self, name: str, d: ParameterLike):
        super().__init__(name, "rotational damper")
        self.d = shared_parameter(
            self, "d", d, unit="N.m.s/rad", description="rotational damping", domain=NON_NEGATIVE
        )
        self.flange_a, self.flange_b = _two_flanges(self)
        self.w_rel = self.variable("w_rel", unit="rad/s", nominal=10.0)
        self.tau = self.variable("tau", unit="N.m", nominal=1.0, description="damper torque")
        self.P_loss = self.variable("P_loss", unit="W", nominal=1e2)
        self.equations(
            self.w_rel == der(self.flange_b.phi) - der(self.flange_a.phi),
            (self.tau == self.d * self.w_rel).named("viscous damping (rotational)"),
            self.flange_b.tau == self.tau,
            self.flange_a.tau == -self.tau,
            self.P_loss == self.tau * self.w_rel,
        )


class TorqueSource(Component):
    """A prescribed torque driving the attached body in +phi (Modelica ``Sources.Torque``).

    Signal input ``tau`` [N.m]. Equations: ``flange.tau = -tau``; ``w = der(flange.phi)``;
    ``P = tau*w`` [W] mechanical power delivered. In a backward model ``tau`` is left free:
    it then becomes the torque the motion requires.
    """

    def __init__(self, name: str):
        super().__init__(name, "torque source")
        self.tau = self.input("tau", unit="N.m", nominal=1.0, description="driving torque")
        self.flange = Flange("flange")
        self.add(self.flange)
        self.w = self.variable("w", unit="rad/s", nominal=10.0)
        self.P = self.variable("P", unit="W", nominal=1e2, description="delivered power")
        self.equations(
            self.flange.tau == -self.tau,
            self.w == der(self.flange.phi),
            (self.P == self.tau * self.w).named("torque source power"),
        )


class AngleSensor(Component):
    """Ideal angle sensor (Modelica ``Rotational.Sensors.AngleSensor``).

    Signal output ``phi`` [rad]; equations ``phi = flange.phi``, ``flange.tau = 0``.
    """

    def __init__(self, name: str):
        super().__init__(name, "angle sensor")
        self.flange = Flange("flange")
        self.add(self.flange)
        self.phi: Variable = self.output("phi", unit="rad", nominal=1.0)
        self.equations(self.phi == self.flange.phi, self.flange.tau == 0.0)


class SpeedSensor(Component):
    """Ideal speed sensor (Modelica ``Rotational.Sensors.SpeedSensor``).

    Signal output ``w`` [rad/s]; equations ``w = der(flange.phi)``, ``flange.tau = 0``.
    """

    def __init__(self, name: str):
        super().__init__(name, "speed sensor")
        self.flange = Flange("flange")
        self.add(self.flange)
        self.w: Variable = self.output("w", unit="rad/s", nominal=10.0)
        self.equations(self.w == der(self.flange.phi), self.flange.tau == 0.0)


class SpeedSource(Component):
    """A prescribed speed imposed on a flange (Modelica ``Sources.Speed`` with exact=true).

    Signal input ``w`` [rad/s]. Equations: ``der(phi) = w``, ``flange.phi = phi``;
    ``tau = -flange.tau`` [N.m], the torque the source must deliver to keep the speed;
    ``P = tau*w`` [W] the power it delivers. ``phi_start`` [rad]: the start angle, an
    initial condition (the angle is the integral of the prescribed speed).
    """

    def __init__(self, name: str, *, phi_start: float = 0.0):
        super().__init__(name, "speed source")
        self.w = self.input("w", unit="rad/s", nominal=10.0, description="imposed speed")
        self.flange = Flange("flange")
        self.add(self.flange)
        self.phi = self.variable("phi", unit="rad", nominal=1.0, start=phi_start, fixed=True)
        self.tau = self.variable("tau", unit="N.m", nominal=1.0, description="driving torque")
        self.P = self.variable("P", unit="W", nominal=1e2, description="delivered power")
        self.equations(
            self.flange.phi == self.phi,
            (der(self.phi) == self.w).named("imposed speed"),
            self.tau == -self.flange.tau,
            (self.P == self.tau * self.w).named("speed source power"),
        )


class BearingFriction(Component):
    """Speed-dependent friction of a shaft against ground: the paper's Stribeck law.

    The rotational twin of :class:`backsim.library.mechanics.StribeckFriction` (paper
    eqs. 22-24), torques instead of forces. Equations::

        w = der(flange.phi)                                         [rad/s]
        S(w) = (2/pi)*atan(gamma*w)                                 (smooth sign)
        tau_f = sigma*w + S(w)*(tau_c0 + tau_s0*exp(-w*S(w)/w_s))   [N.m]
        flange.tau = tau_f              (the shaft feels -tau_f: friction opposes motion)
        P_loss = tau_f*w                                            [W]  (>= 0)

    ``sigma`` [N.m.s/rad] >= 0 viscous coefficient, ``tau_c0`` [N.m] >= 0 Coulomb torque,
    ``tau_s0`` [N.m] >= 0 Stribeck (breakaway excess) torque, ``w_s`` [rad/s] > 0 Stribeck
    speed, ``gamma`` [s/rad] > 0 steepness of the smooth sign (smooth so that index
    reduction may differentiate it).
    """

    def __init__(
        self,
        name: str,
        sigma: ParameterLike,
        tau_c0: ParameterLike,
        tau_s0: ParameterLike,
        w_s: ParameterLike,
        gamma: ParameterLike,
    ):
        super().__init__(name, "bearing friction (Stribeck)")
        p, nonneg, pos = shared_parameter, NON_NEGATIVE, POSITIVE
        self.sigma = p(
            self, "sigma", sigma, unit="N.m.s/rad", description="viscous friction", domain=nonneg
        )
        self.tau_c0 = p(
            self, "tau_c0", tau_c0, unit="N.m", description="Coulomb torque", domain=nonneg
        )
        self.tau_s0 = p(
            self, "tau_s0", tau_s0, unit="N.m", description="Stribeck torque", domain=nonneg
        )
        self.w_s = p(self, "w_s", w_s, unit="rad/s", description="Stribeck speed", domain=pos)
        self.gamma = p(
            self, "gamma", gamma, unit="s/rad", description="smooth-sign steepness", domain=pos
        )
        self.flange = Flange("flange")
        self.add(self.flange)
        self.w = self.variable("w", unit="rad/s", nominal=10.0)
        self.tau_f = self.variable("tau_f", unit="N.m", nominal=1.0, description="friction")
        self.P_loss = self.variable("P_loss", unit="W", nominal=1e2)
        w = self.w
        law = stribeck(w, self.sigma, self.tau_c0, self.tau_s0, self.w_s, self.gamma)
        self.equations(
            w == der(self.flange.phi),
            (self.tau_f == law).named("Stribeck bearing friction"),
            self.flange.tau == self.tau_f,
            (self.P_loss == self.tau_f * w).named("bearing friction power loss"),
        )


def _ratio(component: Component, ratio: ParameterLike) -> Parameter:
    """The gear ratio ``w_a/w_b`` [1] > 0 of ``component``."""
    return shared_parameter(
        component,
        "ratio",
        ratio,
        unit="1",
        description="transmission ratio w_a/w_b",
        domain=POSITIVE,
    )


def _lead(component: Component, lead: ParameterLike) -> Parameter:
    """The lead [m] > 0 (travel per revolution) of a screw ``component``."""
    return shared_parameter(
        component,
        "lead",
        lead,
        unit="m",
        description="screw lead (travel per revolution)",
        domain=POSITIVE,
    )


def _screw_flanges(component: Component) -> tuple[Flange, mechanics.Flange]:
    """Add the rotational ``flange_r`` and translational ``flange_t`` to a screw."""
    flange_r, flange_t = Flange("flange_r"), mechanics.Flange("flange_t")
    component.add(flange_r)
    component.add(flange_t)
    return flange_r, flange_t


def efficiency_factor(power_in: ExprLike, eta: ExprLike, gamma: ExprLike) -> Expr:
    """``eta**tanh(gamma*power_in)``: ``eta`` when power flows in, ``1/eta`` when out.

    The factor by which a lossy transmission scales the ideal output torque or force,
    for a power ``power_in`` [W] entering at its driving side. ``gamma`` [1/W] > 0 is the
    sharpness of the switch between the two directions: the factor is within
    ``2*exp(-2*gamma*|P|)*|log(eta)|`` (relative) of its limit, and 1 (no loss) where no
    power flows.

    Smooth rather than event-based (``if_else`` on the sign of the power): the law is then
    differentiable, so index reduction in a backward model may differentiate it, and a
    motion that stops or reverses makes no chattering event. tanh rather than the atan
    smooth sign because it reaches its limits exponentially fast.
    """
    return exp(tanh(gamma * power_in) * log(eta))


def _efficiency_parameters(
    component: Component, eta: ParameterLike, gamma: ParameterLike
) -> tuple[Parameter, Parameter]:
    """The efficiency ``eta`` in (0, 1] and the power-flow sharpness ``gamma`` [1/W] > 0."""
    eta_p = shared_parameter(
        component, "eta", eta, unit="1", description="efficiency", domain=FRACTION
    )
    gamma_p = shared_parameter(
        component,
        "gamma",
        gamma,
        unit="1/W",
        description="sharpness of the power-flow direction",
        domain=POSITIVE,
    )
    return eta_p, gamma_p


class IdealGear(Component):
    """Lossless, rigid gear without support (Modelica ``Rotational.Components.IdealGear``).

    Equations::

        flange_a.phi = ratio*flange_b.phi             (ratio = w_a/w_b, a the input side)
        0 = ratio*flange_a.tau + flange_b.tau         (so tau_a*w_a + tau_b*w_b = 0)

    ``ratio`` [1] > 0: a reduction gear has ``ratio > 1`` (flange_b turns slower and
    carries ``ratio`` times the torque). The gear reacts on ground: no support flange.
    """

    def __init__(self, name: str, ratio: ParameterLike):
        super().__init__(name, "ideal gear")
        self.ratio = _ratio(self, ratio)
        self.flange_a, self.flange_b = _two_flanges(self)
        self.equations(
            (self.flange_a.phi == self.ratio * self.flange_b.phi).named("gear kinematics"),
            (self.ratio * self.flange_a.tau + self.flange_b.tau == 0.0).named(
                "gear torque balance (lossless)"
            ),
        )


class GearWithEfficiency(Component):
    """Rigid gear that loses ``1 - eta`` of the power it transmits, in either direction.

    Equations::

        flange_a.phi = ratio*flange_b.phi             (ratio = w_a/w_b)
        P_a = flange_a.tau*der(flange_a.phi)          [W]  power entering at flange_a
        k = eta**tanh(gamma*P_a)                      (see efficiency_factor)
        0 = k*ratio*flange_a.tau + flange_b.tau
        P_loss = P_a + flange_b.tau*der(flange_b.phi) [W]  (>= 0)

    Power flowing a -> b (motoring, ``P_a > 0``): the torque passed on is ``eta*ratio``
    times the input torque and the power out is ``eta*P_a``. Power flowing b -> a (the
    load drives the input): ``k = 1/eta``, so the power out at flange_a is ``eta`` times
    the power in at flange_b. ``ratio`` [1] > 0, ``eta`` [1] in (0, 1], ``gamma`` [1/W]
    > 0 the sharpness of the switch (smooth, see :func:`efficiency_factor`). The gear
    reacts on ground: no support flange.
    """

    def __init__(
        self, name: str, ratio: ParameterLike, eta: ParameterLike, *, gamma: ParameterLike = 100.0
    ):
        super().__init__(name, "gear with efficiency")
        self.ratio = _ratio(self, ratio)
        self.eta, self.gamma = _efficiency_parameters(self, eta, gamma)
        self.flange_a, self.flange_b = _two_flanges(self)
        self.P_a = self.variable("P_a", unit="W", nominal=1e2, description="power in at a")
        self.P_loss = self.variable("P_loss", unit="W", nominal=1e1, description="gear loss")
        k = efficiency_factor(self.P_a, self.eta, self.gamma)
        self.equations(
            (self.flange_a.phi == self.ratio * self.flange_b.phi).named("gear kinematics"),
            self.P_a == self.flange_a.tau * der(self.flange_a.phi),
            (k * self.ratio * self.flange_a.tau + self.flange_b.tau == 0.0).named(
                "gear torque balance (with efficiency)"
            ),
            (self.P_loss == self.P_a + self.flange_b.tau * der(self.flange_b.phi)).named(
                "gear power loss"
            ),
        )


class IdealScrew(Component):
    """Lossless screw (lead screw, ball screw) from a rotational to a translational flange.

    Modelica ``Rotational.Components.IdealGearR2T`` with ``ratio = 2*pi/lead`` [rad/m].
    ``flange_r`` is a rotational :class:`Flange`, ``flange_t`` a translational
    :class:`backsim.library.mechanics.Flange`. Equations::

        flange_t.s = lead/(2*pi)*flange_r.phi         [m]
        2*pi*flange_r.tau + lead*flange_t.f = 0       (so tau*w + f*v = 0: no losses)

    ``lead`` [m] > 0: the travel per revolution (a right-hand thread: +phi moves +s), e.g.
    ``0.01`` for 10 mm per revolution. The screw reacts on ground; its inertia and the
    nut's mass are not included (add an :class:`Inertia` and a
    :class:`~backsim.library.mechanics.Mass`).
    """

    def __init__(self, name: str, lead: ParameterLike):
        super().__init__(name, "ideal screw")
        self.lead = _lead(self, lead)
        self.flange_r, self.flange_t = _screw_flanges(self)
        two_pi = 2.0 * math.pi
        self.equations(
            (two_pi * self.flange_t.s == self.lead * self.flange_r.phi).named("screw kinematics"),
            (two_pi * self.flange_r.tau + self.lead * self.flange_t.f == 0.0).named(
                "screw force balance (lossless)"
            ),
        )


class ScrewWithEfficiency(Component):
    """Screw that loses ``1 - eta`` of the power it transmits, in either direction.

    As :class:`IdealScrew` (``lead`` [m] > 0, right-hand thread), with the losses of
    :class:`GearWithEfficiency`. Equations::

        flange_t.s = lead/(2*pi)*flange_r.phi         [m]
        P_r = flange_r.tau*der(flange_r.phi)          [W]  power entering at flange_r
        k = eta**tanh(gamma*P_r)                      (see efficiency_factor)
        2*pi*k*flange_r.tau + lead*flange_t.f = 0
        P_loss = P_r + flange_t.f*der(flange_t.s)     [W]  (>= 0)

    Driving the nut (``P_r > 0``) the nut feels ``F = eta*2*pi*tau/lead``; back-driven
    by the nut (``P_r < 0``) the shaft receives ``eta`` times the power the nut puts in.
    ``eta`` [1] in (0, 1], ``gamma`` [1/W] > 0 the sharpness of the switch.
    """

    def __init__(
        self, name: str, lead: ParameterLike, eta: ParameterLike, *, gamma: ParameterLike = 100.0
    ):
        super().__init__(name, "screw with efficiency")
        self.lead = _lead(self, lead)
        self.eta, self.gamma = _efficiency_parameters(self, eta, gamma)
        self.flange_r, self.flange_t = _screw_flanges(self)
        self.P_r = self.variable("P_r", unit="W", nominal=1e2, description="power in at r")
        self.P_loss = self.variable("P_loss", unit="W", nominal=1e1, description="screw loss")
        k = efficiency_factor(self.P_r, self.eta, self.gamma)
        two_pi = 2.0 * math.pi
        self.equations(
            (two_pi * self.flange_t.s == self.lead * self.flange_r.phi).named("screw kinematics"),
            self.P_r == self.flange_r.tau * der(self.flange_r.phi),
            (two_pi * k * self.flange_r.tau + self.lead * self.flange_t.f == 0.0).named(
                "screw force balance (with efficiency)"
            ),
            (self.P_loss == self.P_r + self.flange_t.f * der(self.flange_t.s)).named(
                "screw power loss"
            ),
        )
