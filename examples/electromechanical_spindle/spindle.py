"""An electromechanical linear axis: DC motor, ball screw and slide, from backsim's libraries.

The same axis as the servo-hydraulic drive (examples/servo_hydraulic), with a motor
instead of a valve and cylinder::

    source (u) --+-- meter --- motor (R, L, k, J) === screw (lead) --- slide (m) --- load (F_ext)
                 |                                                        \\-- friction
    ground ------+

A case file names the class of this file (``[model] file = "spindle.py"``, ``name =
"DCSpindle"``); the backward run computes the voltage ``u`` the prescribed motion needs.

Energies [J], each integrated by the model (an energy meter, a state starting at 0)::

    E_el = E_drawn - E_regen                                    (net electric energy)
    E_el = E_mech + E_copper + E_friction + E_kinetic + E_magnetic

``E_el`` is the integral of ``u*i``, ``E_drawn`` that of ``max(u*i, 0)`` (drawn from the
source), ``E_regen`` that of ``max(-u*i, 0)`` (sent back to it), ``E_copper`` that of
``R*i^2``, ``E_friction`` that of ``F_f*v``, ``E_mech`` that of ``F_ext*v`` (work on the
load). ``E_kinetic`` (slide and rotor) and ``E_magnetic`` (``L*i^2/2``) are stored.
"""

from __future__ import annotations

from backsim.library.converters import DCMotor
from backsim.library.electrical import ElectricalEnergyMeter, Ground, VoltageSource
from backsim.library.energy import EnergyFlows, EnergyMeter
from backsim.library.mechanics import LoadForce, Mass, StribeckFriction
from backsim.library.rotational import IdealScrew
from backsim.model.component import Component
from backsim.model.variables import NON_NEGATIVE, POSITIVE

#: The axis of the case page: name -> (value [SI], unit, description, domain).
PARAMETERS = {
    "R": (0.5, "Ohm", "armature resistance", POSITIVE),
    "L": (1e-3, "H", "armature inductance", POSITIVE),
    "k": (0.2, "N.m/A", "torque and back-EMF constant (k_t = k_e)", POSITIVE),
    "J": (2e-4, "kg.m^2", "rotor inertia", POSITIVE),
    "lead": (0.01, "m", "screw lead (travel per revolution)", POSITIVE),
    "m": (50.0, "kg", "slide mass", POSITIVE),
    "sigma": (1000.0, "N*s/m", "viscous friction", NON_NEGATIVE),
    "F_c0": (100.0, "N", "Coulomb friction", NON_NEGATIVE),
    "F_s0": (100.0, "N", "Stribeck (breakaway excess) friction", NON_NEGATIVE),
    "c_s": (0.01, "m/s", "Stribeck velocity", POSITIVE),
    "gamma": (800.0, "s/m", "sharpness of the smooth sign in the friction law", POSITIVE),
}

ENERGY_FLOWS = EnergyFlows(
    energy_in="E_drawn",
    regenerated="E_regen",
    energy_out="E_mech",
    losses={
        "copper": "E_copper",
        "friction": "E_friction",
        "kinetic": "E_kinetic",
        "magnetic": "E_magnetic",
    },
)


class DCSpindle(Component):
    """DC motor driving a slide through an ideal ball screw, fed by an ideal voltage source.

    Inputs: the terminal voltage ``u`` [V] (freed in a backward run) and the load
    ``F_ext`` [N], which opposes positive ``x``. Top-level variables: ``i`` [A] armature
    current, ``w`` [rad/s] motor speed, ``x`` [m], ``v`` [m/s] slide position and
    velocity, ``F_f`` [N] friction force, ``P_el`` [W] electric power ``u*i``, and the
    energies of the module docstring.
    """

    def __init__(self, name: str = "spindle"):
        super().__init__(name, "DC motor, ball screw and slide")
        self.energy_flows = ENERGY_FLOWS
        P = {
            key: self.parameter(key, value, unit=unit, description=text, domain=domain)
            for key, (value, unit, text, domain) in PARAMETERS.items()
        }

        self.ground = self.add(Ground("ground"))
        self.source = self.add(VoltageSource("source"))
        self.meter = ElectricalEnergyMeter("meter")
        self.add(self.meter)
        self.motor = DCMotor("motor", P["R"], P["L"], P["k"], P["J"])
        self.add(self.motor)
        self.screw = IdealScrew("screw", P["lead"])
        self.add(self.screw)
        self.slide = Mass("slide", P["m"])
        self.add(self.slide)
        self.friction = StribeckFriction(
            "friction", P["sigma"], P["F_c0"], P["F_s0"], P["c_s"], P["gamma"]
        )
        self.add(self.friction)
        self.load = LoadForce("load")
        self.add(self.load)

        # source + -> meter (current path) -> motor -> ground; meter voltage path across
        self.connect(self.source.p, self.meter.pc)
        self.connect(self.source.p, self.meter.pv)
        self.connect(self.meter.nc, self.motor.p)
        for pin in (self.source.n, self.motor.n, self.meter.nv):
            self.connect(self.ground.p, pin)
        self.connect(self.motor.flange, self.screw.flange_r)
        self.connect(self.screw.flange_t, self.slide.flange_a)
        self.connect(self.slide.flange_b, self.friction.flange)
        self.connect(self.slide.flange_b, self.load.flange)

        self.u = self.input("u", unit="V", nominal=10.0, description="terminal voltage")
        self.F_ext = self.input("F_ext", unit="N", nominal=1e4, description="load force")
        self.connect(self.u, self.source.v)
        self.connect(self.F_ext, self.load.f)

        self.i = self.alias("i", self.motor.resistor.i, "armature current")
        self.w = self.alias("w", self.motor.inertia.w, "motor speed")
        self.x = self.alias("x", self.slide.s, "slide position")
        self.v = self.alias("v", self.slide.v, "slide velocity")
        self.F_f = self.alias("F_f", self.friction.F_f, "friction force")
        self.P_el = self.alias("P_el", self.meter.P, "electric power u*i")
        self.E_el = self.alias("E_el", self.meter.net.E, "net electric energy")
        self.E_drawn = self.alias("E_drawn", self.meter.drawn.E, "energy drawn from the source")
        self.E_regen = self.alias("E_regen", self.meter.regen.E, "energy sent back to the source")
        self.E_magnetic = self.alias("E_magnetic", self.motor.inductor.E_magnetic)
        self.E_kinetic = self.variable(
            "E_kinetic", unit="J", nominal=1.0, description="kinetic energy, slide and rotor"
        )
        self.equations(
            (self.E_kinetic == self.slide.E_kinetic + self.motor.inertia.E_kinetic).named(
                "kinetic energy of slide and rotor"
            )
        )
        powers = {
            "E_copper": (self.motor.resistor.P_loss, "copper loss R*i^2"),
            "E_friction": (self.friction.P_loss, "friction loss"),
            "E_mech": (self.load.P_load, "work on the load"),
        }
        for key, (power, text) in powers.items():
            meter = EnergyMeter(f"meter_{key[2:].lower()}")
            self.add(meter)
            self.equations((meter.P == power).named(f"{key}: power of the {text}"))
            setattr(self, key, self.alias(key, meter.E, text))
