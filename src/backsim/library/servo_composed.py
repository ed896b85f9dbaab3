"""The servo-hydraulic drive of the paper (sections 4, 5) composed from library components.

:class:`ServoDrive` is the same drive as :class:`~backsim.library.servo.FlatServoDrive`,
built by connecting components instead of writing eqs. 12-24 as one list::

    supply (p_S) --P  valve  A-- A  cylinder  flange -- mass -- friction
    tank   (p_T) --T         B-- B                          \\-- load (F_ext)

How the two models share their interface:

- **Parameters.** The drive declares the flat model's parameters under the same names
  (``A_p``, ``alpha``, ``c_V``, ``omega_V``, ..., values from
  :data:`~backsim.library.servo.COMMON` and :data:`~backsim.library.servo.TABLE_1`) and
  hands the :class:`~backsim.model.variables.Parameter` objects to its components, which
  use them instead of declaring their own (a component parameter is either a number or a
  parameter of an enclosing component). So one parameter dict such as
  ``{"A_p": 6.08e-4, "alpha": 0.5}`` runs either model, and there is exactly one ``A_p``
  (no copy that could disagree).
- **Variables.** The drive declares top-level variables with the flat model's names
  (``u``, ``F_ext``, ``x_p``, ``v_p``, ``p_A``, ``p_B``, ``x_V``, ``w_V``, ``Q_A``,
  ``Q_B``, ``Q_S``, ``Q_T``, ``Q_Li``, ``F_f``, ``C_hA``, ``C_hB``, ``P_throttle``,
  ``E_kinetic`` and the energies ``E_in``, ``E_mech``, ``E_friction``, ``E_throttle``,
  ``E_leakage``, ``E_tank``, ``E_compression``), each tied to its component variable by an
  alias equation ``x == component.x``. The compiler eliminates alias equations, so they
  cost nothing; the component variables remain available (``cylinder.p_A``) as well.
  ``u`` and ``F_ext`` are signal inputs connected to ``valve.u`` and ``load.f``.

Energies [J] are integrated by :class:`~backsim.library.energy.EnergyMeter` components
(``meter_in`` ...) fed by the components' power variables, so that

    E_in = E_mech + E_friction + E_throttle + E_leakage + E_tank + E_kinetic + E_compression
"""

from __future__ import annotations

from backsim.library.energy import EnergyMeter
from backsim.library.hydraulics import DifferentialCylinder, PressureSource, ServoValve, Tank
from backsim.library.mechanics import LoadForce, Mass, StribeckFriction
from backsim.library.servo import ENERGY_FLOWS, declare_parameters
from backsim.model.component import Component

__all__ = ["ServoDrive"]

#: Energy name -> (meter name, description).
_ENERGIES = {
    "E_in": ("meter_in", "hydraulic energy drawn from the supply"),
    "E_mech": ("meter_mech", "mechanical work on the load"),
    "E_friction": ("meter_friction", "friction loss"),
    "E_throttle": ("meter_throttle", "valve throttling loss"),
    "E_leakage": ("meter_leakage", "internal leakage loss"),
    "E_tank": ("meter_tank", "energy returned to the tank"),
    "E_compression": ("meter_compression", "compression work stored in the oil"),
}


class ServoDrive(Component):
    """Valve-controlled differential cylinder (paper eqs. 12-24) composed of components.

    Components: ``supply`` (:class:`PressureSource`, ``p_S``), ``tank`` (:class:`Tank`,
    ``p_T``), ``valve`` (:class:`ServoValve`), ``cylinder``
    (:class:`DifferentialCylinder`, pressures limited to ``[p_T, p_S]`` as in the flat
    model), ``mass`` (:class:`Mass`), ``friction`` (:class:`StribeckFriction`), ``load``
    (:class:`LoadForce`) and seven :class:`EnergyMeter` ``meter_*``.

    Inputs: valve command ``u`` [-], load ``F_ext`` [N]. Parameters and top-level
    variables: the names of :class:`~backsim.library.servo.FlatServoDrive` (see the
    module docstring); ``**parameters`` override the defaults (SI units) by those names.
    """

    def __init__(self, name: str = "HSS", **parameters: float):
        super().__init__(name, "servo-hydraulic drive composed of components")
        self.energy_flows = ENERGY_FLOWS  # the flat model's energy names, aliased below
        values, P = declare_parameters(self, parameters)
        p_mid = 0.5 * (values["p_S"] + values["p_T"])

        # components --------------------------------------------------------------------
        self.supply = PressureSource("supply", P["p_S"])
        self.add(self.supply)
        self.tank = Tank("tank", P["p_T"])
        self.add(self.tank)
        self.valve = ServoValve("valve", P["c_V"], P["x_o"], P["dp_small"], P["omega_V"], P["D_V"])
        self.add(self.valve)
        self.cylinder = DifferentialCylinder(
            "cylinder",
            P["A_p"],
            P["alpha"],
            P["s"],
            P["V_0A"],
            P["V_0B"],
            P["E_max"],
            P["C_Li"],
            p_min=P["p_T"],
            p_max=P["p_S"],
            p_start=p_mid,
        )
        self.add(self.cylinder)
        self.mass = Mass("mass", P["m"])
        self.add(self.mass)
        self.friction = StribeckFriction(
            "friction", P["sigma"], P["F_c0"], P["F_s0"], P["c_s"], P["gamma"]
        )
        self.add(self.friction)
        self.load = LoadForce("load")
        self.add(self.load)
        self.connect(self.supply.port, self.valve.P)
        self.connect(self.tank.port, self.valve.T)
        self.connect(self.valve.A, self.cylinder.A)
        self.connect(self.valve.B, self.cylinder.B)
        self.connect(self.cylinder.flange, self.mass.flange_a)
        self.connect(self.mass.flange_b, self.friction.flange)
        self.connect(self.mass.flange_b, self.load.flange)

        # inputs ------------------------------------------------------------------------
        self.u = self.input("u", unit="1", description="valve command")
        self.F_ext = self.input("F_ext", unit="N", nominal=1e4, description="external load")
        self.connect(self.u, self.valve.u)
        self.connect(self.F_ext, self.load.f)

        # top-level aliases with the flat model's names ---------------------------------
        cyl, valve = self.cylinder, self.valve
        self.x_p = self.alias("x_p", cyl.x_p, "piston position")
        self.v_p = self.alias("v_p", cyl.v_p, "piston velocity")
        self.p_A = self.alias("p_A", cyl.p_A, "pressure in chamber A")
        self.p_B = self.alias("p_B", cyl.p_B, "pressure in chamber B")
        self.x_V = self.alias("x_V", valve.x_V, "valve opening")
        self.w_V = self.alias("w_V", valve.w_V, "spool velocity")
        self.Q_A = self.alias("Q_A", cyl.Q_A, "flow into A")
        self.Q_B = self.alias("Q_B", cyl.Q_B, "flow into B")
        self.Q_S = self.alias("Q_S", self.supply.Q, "flow from the supply")
        self.Q_T = self.alias("Q_T", self.tank.Q, "flow to the tank")
        self.Q_Li = self.alias("Q_Li", cyl.Q_Li, "internal leakage B -> A")
        self.F_f = self.alias("F_f", self.friction.F_f, "friction force")
        self.C_hA = self.alias("C_hA", cyl.C_hA, "hydraulic capacity A")
        self.C_hB = self.alias("C_hB", cyl.C_hB, "hydraulic capacity B")
        self.P_throttle = self.alias("P_throttle", valve.P_throttle, "throttling power")
        self.E_kinetic = self.alias("E_kinetic", self.mass.E_kinetic, "kinetic energy")

        # energies ----------------------------------------------------------------------
        powers = {
            "E_in": self.supply.P,
            "E_mech": self.load.P_load,
            "E_friction": self.friction.P_loss,
            "E_throttle": valve.P_throttle,
            "E_leakage": cyl.P_leakage,
            "E_tank": self.tank.P,
            "E_compression": cyl.P_compression,
        }
        for key, (meter_name, text) in _ENERGIES.items():
            meter = EnergyMeter(meter_name)
            self.add(meter)
            self.equations((meter.P == powers[key]).named(f"{key}: power of {text}"))
            setattr(self, key, self.alias(key, meter.E, text))
