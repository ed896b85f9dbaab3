"""Translational mechanics: flanges, masses, springs, dampers, friction, forces, sensors.

Sign conventions (Modelica's ``Modelica.Mechanics.Translational``): a :class:`Flange`
carries the position ``s`` [m] (potential) and the cut force ``f`` [N] (flow), positive
when it acts *into* the component that owns the flange. The force a component exerts on
the body attached to its flange is therefore ``-flange.f``.

Parameters of every component may be given as a number (the component then declares its
own parameter, e.g. ``mass.m``) or as a :class:`~backsim.model.variables.Parameter` of an
enclosing component (the component then uses that one and declares none: this is how a
composed drive exposes one parameter ``m`` under the same name as a flat model).

Parameters declare their physical domain (a mass > 0, a friction force >= 0); a shared
parameter of an enclosing component is restricted to it as well, so that a run with a
value outside is refused whichever component declared the parameter.
"""

from __future__ import annotations

import math
from typing import Any

from backsim.model.component import Component, Connector, ModelError
from backsim.model.functions import atan, exp
from backsim.model.variables import NON_NEGATIVE, POSITIVE, Domain, Parameter, Variable, der

__all__ = [
    "Damper",
    "Fixed",
    "Flange",
    "ForceSource",
    "LoadForce",
    "Mass",
    "ParameterLike",
    "PositionSensor",
    "Spring",
    "StribeckFriction",
    "VelocitySensor",
    "shared_parameter",
    "stribeck",
]

#: A parameter value: a number (SI units) or a parameter of an enclosing component.
ParameterLike = float | Parameter


def shared_parameter(
    component: Component,
    name: str,
    value: ParameterLike,
    *,
    unit: str,
    description: str = "",
    domain: Domain | None = None,
) -> Parameter:
    """``value`` itself if it is a :class:`Parameter`, else a new parameter of ``component``.

    A component written with this helper accepts either a number (it declares its own
    parameter ``name``) or a parameter of an enclosing component (shared, so that the
    enclosing component's parameter is the one a run sets). ``domain``: the values the
    component admits (:class:`~backsim.model.variables.Domain`); a shared parameter is
    restricted to them too (ModelError if its value is outside).
    """
    if isinstance(value, Parameter):
        if domain is not None:
            try:
                value.restrict(domain)
            except ValueError as err:
                raise ModelError(f"{component.path_or_name}: {err}") from None
        return value
    return component.parameter(name, value, unit=unit, description=description, domain=domain)


def stribeck(v: Any, viscous: Any, coulomb: Any, breakaway: Any, speed: Any, gamma: Any) -> Any:
    """The paper's smooth Stribeck friction (eqs. 22-24) at speed ``v``:
    ``viscous*v + S(v)*(coulomb + breakaway*exp(-v*S(v)/speed))`` with the smooth sign
    ``S(v) = (2/pi)*atan(gamma*v)`` (eq. 23); in any consistent units (a force in N of
    a velocity in m/s, or a torque in N.m of a speed in rad/s)."""
    S = 2.0 / math.pi * atan(gamma * v)
    return viscous * v + S * (coulomb + breakaway * exp(-(v * S) / speed))


class Flange(Connector):
    """Translational flange: position ``s`` [m] (potential), force ``f`` [N] (flow).

    ``f`` is positive when it acts into the component owning the flange (Modelica's
    ``Translational.Interfaces.Flange_a/_b``).
    """

    def __init__(self, name: str):
        super().__init__(name)
        self.s = self.potential("s", unit="m", nominal=0.1, description="position")
        self.f = self.flow("f", unit="N", nominal=1e3, description="cut force")


class Mass(Component):
    """Rigid sliding mass with two flanges (Modelica ``Translational.Components.Mass``).

    Equations::

        flange_a.s = s,   flange_b.s = s
        v = der(s)                                    [m/s]
        m*der(v) = flange_a.f + flange_b.f            (Newton; paper eq. 12 with the
                                                       forces of the connected parts)
        E_kinetic = m*v^2/2                           [J]

    ``m`` [kg] > 0. ``s_start`` [m], ``v_start`` [m/s]: start values; ``fixed=True`` makes
    them initial conditions (needed for a forward run starting at rest, where a steady
    state leaves the position free).
    """

    def __init__(
        self,
        name: str,
        m: ParameterLike = 1.0,
        *,
        s_start: float = 0.0,
        v_start: float = 0.0,
        fixed: bool = False,
    ):
        super().__init__(name, "translational mass")
        self.m = shared_parameter(self, "m", m, unit="kg", description="mass", domain=POSITIVE)
        self.flange_a = Flange("flange_a")
        self.add(self.flange_a)
        self.flange_b = Flange("flange_b")
        self.add(self.flange_b)
        self.s = self.variable("s", unit="m", nominal=0.1, start=s_start, fixed=fixed)
        self.v = self.variable("v", unit="m/s", nominal=0.1, start=v_start, fixed=fixed)
        self.E_kinetic = self.variable(
            "E_kinetic", unit="J", nominal=1.0, description="kinetic energy"
        )
        self.equations(
            self.flange_a.s == self.s,
            self.flange_b.s == self.s,
            (der(self.s) == self.v).named("velocity"),
            (self.m * der(self.v) == self.flange_a.f + self.flange_b.f).named(
                "force balance (Newton)"
            ),
            (self.E_kinetic == 0.5 * self.m * self.v**2).named("kinetic energy"),
        )


class Fixed(Component):
    """Flange fixed at ``s0`` [m] (Modelica ``Translational.Components.Fixed``).

    Equation: ``flange.s = s0``; the flange takes whatever force the rest exerts.
    """

    def __init__(self, name: str, s0: ParameterLike = 0.0):
        super().__init__(name, "fixed point")
        self.s0 = shared_parameter(self, "s0", s0, unit="m", description="fixed position")
        self.flange = Flange("flange")
        self.add(self.flange)
        self.equations(self.flange.s == self.s0)


class Spring(Component):
    """Linear spring between two flanges (Modelica ``Translational.Components.Spring``).

    Equations::

        s_rel = flange_b.s - flange_a.s               [m]
        f = c*(s_rel - s_rel0)                        [N]  (tension positive)
        flange_b.f = f,   flange_a.f = -f
        E_potential = c*(s_rel - s_rel0)^2/2          [J]

    ``c`` [N/m] > 0, ``s_rel0`` [m] unstretched length.
    """

    def __init__(self, name: str, c: ParameterLike, s_rel0: ParameterLike = 0.0):
        super().__init__(name, "linear spring")
        self.c = shared_parameter(
            self, "c", c, unit="N/m", description="stiffness", domain=POSITIVE
        )
        self.s_rel0 = shared_parameter(
            self, "s_rel0", s_rel0, unit="m", description="unstretched length"
        )
        self.flange_a = Flange("flange_a")
        self.add(self.flange_a)
        self.flange_b = Flange("flange_b")
        self.add(self.flange_b)
        self.s_rel = self.variable("s_rel", unit="m", nominal=0.1)
        self.f = self.variable("f", unit="N", nominal=1e3, description="spring force")
        self.E_potential = self.variable("E_potential", unit="J", nominal=1.0)
        stretch = self.s_rel - self.s_rel0
        self.equations(
            self.s_rel == self.flange_b.s - self.flange_a.s,
            (self.f == self.c * stretch).named("Hooke's law"),
            self.flange_b.f == self.f,
            self.flange_a.f == -self.f,
            self.E_potential == 0.5 * self.c * stretch**2,
        )


class Damper(Component):
    """Linear viscous damper between two flanges (Modelica ``Components.Damper``).

    Equations::

        s_rel = flange_b.s - flange_a.s               [m]
        v_rel = der(flange_b.s) - der(flange_a.s)     [m/s]
        f = d*v_rel                                   [N]
        flange_b.f = f,   flange_a.f = -f
        P_loss = f*v_rel                              [W]  (dissipated, >= 0)

    ``d`` [N*s/m] >= 0. The relative velocity is written from the flange positions, so the
    damper adds no state of its own.
    """

    def __init__(self, name: str, d: ParameterLike):
        super().__init__(name, "linear damper")
        self.d = shared_parameter(
            self, "d", d, unit="N*s/m", description="damping", domain=NON_NEGATIVE
        )
        self.flange_a = Flange("flange_a")
        self.add(self.flange_a)
        self.flange_b = Flange("flange_b")
        self.add(self.flange_b)
        self.s_rel = self.variable("s_rel", unit="m", nominal=0.1)
        self.v_rel = self.variable("v_rel", unit="m/s", nominal=0.1)
        self.f = self.variable("f", unit="N", nominal=1e3, description="damper force")
        self.P_loss = self.variable("P_loss", unit="W", nominal=1e2)
        self.equations(
            self.s_rel == self.flange_b.s - self.flange_a.s,
            self.v_rel == der(self.flange_b.s) - der(self.flange_a.s),
            (self.f == self.d * self.v_rel).named("viscous damping"),
            self.flange_b.f == self.f,
            self.flange_a.f == -self.f,
            self.P_loss == self.f * self.v_rel,
        )


class StribeckFriction(Component):
    """Velocity-dependent friction of a body against ground (paper eqs. 22-24).

    Equations::

        v = der(flange.s)                                           [m/s]
        S(v) = (2/pi)*atan(gamma*v)                                 (eq. 23, smooth sign)
        F_f = sigma*v + S(v)*(F_c0 + F_s0*exp(-v*S(v)/c_s))         [N]  (eqs. 22, 24)
        flange.f = F_f                  (the body feels -F_f: friction opposes motion)
        P_loss = F_f*v                                              [W]  (>= 0)

    ``sigma`` [N*s/m] >= 0 viscous coefficient, ``F_c0`` [N] >= 0 Coulomb force, ``F_s0``
    [N] >= 0 Stribeck (breakaway excess) force, ``c_s`` [m/s] > 0 Stribeck velocity,
    ``gamma`` [s/m] > 0 steepness of the smooth sign. The smooth sign makes the model
    differentiable, so index reduction may differentiate it. Modelica has no exact
    equivalent (cf. the Stribeck curve of
    ``Translational.Components.MassWithStopAndFriction``, which is non-smooth with
    stuck/sliding modes).
    """

    def __init__(
        self,
        name: str,
        sigma: ParameterLike,
        F_c0: ParameterLike,
        F_s0: ParameterLike,
        c_s: ParameterLike,
        gamma: ParameterLike,
    ):
        super().__init__(name, "Stribeck friction, paper eqs. 22-24")
        p = shared_parameter
        # Friction dissipates: no coefficient may be negative; c_s divides, and gamma
        # > 0 keeps the smooth sign a sign.
        nonneg, pos = NON_NEGATIVE, POSITIVE
        self.sigma = p(
            self, "sigma", sigma, unit="N*s/m", description="viscous friction", domain=nonneg
        )
        self.F_c0 = p(
            self, "F_c0", F_c0, unit="N", description="Coulomb friction force", domain=nonneg
        )
        self.F_s0 = p(self, "F_s0", F_s0, unit="N", description="Stribeck force", domain=nonneg)
        self.c_s = p(self, "c_s", c_s, unit="m/s", description="Stribeck velocity", domain=pos)
        self.gamma = p(
            self, "gamma", gamma, unit="s/m", description="smooth-sign steepness", domain=pos
        )
        self.flange = Flange("flange")
        self.add(self.flange)
        self.v = self.variable("v", unit="m/s", nominal=0.1)
        self.F_f = self.variable("F_f", unit="N", nominal=100.0, description="friction force")
        self.P_loss = self.variable("P_loss", unit="W", nominal=1e2)
        v = self.v
        law = stribeck(v, self.sigma, self.F_c0, self.F_s0, self.c_s, self.gamma)
        self.equations(
            v == der(self.flange.s),
            (self.F_f == law).named("eq. 22-24: Stribeck friction"),
            self.flange.f == self.F_f,
            (self.P_loss == self.F_f * v).named("friction power loss"),
        )


class ForceSource(Component):
    """A prescribed force driving the attached body in +x (Modelica ``Sources.Force``).

    Signal input ``f`` [N]. Equations: ``flange.f = -f``; ``v = der(flange.s)``;
    ``P = f*v`` [W] mechanical power delivered. In a backward model ``f`` can be freed:
    it then becomes the force the motion requires.
    """

    def __init__(self, name: str):
        super().__init__(name, "force source")
        self.f = self.input("f", unit="N", nominal=1e3, description="driving force")
        self.flange = Flange("flange")
        self.add(self.flange)
        self.v = self.variable("v", unit="m/s", nominal=0.1)
        self.P = self.variable("P", unit="W", nominal=1e3, description="delivered power")
        self.equations(
            self.flange.f == -self.f,
            self.v == der(self.flange.s),
            self.P == self.f * self.v,
        )


class LoadForce(Component):
    """An external load the drive must overcome, acting on the body in -x.

    Signal input ``f`` [N] (e.g. the process force ``F_ext`` of paper eq. 12).
    Equations: ``flange.f = f``; ``v = der(flange.s)``; ``P_load = f*v`` [W], the
    mechanical output power (work done on the load). Equivalent to Modelica's
    ``Sources.Force`` with the input negated.
    """

    def __init__(self, name: str):
        super().__init__(name, "load force")
        self.f = self.input("f", unit="N", nominal=1e4, description="load force")
        self.flange = Flange("flange")
        self.add(self.flange)
        self.v = self.variable("v", unit="m/s", nominal=0.1)
        self.P_load = self.variable(
            "P_load", unit="W", nominal=1e3, description="mechanical power on the load"
        )
        self.equations(
            self.flange.f == self.f,
            self.v == der(self.flange.s),
            (self.P_load == self.f * self.v).named("load power"),
        )


class PositionSensor(Component):
    """Ideal position sensor (Modelica ``Sensors.PositionSensor``).

    Signal output ``s`` [m]; equations ``s = flange.s``, ``flange.f = 0``.
    """

    def __init__(self, name: str):
        super().__init__(name, "position sensor")
        self.flange = Flange("flange")
        self.add(self.flange)
        self.s: Variable = self.output("s", unit="m", nominal=0.1)
        self.equations(self.s == self.flange.s, self.flange.f == 0.0)


class VelocitySensor(Component):
    """Ideal velocity sensor (Modelica ``Sensors.SpeedSensor``).

    Signal output ``v`` [m/s]; equations ``v = der(flange.s)``, ``flange.f = 0``.
    """

    def __init__(self, name: str):
        super().__init__(name, "velocity sensor")
        self.flange = Flange("flange")
        self.add(self.flange)
        self.v: Variable = self.output("v", unit="m/s", nominal=0.1)
        self.equations(self.v == der(self.flange.s), self.flange.f == 0.0)
