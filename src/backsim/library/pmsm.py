"""Permanent-magnet synchronous motor in rotor-fixed dq coordinates, with field-oriented
current control as an ideal inner loop.

Coordinates and power are those of :mod:`backsim.library.dq` (amplitude-invariant Park
transform, ``P = 3/2*(v_d*i_d + v_q*i_q)``); the rotational side follows
:mod:`backsim.library.rotational` (a flange's torque is positive into the component).

The current controller is ideal: the dq currents follow their references exactly, and the
voltages are what the windings then need. The torque demand ``tau_ref`` is the machine's
input: given in a forward run, freed in a backward one (where the prescribed motion
decides it). The inverter or supply on the dq port adds no equation on the port's
voltages (:class:`~backsim.library.dq.DQSupply`,
:class:`~backsim.library.inverter.ThreePhaseInverter`): the ideal loop commands them.
"""

from __future__ import annotations

from backsim.library.dq import DQPort, dq_power, magnitude
from backsim.library.mechanics import ParameterLike, shared_parameter
from backsim.library.rotational import Flange
from backsim.model.component import Component
from backsim.model.variables import POSITIVE, Parameter, Variable, der

__all__ = ["PMSM"]


class PMSM(Component):
    """Permanent-magnet synchronous motor (dq model) with an ideal field-oriented current
    loop and its rotor inertia.

    Ports: ``dq`` (:class:`~backsim.library.dq.DQPort`, currents into the motor) and the
    shaft ``flange``. With ``w`` [rad/s] the mechanical speed and ``w_el = p*w`` the
    electrical one::

        i_d = i_d_ref                                        [A]  ideal d-axis loop
        tau_ref = 3/2*p*(psi + (L_d - L_q)*i_d)*i_q         [N.m]  q current from the demand
        tau = 3/2*p*(psi*i_q + (L_d - L_q)*i_d*i_q)         [N.m]  torque on the rotor
        v_d = R*i_d + L_d*der(i_d) - w_el*L_q*i_q           [V]  stator voltage equations
        v_q = R*i_q + L_q*der(i_q) + w_el*(L_d*i_d + psi)   [V]
        J*der(w) = tau + flange.tau,  w = der(phi)                (rotor; flange.tau: load)

    and the powers and energies::

        P_el = 3/2*(v_d*i_d + v_q*i_q)                      [W]  electrical power in
        P_copper = 3/2*R*(i_d^2 + i_q^2)                    [W]  copper losses
        E_magnetic = 3/4*(L_d*i_d^2 + L_q*i_q^2)            [J]  stored in the windings
        E_kinetic = J*w^2/2                                 [J]  stored in the rotor

    so that ``P_el = P_copper + der(E_magnetic) + tau*w``. Magnitudes for limits (phase
    amplitudes, smoothed by :func:`~backsim.library.dq.magnitude`, within ``i_small``
    and ``v_small`` of the true ones): ``i_abs`` [A] with max ``I_max``, ``v_abs`` [V]
    with max ``V_max`` (no limit where None).

    Parameters: ``R`` [Ohm] phase resistance, ``L_d``, ``L_q`` [H] inductances, ``psi``
    [Wb] = [V.s] the magnet's flux linkage, ``p`` [1] pole pairs, ``J`` [kg.m^2] rotor
    inertia, all > 0; ``i_d_ref`` [A] the d-axis current reference, 0 by default (the
    maximum torque per ampere for a surface-magnet motor, ``L_d = L_q``), negative for
    field weakening; None makes it a signal input ``i_d_ref`` to prescribe. The torque
    demand must keep ``psi + (L_d - L_q)*i_d`` away from 0 (there no q current makes
    torque). ``fixed=True`` makes the start angle and speed ``w_start`` initial
    conditions (a forward run).
    """

    def __init__(
        self,
        name: str,
        R: ParameterLike,
        L_d: ParameterLike,
        L_q: ParameterLike,
        psi: ParameterLike,
        p: ParameterLike,
        J: ParameterLike,
        *,
        i_d_ref: ParameterLike | None = 0.0,
        I_max: ParameterLike | None = None,
        V_max: ParameterLike | None = None,
        i_small: ParameterLike = 1e-3,
        v_small: ParameterLike = 1e-3,
        w_start: float = 0.0,
        fixed: bool = False,
    ):
        super().__init__(name, "permanent-magnet synchronous motor (dq, ideal FOC)")
        par, pos = shared_parameter, POSITIVE
        self.R = par(self, "R", R, unit="Ohm", description="phase resistance", domain=pos)
        self.L_d = par(self, "L_d", L_d, unit="H", description="d-axis inductance", domain=pos)
        self.L_q = par(self, "L_q", L_q, unit="H", description="q-axis inductance", domain=pos)
        self.psi = par(self, "psi", psi, unit="Wb", description="magnet flux", domain=pos)
        self.p = par(self, "p", p, unit="1", description="pole pairs", domain=pos)
        self.J = par(self, "J", J, unit="kg.m^2", description="rotor inertia", domain=pos)
        self.i_small = par(
            self, "i_small", i_small, unit="A", description="current smoothing", domain=pos
        )
        self.v_small = par(
            self, "v_small", v_small, unit="V", description="voltage smoothing", domain=pos
        )
        self.dq = DQPort("dq")
        self.add(self.dq)
        self.flange = Flange("flange")
        self.add(self.flange)

        self.tau_ref = self.input("tau_ref", unit="N.m", nominal=1.0, description="torque demand")
        self.i_d_ref: Variable | Parameter = (
            self.input("i_d_ref", unit="A", nominal=1.0, description="d-axis current reference")
            if i_d_ref is None
            else par(self, "i_d_ref", i_d_ref, unit="A", description="d-axis current reference")
        )
        self.i_d = self.variable("i_d", unit="A", nominal=1.0, description="d-axis current")
        self.i_q = self.variable("i_q", unit="A", nominal=1.0, description="q-axis current")
        self.v_d = self.variable("v_d", unit="V", nominal=10.0, description="d-axis voltage")
        self.v_q = self.variable("v_q", unit="V", nominal=10.0, description="q-axis voltage")
        self.tau = self.variable("tau", unit="N.m", nominal=1.0, description="motor torque")
        self.phi = self.variable("phi", unit="rad", nominal=1.0, fixed=fixed)
        self.w = self.variable("w", unit="rad/s", nominal=100.0, start=w_start, fixed=fixed)
        self.w_el = self.variable("w_el", unit="rad/s", nominal=100.0, description="p*w")
        self.P_el = self.variable("P_el", unit="W", nominal=1e2, description="electrical power")
        self.P_copper = self.variable("P_copper", unit="W", nominal=10.0, description="R losses")
        self.E_magnetic = self.variable("E_magnetic", unit="J", nominal=1.0)
        self.E_kinetic = self.variable("E_kinetic", unit="J", nominal=1.0)
        self.i_abs = self.variable(
            "i_abs",
            unit="A",
            nominal=1.0,
            max=_limit(self, "I_max", I_max, unit="A"),
            description="current amplitude",
        )
        self.v_abs = self.variable(
            "v_abs",
            unit="V",
            nominal=10.0,
            max=_limit(self, "V_max", V_max, unit="V"),
            description="voltage amplitude",
        )
        self._write_equations()

    def _write_equations(self) -> None:
        i_d, i_q, v_d, v_q, w_el = self.i_d, self.i_q, self.v_d, self.v_q, self.w_el
        R, L_d, L_q, psi, p = self.R, self.L_d, self.L_q, self.psi, self.p
        # Reluctance torque (L_d != L_q) adds to the magnet's: the q current for a torque
        # depends on i_d.
        psi_torque = psi + (L_d - L_q) * i_d
        self.equations(
            (self.dq.i_d == i_d).named("d current into the motor"),
            (self.dq.i_q == i_q).named("q current into the motor"),
            (self.dq.v_d == v_d).named("d voltage at the terminals"),
            (self.dq.v_q == v_q).named("q voltage at the terminals"),
            (i_d == self.i_d_ref).named("ideal d-axis current loop"),
            (self.tau_ref == 1.5 * p * psi_torque * i_q).named("ideal q-axis current loop"),
            (self.tau == 1.5 * p * (psi * i_q + (L_d - L_q) * i_d * i_q)).named("PMSM torque"),
            (w_el == p * self.w).named("electrical speed"),
            (v_d == R * i_d + L_d * der(i_d) - w_el * L_q * i_q).named("d-axis voltage equation"),
            (v_q == R * i_q + L_q * der(i_q) + w_el * (L_d * i_d + psi)).named(
                "q-axis voltage equation"
            ),
            self.flange.phi == self.phi,
            (der(self.phi) == self.w).named("rotor speed"),
            (self.J * der(self.w) == self.tau + self.flange.tau).named("rotor torque balance"),
            (self.P_el == dq_power(v_d, v_q, i_d, i_q)).named("electrical power in"),
            (self.P_copper == 1.5 * R * (i_d**2 + i_q**2)).named("copper losses"),
            (self.E_magnetic == 0.75 * (L_d * i_d**2 + L_q * i_q**2)).named("magnetic energy"),
            (self.E_kinetic == 0.5 * self.J * self.w**2).named("rotor kinetic energy"),
            (self.i_abs == magnitude(i_d, i_q, delta=self.i_small)).named("current amplitude"),
            (self.v_abs == magnitude(v_d, v_q, delta=self.v_small)).named("voltage amplitude"),
        )


def _limit(
    component: Component, name: str, value: ParameterLike | None, *, unit: str
) -> Parameter | None:
    """The upper limit ``name`` [unit] > 0 of a magnitude, a parameter; None for none."""
    if value is None:
        return None
    return shared_parameter(
        component, name, value, unit=unit, description="upper limit", domain=POSITIVE
    )
