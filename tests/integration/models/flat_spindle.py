"""The electromechanical spindle of examples/electromechanical_spindle written as one flat
list of equations, by hand, without any library component: the independent truth the
library build is tested against (tests/integration/test_spindle.py)."""

from __future__ import annotations

import math

from backsim.model import Component, der
from backsim.model.functions import atan, exp, max

#: name -> (value [SI], unit)
PARAMETERS = {
    "R": (0.5, "Ohm"),
    "L": (1e-3, "H"),
    "k": (0.2, "N.m/A"),
    "J": (2e-4, "kg.m^2"),
    "lead": (0.01, "m"),
    "m": (50.0, "kg"),
    "sigma": (1000.0, "N*s/m"),
    "F_c0": (100.0, "N"),
    "F_s0": (100.0, "N"),
    "c_s": (0.01, "m/s"),
    "gamma": (800.0, "s/m"),
}


class FlatSpindle(Component):
    """DC motor, ideal ball screw, slide with Stribeck friction, as flat equations::

    u = R*i + L*der(i) + k*w                    armature circuit
    J*der(w) = k*i - tau_s                      rotor; tau_s: torque the screw takes
    2*pi*x = lead*phi,  w = der(phi)            screw kinematics
    2*pi*tau_s = lead*F_s                       lossless screw: tau_s*w = F_s*v
    m*der(v) = F_s - F_f - F_ext,  v = der(x)   slide; the load opposes +x
    F_f = sigma*v + S*(F_c0 + F_s0*exp(-v*S/c_s)),  S = (2/pi)*atan(gamma*v)
    """

    def __init__(self, name: str = "flat"):
        super().__init__(name)
        p = {k: self.parameter(k, v, unit=u) for k, (v, u) in PARAMETERS.items()}
        R, L, k, J, lead = p["R"], p["L"], p["k"], p["J"], p["lead"]
        self.u = self.input("u", unit="V", nominal=10.0)
        self.F_ext = self.input("F_ext", unit="N", nominal=1e4)
        var = self.variable
        self.i, self.w, self.phi = (
            var("i", unit="A"),
            var("w", unit="rad/s"),
            var("phi", unit="rad"),
        )
        self.tau_s, self.F_s = var("tau_s", unit="N.m"), var("F_s", unit="N")
        self.x, self.v, self.F_f = var("x", unit="m"), var("v", unit="m/s"), var("F_f", unit="N")
        self.P_el = var("P_el", unit="W", nominal=1e3)
        names = ("E_el", "E_drawn", "E_regen", "E_copper", "E_friction", "E_mech")
        E = {n: var(n, unit="J", nominal=1e3, start=0.0, fixed=True) for n in names}
        self.E_kinetic, self.E_magnetic = var("E_kinetic", unit="J"), var("E_magnetic", unit="J")
        i, w, x, v = self.i, self.w, self.x, self.v
        S = (2.0 / math.pi) * atan(p["gamma"] * v)
        self.equations(
            self.u == R * i + L * der(i) + k * w,
            J * der(w) == k * i - self.tau_s,
            2.0 * math.pi * x == lead * self.phi,
            w == der(self.phi),
            2.0 * math.pi * self.tau_s == lead * self.F_s,
            p["m"] * der(v) == self.F_s - self.F_f - self.F_ext,
            v == der(x),
            self.F_f == p["sigma"] * v + S * (p["F_c0"] + p["F_s0"] * exp(-v * S / p["c_s"])),
            self.P_el == self.u * i,
            der(E["E_el"]) == self.P_el,
            der(E["E_drawn"]) == max(self.P_el, 0.0),
            der(E["E_regen"]) == max(-self.P_el, 0.0),
            der(E["E_copper"]) == R * i**2,
            der(E["E_friction"]) == self.F_f * v,
            der(E["E_mech"]) == self.F_ext * v,
            self.E_kinetic == 0.5 * p["m"] * v**2 + 0.5 * J * w**2,
            self.E_magnetic == 0.5 * L * i**2,
        )
        for n, e in E.items():
            setattr(self, n, e)
