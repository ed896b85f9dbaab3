"""The servo-hydraulic drive of the paper (sections 4 and 5), as flat equations.

:class:`FlatServoDrive` writes the paper's eqs. 12-24 as one list of equations (the
canonical case fixes the numbers the paper leaves open: dead volumes, ``dp_small``).
The same drive composed from library components is :class:`ServoDrive` (in
:mod:`backsim.library.servo_composed`); a test holds both together.

Energy flows are integrated by the model itself (states with fixed start 0), so the
energy balance closes to the integrator's tolerance:

    E_in = E_mech + E_friction + E_throttle + E_leakage + E_tank + E_kinetic + E_compression
"""

from __future__ import annotations

import math

from backsim.library.energy import EnergyFlows
from backsim.library.hydraulics import OVERLAP
from backsim.model.component import Component
from backsim.model.errors import ModelError
from backsim.model.functions import atan, exp, max, reg_root
from backsim.model.variables import FRACTION, NON_NEGATIVE, POSITIVE, Domain, Parameter, der

__all__ = [
    "FlatServoDrive",
    "TABLE_1",
    "TABLE_2",
    "COMMON",
    "UNITS",
    "DESCRIPTIONS",
    "DOMAINS",
    "ENERGY_FLOWS",
    "declare_parameters",
]

#: Table 1 (original design), SI units.
TABLE_1 = {"A_p": 7.6e-4, "alpha": 1.0, "c_V": 8.9e-8, "omega_V": 628.0}
#: Table 2 (improved design), SI units.
TABLE_2 = {"A_p": 6.08e-4, "alpha": 0.5, "c_V": 17.8e-8, "omega_V": 1256.0}
#: Parameters common to both designs (case page), SI units.
COMMON = {
    "C_Li": 1.6e-13,
    "c_s": 0.01,
    "D_V": 0.9,
    "E_max": 1.7e9,
    "F_c0": 100.0,
    "F_s0": 100.0,
    "m": 50.0,
    "p_S": 200e5,
    "p_T": 2e5,
    "s": 0.8,
    "x_o": -0.01,
    "gamma": 800.0,
    "sigma": 1000.0,
    "V_0A": 1e-4,
    "V_0B": 1e-4,
    "dp_small": 1e3,
}

#: Units of the parameters (pint notation).
UNITS = {
    "A_p": "m^2",
    "alpha": "1",
    "c_V": "m^3/(s*Pa^0.5)",
    "omega_V": "rad/s",
    "C_Li": "m^3/(s*Pa)",
    "c_s": "m/s",
    "D_V": "1",
    "E_max": "Pa",
    "F_c0": "N",
    "F_s0": "N",
    "m": "kg",
    "p_S": "Pa",
    "p_T": "Pa",
    "s": "m",
    "x_o": "1",
    "gamma": "s/m",
    "sigma": "N*s/m",
    "V_0A": "m^3",
    "V_0B": "m^3",
    "dp_small": "Pa",
}


#: What each parameter is (for tables and messages).
DESCRIPTIONS = {
    "A_p": "piston area",
    "alpha": "area ratio, annulus to piston",
    "c_V": "valve flow gain",
    "omega_V": "valve natural frequency",
    "C_Li": "internal leakage coefficient",
    "c_s": "Stribeck velocity",
    "D_V": "damping ratio of the spool",
    "E_max": "bulk modulus at infinite pressure",
    "F_c0": "Coulomb friction",
    "F_s0": "static friction",
    "m": "moving mass",
    "p_S": "supply pressure",
    "p_T": "tank pressure",
    "s": "stroke",
    "x_o": "valve overlap, negative for an underlap",
    "gamma": "sharpness of the smooth sign in the friction law",
    "sigma": "viscous friction",
    "V_0A": "dead volume, chamber A",
    "V_0B": "dead volume, chamber B",
    "dp_small": "regularization of the square-root flow law",
}

#: Admissible values of each parameter, the same as the library components declare
#: (:mod:`backsim.library.hydraulics`, :mod:`backsim.library.mechanics`): pressures are
#: absolute, friction and leakage dissipate, the annulus is at most the piston area.
DOMAINS: dict[str, Domain] = {
    "A_p": POSITIVE,
    "alpha": FRACTION,
    "c_V": POSITIVE,
    "omega_V": POSITIVE,
    "C_Li": NON_NEGATIVE,
    "c_s": POSITIVE,
    "D_V": NON_NEGATIVE,
    "E_max": POSITIVE,
    "F_c0": NON_NEGATIVE,
    "F_s0": NON_NEGATIVE,
    "m": POSITIVE,
    "p_S": POSITIVE,
    "p_T": NON_NEGATIVE,
    "s": POSITIVE,
    "x_o": OVERLAP,
    "gamma": POSITIVE,
    "sigma": NON_NEGATIVE,
    "V_0A": POSITIVE,
    "V_0B": POSITIVE,
    "dp_small": POSITIVE,
}


#: The drive's energies (both models): drawn from the supply, delivered to the load, and
#: lost or stored by kind (the canonical case's ``[report]``), so that
#: ``bs.simulate(model, ...).summary()`` needs no arguments.
ENERGY_FLOWS = EnergyFlows(
    energy_in="E_in",
    energy_out="E_mech",
    losses={
        "friction": "E_friction",
        "throttle": "E_throttle",
        "leakage": "E_leakage",
        "tank": "E_tank",
        "compression": "E_compression",
        "kinetic": "E_kinetic",
    },
)


def declare_parameters(
    component: Component, overrides: dict[str, float]
) -> tuple[dict[str, float], dict[str, Parameter]]:
    """Declare the drive's parameters (Table 1 and the common values, then ``overrides``,
    SI units) on ``component``, each with its unit, description and domain
    (:data:`DOMAINS`: an override outside is a ModelError); returns their values and the
    Parameter objects by name."""
    values = {**COMMON, **TABLE_1}
    unknown = set(overrides) - set(values)
    if unknown:
        raise ModelError(
            f"{type(component).__name__}: unknown parameters {sorted(unknown)}; "
            f"known: {sorted(values)}"
        )
    values.update(overrides)
    return values, {
        k: component.parameter(k, v, unit=UNITS[k], description=DESCRIPTIONS[k], domain=DOMAINS[k])
        for k, v in values.items()
    }


def bulk_modulus(p, E_max):  # type: ignore[no-untyped-def]
    """Effective bulk modulus E'(p) = E_max*(1 - exp(-0.4 - 2e-7*p)) [Pa] (paper eq. 21)."""
    return E_max * (1 - exp(-0.4 - 2e-7 * p))


class FlatServoDrive(Component):
    """Valve-controlled differential cylinder, paper eqs. 12-24, as flat equations.

    Input: valve command ``u`` [-]; load ``F_ext`` [N] (an input: prescribe it).
    States (forward): ``x_p`` [m], ``v_p`` [m/s], ``p_A``, ``p_B`` [Pa], spool ``x_V`` [-]
    and ``w_V`` [1/s], plus the energy integrals [J] (declared: :data:`ENERGY_FLOWS`).
    """

    def __init__(self, name: str = "HSS", **parameters: float):
        super().__init__(name, "servo-hydraulic drive, paper eqs. 12-24")
        self.energy_flows = ENERGY_FLOWS
        values, P = declare_parameters(self, parameters)
        A_p, alpha, c_V, omega, D = P["A_p"], P["alpha"], P["c_V"], P["omega_V"], P["D_V"]
        p_S, p_T, x_o, dps = P["p_S"], P["p_T"], P["x_o"], P["dp_small"]
        p_mid = 0.5 * (values["p_S"] + values["p_T"])

        v = self.variable
        self.u = self.input("u", unit="1", description="valve command")
        self.F_ext = self.input("F_ext", unit="N", nominal=1e4, description="external load")
        self.x_p = v("x_p", unit="m", nominal=0.1, fixed=True, min=0.0, max=P["s"])
        self.v_p = v("v_p", unit="m/s", nominal=0.1)
        self.p_A = v("p_A", unit="Pa", start=p_mid, nominal=1e7, min=p_T, max=p_S)
        self.p_B = v("p_B", unit="Pa", start=p_mid, nominal=1e7, min=p_T, max=p_S)
        self.x_V = v("x_V", unit="1", nominal=0.1, min=-1.0, max=1.0, description="valve opening")
        self.w_V = v("w_V", unit="1/s", nominal=10.0)
        self.Q_A = v("Q_A", unit="m^3/s", nominal=1e-4)
        self.Q_B = v("Q_B", unit="m^3/s", nominal=1e-4)
        self.Q_S = v("Q_S", unit="m^3/s", nominal=1e-4, description="flow from the supply")
        self.Q_T = v("Q_T", unit="m^3/s", nominal=1e-4, description="flow to the tank")
        self.Q_Li = v("Q_Li", unit="m^3/s", nominal=1e-6)
        self.F_f = v("F_f", unit="N", nominal=100.0)
        self.C_hA = v("C_hA", unit="m^3/Pa", start=1e-13, nominal=1e-13)
        self.C_hB = v("C_hB", unit="m^3/Pa", start=1e-13, nominal=1e-13)
        self.P_throttle = v("P_throttle", unit="W", nominal=1e3)

        sg = lambda z: max(z, 0.0)  # noqa: E731 - paper eq. 18
        R = lambda dp: reg_root(dp, dps)  # noqa: E731
        Q_PA = c_V * sg(self.x_V - x_o) * R(p_S - self.p_A)
        Q_AT = c_V * sg(-self.x_V - x_o) * R(self.p_A - p_T)
        Q_PB = c_V * sg(-self.x_V - x_o) * R(p_S - self.p_B)
        Q_BT = c_V * sg(self.x_V - x_o) * R(self.p_B - p_T)
        S = 2 / math.pi * atan(P["gamma"] * self.v_p)  # eq. 23
        V_A = P["V_0A"] + A_p * self.x_p
        V_B = P["V_0B"] + alpha * A_p * (P["s"] - self.x_p)
        x_p, v_p, p_A, p_B = self.x_p, self.v_p, self.p_A, self.p_B
        self.equations(
            (P["m"] * der(v_p) == (p_A - alpha * p_B) * A_p - self.F_f - self.F_ext).named(
                "eq. 12: force balance"
            ),
            der(x_p) == v_p,
            (self.C_hA * der(p_A) == self.Q_A - A_p * v_p + self.Q_Li).named(
                "eq. 13: pressure build-up in A"
            ),
            (self.C_hB * der(p_B) == self.Q_B + alpha * A_p * v_p - self.Q_Li).named(
                "eq. 14: pressure build-up in B"
            ),
            der(self.x_V) == self.w_V,
            (
                der(self.w_V)
                == -(omega**2) * self.x_V - 2 * D * omega * self.w_V + omega**2 * self.u
            ).named("eq. 15: spool dynamics"),
            (self.Q_A == Q_PA - Q_AT).named("eq. 16: flow into A"),
            (self.Q_B == Q_PB - Q_BT).named("eq. 17: flow into B"),
            (self.Q_S == Q_PA + Q_PB).named("flow from the supply"),
            (self.Q_T == Q_AT + Q_BT).named("flow to the tank"),
            (self.Q_Li == P["C_Li"] * (p_B - p_A)).named("eq. 19: internal leakage"),
            (self.C_hA * bulk_modulus(p_A, P["E_max"]) == V_A).named("eq. 20/21: C_h,A"),
            (self.C_hB * bulk_modulus(p_B, P["E_max"]) == V_B).named("eq. 20/21: C_h,B"),
            (
                self.F_f
                == P["sigma"] * v_p + S * (P["F_c0"] + P["F_s0"] * exp(-(v_p * S) / P["c_s"]))
            ).named("eq. 22-24: Stribeck friction"),
            (
                self.P_throttle
                == (p_S - p_A) * Q_PA + (p_A - p_T) * Q_AT + (p_S - p_B) * Q_PB + (p_B - p_T) * Q_BT
            ).named("valve throttling power"),
        )
        # Cumulated energies [J], integrated with the model.
        energies = {
            "E_in": (p_S * self.Q_S, "hydraulic energy drawn from the supply"),
            "E_mech": (self.F_ext * v_p, "mechanical work on the load"),
            "E_friction": (self.F_f * v_p, "friction loss"),
            "E_throttle": (self.P_throttle, "valve throttling loss"),
            "E_leakage": (self.Q_Li * (p_B - p_A), "internal leakage loss"),
            "E_tank": (p_T * self.Q_T, "energy returned to the tank"),
            "E_compression": (
                p_A * self.C_hA * der(p_A) + p_B * self.C_hB * der(p_B),
                "compression work stored in the oil",
            ),
        }
        for key, (power, text) in energies.items():
            e = v(key, unit="J", nominal=1e3, fixed=True, description=text)
            self.equations((der(e) == power).named(f"{key}: {text}"))
        self.E_kinetic = v("E_kinetic", unit="J", nominal=1.0)
        self.equations(self.E_kinetic == 0.5 * P["m"] * v_p**2)
