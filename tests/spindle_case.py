"""A second drive for the architecture tests: a DC motor driving the servo's slide
through an ideal ball screw, built from backsim.library parts in a model file next to
its case file, on the servo case's duty cycle (copied from its text, with the
prescribed variables renamed ``x_p`` -> ``x`` and ``F_ext`` -> ``F``).

``write_spindle_case(folder)`` writes ``drive.py`` and the case file into ``folder``;
``replace`` edits the case text (old -> new, each found once) to plant a change.
"""

from __future__ import annotations

import re
from pathlib import Path

from conftest import SERVO_CASE

#: The model file: class Spindle, with the electric power P [W] into the motor, the
#: energies drawn (E_drawn: integral of max(P, 0)) and regenerated (E_regen: integral of
#: max(-P, 0)), and copper, friction and load energies.
DRIVE = """
from backsim.library.converters import DCMotor
from backsim.library.electrical import ElectricalEnergyMeter, Ground, VoltageSource
from backsim.library.energy import EnergyMeter
from backsim.library.mechanics import LoadForce, Mass, StribeckFriction
from backsim.library.rotational import IdealScrew
from backsim.model.component import Component


class Spindle(Component):
    def __init__(self, name="spindle"):
        super().__init__(name, "DC motor, ball screw and slide")
        self.ground = self.add(Ground("ground"))
        self.source = self.add(VoltageSource("source"))
        self.meter = self.add(ElectricalEnergyMeter("meter"))
        self.motor = self.add(DCMotor("motor", 0.5, 1e-3, 0.2, 2e-4))
        self.screw = self.add(IdealScrew("screw", 0.01))
        self.slide = self.add(Mass("slide", 50.0))
        self.friction = self.add(StribeckFriction("friction", 1000.0, 100.0, 100.0, 0.01, 800.0))
        self.load = self.add(LoadForce("load"))
        self.connect(self.source.n, self.ground.p)
        self.connect(self.source.p, self.meter.pc)
        self.connect(self.meter.pc, self.meter.pv)
        self.connect(self.meter.nc, self.motor.p)
        self.connect(self.meter.nv, self.ground.p)
        self.connect(self.motor.n, self.ground.p)
        self.connect(self.motor.flange, self.screw.flange_r)
        self.connect(self.screw.flange_t, self.slide.flange_a)
        self.connect(self.slide.flange_b, self.friction.flange)
        self.connect(self.slide.flange_b, self.load.flange)
        self.u = self.input("u", unit="V", nominal=10.0, description="motor voltage")
        self.F = self.input("F", unit="N", nominal=1e4, description="load force")
        self.connect(self.u, self.source.v)
        self.connect(self.F, self.load.f)
        self.x = self.alias("x", self.slide.s, "slide position")
        self.i = self.alias("i", self.motor.resistor.i, "armature current")
        self.P = self.alias("P", self.meter.P, "electric power into the motor")
        self.E_drawn = self.alias("E_drawn", self.meter.drawn.E, "energy drawn")
        self.E_regen = self.alias("E_regen", self.meter.regen.E, "energy sent back")
        for key, power in {
            "E_copper": self.motor.resistor.P_loss,
            "E_friction": self.friction.P_loss,
            "E_mech": self.load.P_load,
        }.items():
            meter = self.add(EnergyMeter(f"meter_{key}"))
            self.equations(meter.P == power)
            setattr(self, key, self.alias(key, meter.E))
"""

#: What the case file says besides the servo's duty cycle, phases and simulation.
HEAD = """title = "Electromechanical spindle"

[model]
name = "Spindle"
file = "drive.py"
free = ["u"]

[parameters]
"motor.L" = "1e-3 H"
"motor.k" = "0.2 N*m/A"
"motor.J" = "2e-4 kg*m^2"
"screw.lead" = "10 mm"
"slide.m" = "50 kg"
"friction.sigma" = "1000 N*s/m"
"friction.F_c0" = "100 N"
"friction.F_s0" = "100 N"
"friction.c_s" = "0.01 m/s"
"friction.gamma" = "800 s/m"

[variants.r050]
label = "R 0.5 Ohm"
"motor.R" = "0.5 Ohm"

[variants.r025]
label = "R 0.25 Ohm"
"motor.R" = "0.25 Ohm"

[limits]
i = { lower = -60, upper = 60, label = "current limit" }

[report]
energy_in = "E_drawn"
energy_mech = "E_mech"
losses = { copper = "E_copper", friction = "E_friction" }
regenerated = "E_regen"
power_in = "P"

"""

#: The current limit of the case [A].
CURRENT_LIMIT = 60.0


def servo_section(text: str, header: str, until: str) -> str:
    """The servo case's text from the line ``header`` up to the line ``until``."""
    start = text.index(header)
    return text[start : text.index(until, start)]


def spindle_text() -> str:
    """The spindle case: its own model and report, the servo's duty cycle, phases and
    simulation settings."""
    servo = SERVO_CASE.read_text(encoding="utf-8")
    lines = servo_section(servo, "[duty_cycle.x_p]", "\n[limits]").rstrip().splitlines()
    while lines[-1].startswith("#"):  # the comment of [limits]
        lines.pop()
    duty = "\n".join(lines) + "\n"
    duty = duty.replace("[duty_cycle.x_p]", "[duty_cycle.x]")
    duty = duty.replace("[duty_cycle.F_ext]", "[duty_cycle.F]")
    simulation = servo[servo.index("[simulation]") :]
    return HEAD + duty + "\n" + simulation


def write_spindle_case(
    folder: Path, name: str = "spindle.toml", replace: dict[str, str] | None = None
) -> Path:
    """``drive.py`` and the case file ``name`` in ``folder``; returns the case's path."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "drive.py").write_text(DRIVE, encoding="utf-8")
    text = spindle_text()
    for old, new in (replace or {}).items():
        assert len(re.findall(re.escape(old), text)) == 1, old
        text = text.replace(old, new)
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path
