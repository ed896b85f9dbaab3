"""An electromechanical linear axis: motor, ball screw and slide, from backsim's libraries.

The same axis as the servo-hydraulic drive (examples/servo_hydraulic), with a motor
instead of a valve and cylinder. Three architectures, one class each, share the
mechanics (:func:`axis`)::

    DCSpindle          source (u) -- meter -- DC motor === screw -- slide -- load, friction
    DCSpindleInverter  supply (U_dc) -- meter -- H-bridge (d) -- DC motor === screw -- ...
    PMSMSpindle        supply (U_dc) -- meter -- inverter -- PMSM (tau_ref) === screw -- ...

A case file names a class of this file (``[model] file = "spindle.py"``, ``name =
"DCSpindle"``) and frees its command: the voltage ``u``, the duty ``d`` or the torque
demand ``tau_ref``; the backward run computes it from the prescribed motion and load.

Energies [J], each integrated by the model (an energy meter, a state starting at 0)::

    E_drawn - E_regen = E_el                              (net electric energy)
    E_el = E_mech + E_copper + E_friction + E_kinetic + E_magnetic
           (+ E_conduction + E_switching with an inverter)

``E_el`` is the integral of the supply's power ``P_el``, ``E_drawn`` that of
``max(P_el, 0)`` (drawn from the supply), ``E_regen`` that of ``max(-P_el, 0)`` (sent back
to it, as the slide brakes), ``E_copper`` that of the winding losses (``R*i^2``),
``E_friction`` that of ``F_f*v``, ``E_mech`` that of ``F_ext*v`` (work on the load).
``E_kinetic`` (slide and rotor) and ``E_magnetic`` (the windings) are stored.
"""

from __future__ import annotations

from backsim.library.converters import DCMotor
from backsim.library.electrical import (
    ConstantVoltage,
    ElectricalEnergyMeter,
    Ground,
    Pin,
    VoltageSource,
)
from backsim.library.energy import EnergyFlows, EnergyMeter
from backsim.library.inverter import HBridge, ThreePhaseInverter
from backsim.library.mechanics import LoadForce, Mass, StribeckFriction
from backsim.library.pmsm import PMSM
from backsim.library.rotational import Flange, IdealScrew
from backsim.model.component import Component
from backsim.model.variables import NON_NEGATIVE, POSITIVE, Parameter, Variable

#: The axis of the case page: name -> (value [SI], unit, description, domain).
AXIS = {
    "lead": (0.01, "m", "screw lead (travel per revolution)", POSITIVE),
    "m": (50.0, "kg", "slide mass", POSITIVE),
    "sigma": (1000.0, "N*s/m", "viscous friction", NON_NEGATIVE),
    "F_c0": (100.0, "N", "Coulomb friction", NON_NEGATIVE),
    "F_s0": (100.0, "N", "Stribeck (breakaway excess) friction", NON_NEGATIVE),
    "c_s": (0.01, "m/s", "Stribeck velocity", POSITIVE),
    "gamma": (800.0, "s/m", "sharpness of the smooth sign in the friction law", POSITIVE),
}
#: The DC motor of the case page.
DC_MOTOR = {
    "R": (0.5, "Ohm", "armature resistance", POSITIVE),
    "L": (1e-3, "H", "armature inductance", POSITIVE),
    "k": (0.2, "N.m/A", "torque and back-EMF constant (k_t = k_e)", POSITIVE),
    "J": (2e-4, "kg.m^2", "rotor inertia", POSITIVE),
}
#: A surface-magnet PMSM with the DC motor's torque constant (3/2*p*psi = 0.2 N.m/A).
PMSM_MOTOR = {
    "R": (0.25, "Ohm", "phase resistance", POSITIVE),
    "L_d": (0.5e-3, "H", "d-axis inductance", POSITIVE),
    "L_q": (0.5e-3, "H", "q-axis inductance", POSITIVE),
    "psi": (0.2 / 6.0, "Wb", "magnet flux linkage", POSITIVE),
    "p": (4.0, "1", "pole pairs", POSITIVE),
    "J": (2e-4, "kg.m^2", "rotor inertia", POSITIVE),
}
#: The supply and the semiconductors of an average-value inverter.
INVERTER = {
    "U_dc": (150.0, "V", "DC supply voltage", POSITIVE),
    "I_max": (80.0, "A", "inverter current limit", POSITIVE),
    "V_T0": (0.7, "V", "threshold voltage per device", NON_NEGATIVE),
    "r_T": (0.01, "Ohm", "on-resistance per device", NON_NEGATIVE),
    "E_sw": (1e-3, "J", "switching energy per leg and period at I_ref, U_ref", NON_NEGATIVE),
    "f_sw": (16e3, "Hz", "switching frequency", POSITIVE),
    "I_ref": (100.0, "A", "current of the E_sw measurement", POSITIVE),
    "U_ref": (150.0, "V", "voltage of the E_sw measurement", POSITIVE),
}

_MECHANICAL_LOSSES = {"friction": "E_friction", "kinetic": "E_kinetic"}


def declare(component: Component, table: dict[str, tuple]) -> dict[str, Parameter]:
    """The parameters of ``table`` declared on ``component``, by name."""
    return {
        key: component.parameter(key, value, unit=unit, description=text, domain=domain)
        for key, (value, unit, text, domain) in table.items()
    }


def meter(component: Component, key: str, power: Variable, text: str) -> Variable:
    """A top-level energy ``key`` [J], the integral of ``power`` [W] (an EnergyMeter)."""
    m = EnergyMeter(f"meter_{key[2:].lower()}")
    component.add(m)
    component.equations((m.P == power).named(f"{key}: power of the {text}"))
    return component.alias(key, m.E, text)


def axis(component: Component, shaft: Flange, rotor_energy: Variable) -> None:
    """The screw, slide, friction and load driven by the motor ``shaft``; the top-level
    ``x``, ``v``, ``F_f``, input ``F_ext`` and the energies ``E_friction``, ``E_mech``,
    ``E_kinetic`` (slide plus ``rotor_energy``)."""
    P = declare(component, AXIS)
    screw = IdealScrew("screw", P["lead"])
    slide = Mass("slide", P["m"])
    friction = StribeckFriction("friction", P["sigma"], P["F_c0"], P["F_s0"], P["c_s"], P["gamma"])
    load = LoadForce("load")
    for part in (screw, slide, friction, load):
        component.add(part)
    component.connect(shaft, screw.flange_r)
    component.connect(screw.flange_t, slide.flange_a)
    component.connect(slide.flange_b, friction.flange)
    component.connect(slide.flange_b, load.flange)
    F_ext = component.input("F_ext", unit="N", nominal=1e4, description="load force")
    component.connect(F_ext, load.f)
    component.alias("x", slide.s, "slide position")
    component.alias("v", slide.v, "slide velocity")
    component.alias("F_f", friction.F_f, "friction force")
    kinetic = component.variable(
        "E_kinetic", unit="J", nominal=1.0, description="kinetic energy, slide and rotor"
    )
    component.equations(
        (kinetic == slide.E_kinetic + rotor_energy).named("kinetic energy of slide and rotor")
    )
    meter(component, "E_friction", friction.P_loss, "friction loss")
    meter(component, "E_mech", load.P_load, "work on the load")


def supply_meter(
    component: Component, source: tuple[Pin, Pin], load: tuple[Pin, Pin], ground: Ground
) -> None:
    """An electrical energy meter between the supply's + pin and the load's, both - pins
    grounded (``source`` and ``load`` are (+ pin, - pin)); the top-level ``P_el`` [W] and
    the energies ``E_el``, ``E_drawn``, ``E_regen`` [J]."""
    (source_p, source_n), (load_p, load_n) = source, load
    m = ElectricalEnergyMeter("meter")
    component.add(m)
    component.connect(source_p, m.pc)
    component.connect(source_p, m.pv)
    component.connect(m.nc, load_p)
    component.connect(ground.p, m.nv)
    component.alias("P_el", m.P, "electric power from the supply")
    component.alias("E_el", m.net.E, "net electric energy")
    component.alias("E_drawn", m.drawn.E, "energy drawn from the supply")
    component.alias("E_regen", m.regen.E, "energy sent back to the supply")
    for pin in (source_n, load_n):
        component.connect(ground.p, pin)


def inverter_losses(component: Component, converter: Component) -> None:
    """The top-level energies ``E_conduction`` and ``E_switching`` [J] of ``converter``'s
    loss meters (:mod:`backsim.library.inverter`)."""
    for kind in ("conduction", "switching"):
        energy = converter.find(f"meter_{kind}.E")
        assert isinstance(energy, Variable)
        component.alias(f"E_{kind}", energy, f"{kind} losses")


def flows(*electrical: str) -> EnergyFlows:
    """The energy flows of a spindle with the ``electrical`` loss kinds (E_KIND)."""
    losses = {kind: f"E_{kind}" for kind in electrical}
    return EnergyFlows(
        energy_in="E_drawn",
        energy_out="E_mech",
        losses={**losses, **_MECHANICAL_LOSSES},
        regenerated="E_regen",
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
        self.energy_flows = flows("copper", "magnetic")
        P = declare(self, DC_MOTOR)
        ground = self.add(Ground("ground"))
        source = self.add(VoltageSource("source"))
        motor = DCMotor("motor", P["R"], P["L"], P["k"], P["J"])
        self.add(motor)
        supply_meter(self, (source.p, source.n), (motor.p, motor.n), ground)
        self.u = self.input("u", unit="V", nominal=10.0, description="terminal voltage")
        self.connect(self.u, source.v)
        self.alias("i", motor.resistor.i, "armature current")
        self.alias("w", motor.inertia.w, "motor speed")
        self.alias("E_magnetic", motor.inductor.E_magnetic, "magnetic energy")
        meter(self, "E_copper", motor.resistor.P_loss, "copper loss R*i^2")
        axis(self, motor.flange, motor.inertia.E_kinetic)


class DCSpindleInverter(Component):
    """:class:`DCSpindle` with an average-value H-bridge between a constant DC supply
    ``U_dc`` and the motor: conduction and switching losses, a current limit ``I_max``.

    Inputs: the duty ``d`` [1] (freed in a backward run; limited to [-1, 1], the
    modulation limit) and the load ``F_ext`` [N]. Top-level variables as
    :class:`DCSpindle`, with ``u`` [V] the motor's terminal voltage and ``i_abs`` [A]
    the bridge's current magnitude (limited to ``I_max``); energies also
    ``E_conduction`` and ``E_switching``.
    """

    def __init__(self, name: str = "spindle"):
        super().__init__(name, "DC motor behind an H-bridge, ball screw and slide")
        self.energy_flows = flows("copper", "magnetic", "conduction", "switching")
        P = declare(self, DC_MOTOR)
        S = declare(self, INVERTER)
        ground = self.add(Ground("ground"))
        supply = ConstantVoltage("supply", S["U_dc"])
        self.add(supply)
        bridge = HBridge("bridge", **{k: S[k] for k in INVERTER if k != "U_dc"})
        self.add(bridge)
        motor = DCMotor("motor", P["R"], P["L"], P["k"], P["J"])
        self.add(motor)
        supply_meter(self, (supply.p, supply.n), (bridge.dc_p, bridge.dc_n), ground)
        self.connect(bridge.ac_p, motor.p)
        self.connect(bridge.ac_n, motor.n)
        self.d = self.input("d", unit="1", nominal=1.0, description="H-bridge duty")
        self.connect(self.d, bridge.d)
        self.alias("u", bridge.v, "motor terminal voltage")
        self.alias("i", motor.resistor.i, "armature current")
        self.alias("i_abs", bridge.i_abs, "bridge current magnitude")
        self.alias("w", motor.inertia.w, "motor speed")
        self.alias("E_magnetic", motor.inductor.E_magnetic, "magnetic energy")
        meter(self, "E_copper", motor.resistor.P_loss, "copper loss R*i^2")
        inverter_losses(self, bridge)
        axis(self, motor.flange, motor.inertia.E_kinetic)


class PMSMSpindle(Component):
    """A permanent-magnet synchronous motor with an ideal field-oriented current loop,
    fed by an average-value three-phase inverter from a constant DC supply ``U_dc``,
    driving the slide through the ball screw.

    Inputs: the torque demand ``tau_ref`` [N.m] (freed in a backward run) and the load
    ``F_ext`` [N]. Top-level variables: ``i_q`` [A] the q current, ``i_abs`` [A] the
    phase current amplitude (limited to ``I_max``), ``v_abs`` [V] the phase voltage
    amplitude, ``m_index`` [1] the modulation index (limited to 1), ``w`` [rad/s],
    ``x``, ``v``, ``F_f``, ``P_el`` and the energies of the module docstring.
    """

    def __init__(self, name: str = "spindle"):
        super().__init__(name, "PMSM behind a three-phase inverter, ball screw and slide")
        self.energy_flows = flows("copper", "magnetic", "conduction", "switching")
        P = declare(self, PMSM_MOTOR)
        S = declare(self, INVERTER)
        ground = self.add(Ground("ground"))
        supply = ConstantVoltage("supply", S["U_dc"])
        self.add(supply)
        inverter = ThreePhaseInverter("inverter", **{k: S[k] for k in INVERTER if k != "U_dc"})
        self.add(inverter)
        motor = PMSM("motor", P["R"], P["L_d"], P["L_q"], P["psi"], P["p"], P["J"])
        self.add(motor)
        supply_meter(self, (supply.p, supply.n), (inverter.dc_p, inverter.dc_n), ground)
        self.connect(inverter.ac, motor.dq)
        self.tau_ref = self.input("tau_ref", unit="N.m", nominal=1.0, description="torque demand")
        self.connect(self.tau_ref, motor.tau_ref)
        self.alias("i_q", motor.i_q, "q-axis current")
        self.alias("i_abs", inverter.i_abs, "phase current amplitude")
        self.alias("v_abs", inverter.v_abs, "phase voltage amplitude")
        self.alias("m_index", inverter.m, "modulation index")
        self.alias("w", motor.w, "motor speed")
        self.alias("E_magnetic", motor.E_magnetic, "magnetic energy")
        meter(self, "E_copper", motor.P_copper, "copper losses 3/2*R*(i_d^2 + i_q^2)")
        inverter_losses(self, inverter)
        axis(self, motor.flange, motor.E_kinetic)
