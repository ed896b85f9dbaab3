"""Electromechanical converters: the ideal EMF and a DC motor composed of components.

Sign conventions are those of :mod:`backsim.library.electrical` (a pin's current is
positive into the component) and :mod:`backsim.library.rotational` (a flange's torque is
positive into the component, so the torque exerted on the attached body is
``-flange.tau``). A motor taking the current ``i > 0`` into ``p`` drives its shaft in
+phi.

Parameters are given as a number or as a parameter of an enclosing component, with a
physical domain, as in :mod:`backsim.library.mechanics` (see
:func:`~backsim.library.mechanics.shared_parameter`).
"""

from __future__ import annotations

from backsim.library.electrical import Inductor, Pin, Resistor, TwoPin
from backsim.library.mechanics import ParameterLike, shared_parameter
from backsim.library.rotational import Flange, Inertia
from backsim.model.component import Component
from backsim.model.variables import POSITIVE, der

__all__ = ["EMF", "DCMotor"]


class EMF(TwoPin):
    """Ideal electromotive force (Modelica ``Analog.Basic.EMF``, without support flange).

    Pins ``p``, ``n`` (voltage ``v``, current ``i`` as in :class:`TwoPin`) and the
    rotational ``flange``. Equations::

        w = der(flange.phi)       [rad/s]
        v = k*w                   [V]    back EMF
        tau = k*i                 [N.m]  torque on the shaft, in +phi
        flange.tau = -tau                (so v*i = tau*w: lossless)

    ``k`` [N.m/A] = [V.s/rad] > 0. The EMF reacts on ground.
    """

    def __init__(self, name: str, k: ParameterLike):
        super().__init__(name, "electromotive force")
        self.k = shared_parameter(
            self, "k", k, unit="N.m/A", description="EMF (torque) constant", domain=POSITIVE
        )
        self.flange = Flange("flange")
        self.add(self.flange)
        self.w = self.variable("w", unit="rad/s", nominal=10.0, description="shaft speed")
        self.tau = self.variable("tau", unit="N.m", nominal=1.0, description="shaft torque")
        self.equations(
            self.w == der(self.flange.phi),
            (self.v == self.k * self.w).named("back EMF"),
            (self.tau == self.k * self.i).named("motor torque"),
            self.flange.tau == -self.tau,
        )


class DCMotor(Component):
    """Permanent-magnet DC motor: armature ``R``, ``L``, :class:`EMF` ``k``, rotor ``J``.

    Components in series ``p`` -- ``resistor`` -- ``inductor`` -- ``emf`` -- ``n``; the
    EMF drives ``inertia`` (:class:`~backsim.library.rotational.Inertia`), whose other
    flange is the shaft ``flange``. So, with ``i`` the armature current (into ``p``) and
    ``w`` the shaft speed::

        p.v - n.v = R*i + L*der(i) + k*w
        J*der(w) = k*i + flange.tau        (flange.tau: the torque of the load on the shaft)

    Parameters ``R`` [Ohm], ``L`` [H], ``k`` [N.m/A], ``J`` [kg.m^2], all > 0, belong to
    the motor (``motor.R`` etc., settable by a run) and are shared with the components.
    ``fixed=True`` makes the initial current and speed (0) initial conditions (a forward
    run).
    """

    def __init__(
        self,
        name: str,
        R: ParameterLike,
        L: ParameterLike,
        k: ParameterLike,
        J: ParameterLike,
        *,
        fixed: bool = False,
    ):
        super().__init__(name, "DC motor")
        self.R = shared_parameter(
            self, "R", R, unit="Ohm", description="armature resistance", domain=POSITIVE
        )
        self.L = shared_parameter(
            self, "L", L, unit="H", description="armature inductance", domain=POSITIVE
        )
        self.k = shared_parameter(
            self, "k", k, unit="N.m/A", description="EMF (torque) constant", domain=POSITIVE
        )
        self.J = shared_parameter(
            self, "J", J, unit="kg.m^2", description="rotor inertia", domain=POSITIVE
        )
        self.p = Pin("p")
        self.add(self.p)
        self.n = Pin("n")
        self.add(self.n)
        self.flange = Flange("flange")
        self.add(self.flange)
        self.resistor = Resistor("resistor", self.R)
        self.add(self.resistor)
        self.inductor = Inductor("inductor", self.L, fixed=fixed)
        self.add(self.inductor)
        self.emf = EMF("emf", self.k)
        self.add(self.emf)
        self.inertia = Inertia("inertia", self.J, fixed=fixed)
        self.add(self.inertia)
        self.connect(self.p, self.resistor.p)
        self.connect(self.resistor.n, self.inductor.p)
        self.connect(self.inductor.n, self.emf.p)
        self.connect(self.emf.n, self.n)
        self.connect(self.emf.flange, self.inertia.flange_a)
        self.connect(self.inertia.flange_b, self.flange)
