"""Hydraulics: ports, pressure sources, a 4/3 servo valve, a differential cylinder, volumes.

A :class:`HydraulicPort` carries the pressure ``p`` [Pa] (potential) and the volume flow
``q`` [m^3/s] (flow), positive *into* the component that owns the port (Modelica
convention). Parameters accept numbers or parameters of an enclosing component (see
:func:`backsim.library.mechanics.shared_parameter`) and declare their physical domain:
pressures are absolute (a supply > 0 Pa, a tank >= 0 Pa), areas, volumes, the stroke and
bulk moduli are > 0, the leakage coefficient is >= 0, the area ratio lies in (0, 1].

Sources: the servo-hydraulic drive of the paper, section 4 (eqs. 13-21).
"""

from __future__ import annotations

from backsim.library.mechanics import Flange, ParameterLike, shared_parameter
from backsim.model.component import Component, Connector
from backsim.model.expr import Expr, ExprLike
from backsim.model.functions import exp, max, reg_root
from backsim.model.variables import FRACTION, NON_NEGATIVE, POSITIVE, Domain, der

#: A relative valve overlap: beyond +-1 (the full opening) the valve never opens or never
#: closes.
OVERLAP = Domain(-1.0, 1.0, min_open=True, max_open=True)

__all__ = [
    "OVERLAP",
    "DifferentialCylinder",
    "FixedVolume",
    "HydraulicPort",
    "PressureSource",
    "ServoValve",
    "Tank",
    "bulk_modulus",
]


def bulk_modulus(p: ExprLike, E_max: ExprLike) -> Expr:
    """Effective bulk modulus ``E'(p) = E_max*(1 - exp(-0.4 - 2e-7*p))`` [Pa] (paper eq. 21).

    ``p`` [Pa] is the absolute pressure; the factor models entrained air.
    """
    return E_max * (1 - exp(-0.4 - 2e-7 * p))  # type: ignore[operator]


class HydraulicPort(Connector):
    """Hydraulic port: pressure ``p`` [Pa] (potential), volume flow ``q`` [m^3/s] (flow).

    ``q`` is positive into the component owning the port (Modelica.Fluid's ``m_flow``
    convention, here as an incompressible volume flow). The port's start values are 0, so
    that a connection set takes its start pressure from the component that knows one
    (a source's pressure, a chamber's ``p_start``).
    """

    def __init__(self, name: str):
        super().__init__(name)
        self.p = self.potential("p", unit="Pa", nominal=1e7, description="pressure")
        self.q = self.flow("q", unit="m^3/s", nominal=1e-4, description="volume flow in")


class PressureSource(Component):
    """Constant-pressure supply (pump with pressure control; cf. Modelica.Fluid
    ``Sources.FixedBoundary``).

    Equations::

        port.p = p                 [Pa]
        Q = -port.q                [m^3/s]  flow delivered into the circuit
        P = p*Q                    [W]      hydraulic power delivered (paper: p_S*Q_S)

    ``p`` [Pa] > 0, absolute.
    """

    def __init__(self, name: str, p: ParameterLike):
        super().__init__(name, "constant-pressure source")
        self.p = shared_parameter(
            self, "p", p, unit="Pa", description="supply pressure", domain=POSITIVE
        )
        self.port = HydraulicPort("port")
        self.add(self.port)
        self.port.p.start = self.p.value  # a consistent guess for the whole connection set
        self.Q = self.variable("Q", unit="m^3/s", nominal=1e-4, description="delivered flow")
        self.P = self.variable("P", unit="W", nominal=1e3, description="delivered power")
        self.equations(
            self.port.p == self.p,
            self.Q == -self.port.q,
            (self.P == self.p * self.Q).named("delivered hydraulic power"),
        )


class Tank(Component):
    """Tank (return line) at constant pressure ``p`` [Pa].

    Equations::

        port.p = p                 [Pa]
        Q = port.q                 [m^3/s]  flow into the tank
        P = p*Q                    [W]      hydraulic power returned (paper: p_T*Q_T)

    ``p`` [Pa] >= 0, absolute.
    """

    def __init__(self, name: str, p: ParameterLike):
        super().__init__(name, "tank")
        self.p = shared_parameter(
            self, "p", p, unit="Pa", description="tank pressure", domain=NON_NEGATIVE
        )
        self.port = HydraulicPort("port")
        self.add(self.port)
        self.port.p.start = self.p.value  # a consistent guess for the whole connection set
        self.Q = self.variable("Q", unit="m^3/s", nominal=1e-4, description="flow into tank")
        self.P = self.variable("P", unit="W", nominal=1e3, description="power into tank")
        self.equations(
            self.port.p == self.p,
            self.Q == self.port.q,
            (self.P == self.p * self.Q).named("returned hydraulic power"),
        )


class ServoValve(Component):
    """4/3 servo valve with second-order spool dynamics (paper eqs. 15-18).

    Ports ``P`` (supply), ``T`` (tank), ``A``, ``B``; signal input ``u`` [-] (command).
    Spool (eq. 15), opening ``x_V`` [-] in [-1, 1] (limits reported, not enforced)::

        der(x_V) = w_V
        der(w_V) = -omega^2*x_V - 2*D*omega*w_V + omega^2*u

    Orifice flows [m^3/s] (eqs. 16-18) with ``sg(z) = max(z, 0)`` and the regularized
    root ``R(dp) = reg_root(dp, dp_small)`` (eq. 2)::

        Q_PA = c_V*sg( x_V - x_o)*R(p_P - p_A)     Q_AT = c_V*sg(-x_V - x_o)*R(p_A - p_T)
        Q_PB = c_V*sg(-x_V - x_o)*R(p_P - p_B)     Q_BT = c_V*sg( x_V - x_o)*R(p_B - p_T)

    Port flows (into the valve): ``P.q = Q_PA + Q_PB``, ``T.q = -(Q_AT + Q_BT)``,
    ``A.q = -(Q_PA - Q_AT)``, ``B.q = -(Q_PB - Q_BT)``. Throttling loss [W]::

        P_throttle = (p_P-p_A)*Q_PA + (p_A-p_T)*Q_AT + (p_P-p_B)*Q_PB + (p_B-p_T)*Q_BT

    Parameters: ``c_V`` [m^3/(s*Pa^0.5)] > 0 flow coefficient, ``x_o`` [-] in (-1, 1)
    overlap (negative: underlap), ``dp_small`` [Pa] > 0 regularization, ``omega``
    [rad/s] > 0 spool eigenfrequency, ``D`` [-] >= 0 damping ratio. No Modelica Standard
    Library equivalent (cf. the 4/3 valves of hydraulics libraries such as HyLib).
    """

    def __init__(
        self,
        name: str,
        c_V: ParameterLike,
        x_o: ParameterLike,
        dp_small: ParameterLike,
        omega: ParameterLike,
        D: ParameterLike,
    ):
        super().__init__(name, "4/3 servo valve, paper eqs. 15-18")
        p = shared_parameter
        self.c_V = p(
            self,
            "c_V",
            c_V,
            unit="m^3/(s*Pa^0.5)",
            description="flow coefficient",
            domain=POSITIVE,
        )
        self.x_o = p(self, "x_o", x_o, unit="1", description="spool overlap", domain=OVERLAP)
        self.dp_small = p(
            self, "dp_small", dp_small, unit="Pa", description="regularization", domain=POSITIVE
        )
        self.omega = p(
            self, "omega", omega, unit="rad/s", description="spool eigenfrequency", domain=POSITIVE
        )
        self.D = p(self, "D", D, unit="1", description="spool damping ratio", domain=NON_NEGATIVE)
        self.P = HydraulicPort("P")
        self.add(self.P)
        self.T = HydraulicPort("T")
        self.add(self.T)
        self.A = HydraulicPort("A")
        self.add(self.A)
        self.B = HydraulicPort("B")
        self.add(self.B)
        self.u = self.input("u", unit="1", nominal=0.1, description="valve command")
        self.x_V = self.variable(
            "x_V", unit="1", nominal=0.1, min=-1.0, max=1.0, description="valve opening"
        )
        self.w_V = self.variable("w_V", unit="1/s", nominal=10.0, description="spool velocity")
        flow = {"unit": "m^3/s", "nominal": 1e-4}
        self.Q_PA = self.variable("Q_PA", **flow, description="flow P -> A")
        self.Q_AT = self.variable("Q_AT", **flow, description="flow A -> T")
        self.Q_PB = self.variable("Q_PB", **flow, description="flow P -> B")
        self.Q_BT = self.variable("Q_BT", **flow, description="flow B -> T")
        self.P_throttle = self.variable(
            "P_throttle", unit="W", nominal=1e3, description="throttling power loss"
        )

        def sg(z: Expr) -> Expr:
            return max(z, 0.0)  # eq. 18

        def R(dp: Expr) -> Expr:
            return reg_root(dp, self.dp_small)  # eq. 2

        pP, pT, pA, pB = self.P.p, self.T.p, self.A.p, self.B.p
        x, w, om = self.x_V, self.w_V, self.omega
        self.equations(
            der(x) == w,
            (der(w) == -(om**2) * x - 2 * self.D * om * w + om**2 * self.u).named(
                "eq. 15: spool dynamics"
            ),
            (self.Q_PA == self.c_V * sg(x - self.x_o) * R(pP - pA)).named("orifice P-A"),
            (self.Q_AT == self.c_V * sg(-x - self.x_o) * R(pA - pT)).named("orifice A-T"),
            (self.Q_PB == self.c_V * sg(-x - self.x_o) * R(pP - pB)).named("orifice P-B"),
            (self.Q_BT == self.c_V * sg(x - self.x_o) * R(pB - pT)).named("orifice B-T"),
            (self.P.q == self.Q_PA + self.Q_PB).named("flow from P"),
            (self.T.q == -(self.Q_AT + self.Q_BT)).named("flow to T"),
            (self.A.q == -(self.Q_PA - self.Q_AT)).named("eq. 16: flow to A"),
            (self.B.q == -(self.Q_PB - self.Q_BT)).named("eq. 17: flow to B"),
            (
                self.P_throttle
                == (pP - pA) * self.Q_PA
                + (pA - pT) * self.Q_AT
                + (pP - pB) * self.Q_PB
                + (pB - pT) * self.Q_BT
            ).named("valve throttling power"),
        )


class DifferentialCylinder(Component):
    """Differential (single-rod) cylinder with compressible oil and internal leakage.

    Ports ``A`` (piston side), ``B`` (rod side), rod ``flange`` (``flange.s = x_p``).
    Equations (paper eqs. 13, 14, 19-21)::

        v_p = der(x_p)                                         [m/s]
        V_A = V_0A + A_p*x_p,   V_B = V_0B + alpha*A_p*(stroke - x_p)      [m^3]
        C_hA*E'(p_A) = V_A,     C_hB*E'(p_B) = V_B             (eq. 20; E' eq. 21)
        Q_Li = C_Li*(p_B - p_A)                                (eq. 19, flow B -> A)
        C_hA*der(p_A) = Q_A - A_p*v_p + Q_Li                   (eq. 13)
        C_hB*der(p_B) = Q_B + alpha*A_p*v_p - Q_Li             (eq. 14)
        Q_A = A.q,  Q_B = B.q,  A.p = p_A,  B.p = p_B
        F = (p_A - alpha*p_B)*A_p     [N] hydraulic force on the rod, in +x
        flange.f = -F
        P_leakage = Q_Li*(p_B - p_A)                           [W]  (>= 0)
        P_compression = p_A*C_hA*der(p_A) + p_B*C_hB*der(p_B)  [W]

    Parameters: ``A_p`` [m^2] > 0 piston area, ``alpha`` [-] in (0, 1] area ratio (rod
    side / piston side), ``stroke`` [m] > 0, ``V_0A``, ``V_0B`` [m^3] > 0 dead volumes,
    ``E_max`` [Pa] > 0, ``C_Li`` [m^3/(s*Pa)] >= 0 leakage coefficient. Limits
    (reported): ``0 <= x_p <= stroke``; ``p_min <= p_A, p_B <= p_max`` where given
    (``None``: no limit).

    ``x_start`` [m] with ``fixed`` (default True: a steady state leaves the position
    free); ``p_start`` [Pa]: start value (first guess) of both chamber pressures. No
    Modelica Standard Library equivalent (cf. the cylinders of HyLib).
    """

    def __init__(
        self,
        name: str,
        A_p: ParameterLike,
        alpha: ParameterLike,
        stroke: ParameterLike,
        V_0A: ParameterLike,
        V_0B: ParameterLike,
        E_max: ParameterLike,
        C_Li: ParameterLike,
        *,
        p_min: ParameterLike | None = None,
        p_max: ParameterLike | None = None,
        x_start: float = 0.0,
        fixed: bool = True,
        p_start: float = 1e5,
    ):
        super().__init__(name, "differential cylinder, paper eqs. 13-14, 19-21")
        p = shared_parameter
        pos = POSITIVE
        self.A_p = p(self, "A_p", A_p, unit="m^2", description="piston area", domain=pos)
        # The annulus is at most the piston area (1: a double-rod cylinder), and zero
        # leaves the rod side without an area.
        self.alpha = p(self, "alpha", alpha, unit="1", description="area ratio", domain=FRACTION)
        self.stroke = p(self, "stroke", stroke, unit="m", description="stroke", domain=pos)
        self.V_0A = p(self, "V_0A", V_0A, unit="m^3", description="dead volume A", domain=pos)
        self.V_0B = p(self, "V_0B", V_0B, unit="m^3", description="dead volume B", domain=pos)
        self.E_max = p(self, "E_max", E_max, unit="Pa", description="oil bulk modulus", domain=pos)
        self.C_Li = p(
            self,
            "C_Li",
            C_Li,
            unit="m^3/(s*Pa)",
            description="leakage coefficient",
            domain=NON_NEGATIVE,
        )
        self.A = HydraulicPort("A")
        self.add(self.A)
        self.B = HydraulicPort("B")
        self.add(self.B)
        self.flange = Flange("flange")
        self.add(self.flange)
        v = self.variable
        self.x_p = v(
            "x_p", unit="m", nominal=0.1, start=x_start, fixed=fixed, min=0.0, max=self.stroke
        )
        self.v_p = v("v_p", unit="m/s", nominal=0.1)
        pres = {"unit": "Pa", "nominal": 1e7, "start": p_start, "min": p_min, "max": p_max}
        self.p_A = v("p_A", **pres, description="pressure in chamber A")
        self.p_B = v("p_B", **pres, description="pressure in chamber B")
        self.Q_A = v("Q_A", unit="m^3/s", nominal=1e-4, description="flow into A")
        self.Q_B = v("Q_B", unit="m^3/s", nominal=1e-4, description="flow into B")
        self.Q_Li = v("Q_Li", unit="m^3/s", nominal=1e-6, description="leakage B -> A")
        self.C_hA = v("C_hA", unit="m^3/Pa", start=1e-13, nominal=1e-13)
        self.C_hB = v("C_hB", unit="m^3/Pa", start=1e-13, nominal=1e-13)
        self.F = v("F", unit="N", nominal=1e4, description="hydraulic force on the rod")
        self.P_leakage = v("P_leakage", unit="W", nominal=1.0, description="leakage loss")
        self.P_compression = v("P_compression", unit="W", nominal=1e3)
        x_p, v_p, p_A, p_B = self.x_p, self.v_p, self.p_A, self.p_B
        A_p, alpha = self.A_p, self.alpha
        V_A = self.V_0A + A_p * x_p
        V_B = self.V_0B + alpha * A_p * (self.stroke - x_p)
        self.equations(
            der(x_p) == v_p,
            self.A.p == p_A,
            self.B.p == p_B,
            self.Q_A == self.A.q,
            self.Q_B == self.B.q,
            self.flange.s == x_p,
            (self.C_hA * bulk_modulus(p_A, self.E_max) == V_A).named("eq. 20/21: C_h,A"),
            (self.C_hB * bulk_modulus(p_B, self.E_max) == V_B).named("eq. 20/21: C_h,B"),
            (self.Q_Li == self.C_Li * (p_B - p_A)).named("eq. 19: internal leakage"),
            (self.C_hA * der(p_A) == self.Q_A - A_p * v_p + self.Q_Li).named(
                "eq. 13: pressure build-up in A"
            ),
            (self.C_hB * der(p_B) == self.Q_B + alpha * A_p * v_p - self.Q_Li).named(
                "eq. 14: pressure build-up in B"
            ),
            (self.F == (p_A - alpha * p_B) * A_p).named("hydraulic force"),
            self.flange.f == -self.F,
            (self.P_leakage == self.Q_Li * (p_B - p_A)).named("leakage power"),
            (self.P_compression == p_A * self.C_hA * der(p_A) + p_B * self.C_hB * der(p_B)).named(
                "compression power"
            ),
        )


class FixedVolume(Component):
    """A closed volume of compressible oil with one port (cf. Modelica.Fluid
    ``Vessels.ClosedVolume``).

    Equations: ``port.p = p``; ``C_h*E'(p) = V`` (paper eqs. 20, 21);
    ``C_h*der(p) = port.q``. ``V`` [m^3] > 0, ``E_max`` [Pa] > 0; ``p_start`` [Pa] with
    ``fixed`` makes the start pressure an initial condition.
    """

    def __init__(
        self,
        name: str,
        V: ParameterLike,
        E_max: ParameterLike,
        *,
        p_start: float = 1e5,
        fixed: bool = False,
    ):
        super().__init__(name, "fixed volume")
        p = shared_parameter
        self.V = p(self, "V", V, unit="m^3", description="volume", domain=POSITIVE)
        self.E_max = p(self, "E_max", E_max, unit="Pa", description="bulk modulus", domain=POSITIVE)
        self.port = HydraulicPort("port")
        self.add(self.port)
        self.p = self.variable("p", unit="Pa", nominal=1e7, start=p_start, fixed=fixed)
        self.C_h = self.variable("C_h", unit="m^3/Pa", start=1e-13, nominal=1e-13)
        self.equations(
            self.port.p == self.p,
            (self.C_h * bulk_modulus(self.p, self.E_max) == self.V).named("eq. 20/21: C_h"),
            (self.C_h * der(self.p) == self.port.q).named("pressure build-up"),
        )
