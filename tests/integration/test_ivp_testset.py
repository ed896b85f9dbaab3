"""Four problems of the IVP Test Set, against its reference solutions.

Test Set for IVP Solvers, F. Mazzia, C. Magherini (University of Bari), release 2.4, 2008
(https://archimede.uniba.it/~testset/). Each problem is transcribed here from the Test Set's
Fortran problem file (its ``init``/``feval``/``solut`` subroutines, revision 1.2 of
2006-10-02 of each ``*.F``); the Andrews and car axis parameters and consistent initial values
are those of the same files as distributed in the R package deTestSet (``R/ex_andrews.R``,
``R/ex_caraxis.R``, ``src/Ex_andrews.f``, ``src/Ex_car.f``):

- HIRES (problem file ``hires.f``): 8 ODEs, t in [0, 321.8122];
- chemical Akzo Nobel (``chemakzo.f``): index-1 DAE, 5 ODEs + 1 algebraic, t in [0, 180];
- Andrews' squeezing mechanism (``andrews.f``): index-3 DAE, 27 unknowns (7 angles, 7
  velocities, 7 accelerations, 6 Lagrange multipliers), stated with its position
  constraints g(q) = 0, t in [0, 0.03];
- car axis (``caraxis.f``): index-3 DAE, 10 unknowns (4 positions, 4 velocities, 2
  multipliers), t in [0, 3].

backsim reduces the index itself (Pantelides, dummy derivatives). Every variable has
``nominal=1.0`` so that backsim's atol is the Test Set's absolute tolerance.

The accuracy measure is the Test Set's ``mescd`` as its drivers compute it (``report.f``,
subroutine ``getscd``, revision report.F 1.20 of 2006-10-31): the mixed error over *all*
components,

    mescd = -log10( max_i |y_i - ref_i| / (atol/rtol + |ref_i|) )

with the atol and rtol of the run (here atol/rtol = 1). The components that ``getscd``
skips for some problems (Andrews: all but the 7 angles) are skipped only for its ``scd``
(relative error), not for ``mescd``; the car axis, HIRES and Akzo Nobel skip none.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import backsim as bs

der = bs.der
TOLERANCES = (1e-7, 1e-10)
GRIDS = (11, 101, 2001)

# ---------------------------------------------------------------------------------------
# The problems
# ---------------------------------------------------------------------------------------


def _var(comp: bs.Component, name: str, start: float, fixed: bool = False):
    """A variable whose atol is absolute (nominal 1), as in the Test Set's runs."""
    return comp.variable(name, start=start, fixed=fixed, nominal=1.0)


HIRES_Y0 = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0057)  # hires.f, init


class Hires(bs.Component):
    """High Irradiance RESponse (Schaefer 1975): 8 linear-plus-bilinear reaction ODEs."""

    def __init__(self):
        super().__init__("hires")
        y1, y2, y3, y4, y5, y6, y7, y8 = (
            _var(self, f"y{i + 1}", v, fixed=True) for i, v in enumerate(HIRES_Y0)
        )
        flux = 280.0 * y6 * y8 - 1.81 * y7  # y6 + y8 -> y7, and y7 decaying
        self.equations(
            der(y1) == -1.71 * y1 + 0.43 * y2 + 8.32 * y3 + 0.0007,
            der(y2) == 1.71 * y1 - 8.75 * y2,
            der(y3) == -10.03 * y3 + 0.43 * y4 + 0.035 * y5,
            der(y4) == 8.32 * y2 + 1.71 * y3 - 1.12 * y4,
            der(y5) == -1.745 * y5 + 0.43 * (y6 + y7),
            der(y6) == -280.0 * y6 * y8 + 0.69 * y4 + 1.71 * y5 - 0.43 * y6 + 0.69 * y7,
            der(y7) == flux,
            der(y8) == -flux,
        )


# chemakzo.f: rate constants, equilibrium constant Ks, CO2 pressure and Henry constant
AKZO = dict(k1=18.7, k2=0.58, k3=0.09, k4=0.42, K=34.4, klA=3.3, Ks=115.83, pCO2=0.9, H=737.0)
AKZO_Y0 = (0.444, 0.00123, 0.0, 0.007, 0.0)  # chemakzo.f, init; y6 from the algebraic eq.


class ChemAkzo(bs.Component):
    """Chemical Akzo Nobel problem: 5 ODEs and the equilibrium y6 = Ks y1 y4 (index 1)."""

    def __init__(self):
        super().__init__("chemakzo")
        c = AKZO
        y1, y2, y3, y4, y5 = (_var(self, f"y{i + 1}", v, fixed=True) for i, v in enumerate(AKZO_Y0))
        y6 = _var(self, "y6", c["Ks"] * AKZO_Y0[0] * AKZO_Y0[3])
        r1 = c["k1"] * y1**4 * bs.sqrt(y2)
        r2 = c["k2"] * y3 * y4
        r3 = c["k2"] / c["K"] * y1 * y5
        r4 = c["k3"] * y1 * y4**2
        r5 = c["k4"] * y6**2 * bs.sqrt(y2)
        f_in = c["klA"] * (c["pCO2"] / c["H"] - y2)  # CO2 taken up from the gas
        self.equations(
            der(y1) == -2 * r1 + r2 - r3 - r4,
            der(y2) == -0.5 * r1 - r4 - 0.5 * r5 + f_in,
            der(y3) == r1 - r2 + r3,
            der(y4) == -r2 + r3 - 2 * r4,
            der(y5) == r2 - r3 + r5,
            (0 == c["Ks"] * y1 * y4 - y6).named("equilibrium"),
        )


# caraxis.f (and deTestSet R/ex_caraxis.R): parameters and consistent initial values
CAR = dict(eps=1e-2, M=10.0, L=1.0, L0=0.5, r=0.1, w=10.0, g=1.0)
CAR_Y0 = (0.0, 0.5, 1.0, 0.5, -0.5, 0.0, -0.5, 0.0, 0.0, 0.0)  # xl yl xr yr ul vl ur vr l1 l2
CAR_NAMES = ("xl", "yl", "xr", "yr", "ul", "vl", "ur", "vr", "lam1", "lam2")


class CarAxis(bs.Component):
    """Car axis on a bumpy road (Schneider 1994): two springs, a rigid axle of length L,
    the right wheel lifted by yb = r sin(w t); index 3. The heights and vertical
    velocities of the axle's ends are the initial conditions; the rest is consistent."""

    def __init__(self):
        super().__init__("caraxis")
        c = CAR
        fixed = {"yl", "yr", "vl", "vr"}
        xl, yl, xr, yr, ul, vl, ur, vr, lam1, lam2 = (
            _var(self, n, v, fixed=n in fixed) for n, v in zip(CAR_NAMES, CAR_Y0)
        )
        k = c["M"] * c["eps"] ** 2 / 2  # mass of each end
        yb = c["r"] * bs.sin(c["w"] * bs.time)
        xb = bs.sqrt(c["L"] ** 2 - yb**2)
        ll = bs.sqrt(xl**2 + yl**2)  # left spring's length
        lr = bs.sqrt((xr - xb) ** 2 + (yr - yb) ** 2)  # right spring's length
        L0 = c["L0"]
        self.equations(
            der(xl) == ul,
            der(yl) == vl,
            der(xr) == ur,
            der(yr) == vr,
            k * der(ul) == (L0 - ll) * xl / ll + lam1 * xb + 2 * lam2 * (xl - xr),
            k * der(vl) == (L0 - ll) * yl / ll + lam1 * yb + 2 * lam2 * (yl - yr) - k * c["g"],
            k * der(ur) == (L0 - lr) * (xr - xb) / lr - 2 * lam2 * (xl - xr),
            k * der(vr) == (L0 - lr) * (yr - yb) / lr - 2 * lam2 * (yl - yr) - k * c["g"],
            (xb * xl + yb * yl == 0).named("left spring normal to the wheel's arm"),
            ((xl - xr) ** 2 + (yl - yr) ** 2 == c["L"] ** 2).named("axle length"),
        )


# andrews.f (and deTestSet R/ex_andrews.R): the 42 parameters (SI units)
ANDREWS = dict(
    m1=0.04325, m2=0.00365, m3=0.02373, m4=0.00706, m5=0.07050, m6=0.00706, m7=0.05498,
    xa=-0.06934, ya=-0.00227, xb=-0.03635, yb=0.03273, xc=0.014, yc=0.072, c0=4530.0,
    i1=2.194e-6, i2=4.410e-7, i3=5.255e-6, i4=5.667e-7, i5=1.169e-5, i6=5.667e-7, i7=1.912e-5,
    d=28e-3, da=115e-4, e=2e-2, ea=1421e-5, rr=7e-3, ra=92e-5, l0=7785e-5,
    ss=35e-3, sa=1874e-5, sb=1043e-5, sc=18e-3, sd=2e-2, ta=2308e-5, tb=916e-5,
    u=4e-2, ua=1228e-5, ub=449e-5, zf=2e-2, zt=4e-2, fa=1421e-5, mom=33e-3,
)  # fmt: skip
# Consistent initial values (Test Set, andrews.f init): angles, accelerations, multipliers;
# the velocities are zero.
ANDREWS_Q0 = (
    -0.0617138900142764496358948458001, 0.0, 0.455279819163070380255912382449,
    0.222668390165885884674473185609, 0.487364979543842550225598953530,
    -0.222668390165885884674473185609, 1.23054744454982119249735015568,
)  # fmt: skip
ANDREWS_A0 = (14222.4439199541138705911625887, -10666.8329399655854029433719415, 0, 0, 0, 0, 0)
ANDREWS_LAM0 = (98.5668703962410896057654982170, -6.12268834425566265503114393122, 0, 0, 0, 0)
ANDREWS_NAMES = tuple(
    [f"q{i}" for i in range(1, 8)]
    + [f"v{i}" for i in range(1, 8)]
    + [f"a{i}" for i in range(1, 8)]
    + [f"lam{k}" for k in range(1, 7)]
)


class Andrews(bs.Component):
    """Andrews' squeezing mechanism (Schiehlen; Hairer & Wanner II, VII.7): 7 rigid bodies,
    angles q = (beta, Theta, gamma, Phi, delta, Omega, epsilon), M(q) q'' = f(q, q') -
    G(q)^T lambda with G = dg/dq, and the six loop closures g(q) = 0 (index 3). The drive
    angle beta and its velocity are the initial conditions."""

    def __init__(self):
        super().__init__("andrews")
        p = ANDREWS
        q = [_var(self, f"q{i + 1}", ANDREWS_Q0[i], fixed=i == 0) for i in range(7)]
        v = [_var(self, f"v{i + 1}", 0.0, fixed=i == 0) for i in range(7)]
        a = [_var(self, f"a{i + 1}", ANDREWS_A0[i]) for i in range(7)]
        lam = [_var(self, f"lam{k + 1}", ANDREWS_LAM0[k]) for k in range(6)]
        be, th, ga, ph, de, om, ep = q
        bep, thp, _, php, dep, omp, epp = v
        sin, cos = bs.sin, bs.cos
        ee = p["e"] - p["ea"]  # lever arms that recur
        zz = p["zf"] - p["fa"]

        # mass matrix, lower triangle (i, j): M(q) is symmetric and block diagonal
        mass = {
            (0, 0): p["m1"] * p["ra"] ** 2
            + p["m2"] * (p["rr"] ** 2 - 2 * p["da"] * p["rr"] * cos(th) + p["da"] ** 2)
            + p["i1"] + p["i2"],
            (1, 0): p["m2"] * (p["da"] ** 2 - p["da"] * p["rr"] * cos(th)) + p["i2"],
            (1, 1): p["m2"] * p["da"] ** 2 + p["i2"],
            (2, 2): p["m3"] * (p["sa"] ** 2 + p["sb"] ** 2) + p["i3"],
            (3, 3): p["m4"] * ee**2 + p["i4"],
            (4, 3): p["m4"] * (ee**2 + p["zt"] * ee * sin(ph)) + p["i4"],
            (4, 4): p["m4"] * (p["zt"] ** 2 + 2 * p["zt"] * ee * sin(ph) + ee**2)
            + p["m5"] * (p["ta"] ** 2 + p["tb"] ** 2) + p["i4"] + p["i5"],
            (5, 5): p["m6"] * zz**2 + p["i6"],
            (6, 5): p["m6"] * (zz**2 - p["u"] * zz * sin(om)) + p["i6"],
            (6, 6): p["m6"] * (zz**2 - 2 * p["u"] * zz * sin(om) + p["u"] ** 2)
            + p["m7"] * (p["ua"] ** 2 + p["ub"] ** 2) + p["i6"] + p["i7"],
        }  # fmt: skip
        for (i, j), m in list(mass.items()):
            mass[(j, i)] = m

        # the spring between D (on body 3) and C, its force on gamma
        xd = p["sd"] * cos(ga) + p["sc"] * sin(ga) + p["xb"]
        yd = p["sd"] * sin(ga) - p["sc"] * cos(ga) + p["yb"]
        length = bs.sqrt((xd - p["xc"]) ** 2 + (yd - p["yc"]) ** 2)
        tension = -p["c0"] * (length - p["l0"]) / length
        fx, fy = tension * (xd - p["xc"]), tension * (yd - p["yc"])
        force = [
            p["mom"] - p["m2"] * p["da"] * p["rr"] * thp * (thp + 2 * bep) * sin(th),
            p["m2"] * p["da"] * p["rr"] * bep**2 * sin(th),
            fx * (p["sc"] * cos(ga) - p["sd"] * sin(ga))
            + fy * (p["sd"] * cos(ga) + p["sc"] * sin(ga)),
            p["m4"] * p["zt"] * ee * dep**2 * cos(ph),
            -p["m4"] * p["zt"] * ee * php * (php + 2 * dep) * cos(ph),
            -p["m6"] * p["u"] * zz * epp**2 * cos(om),
            p["m6"] * p["u"] * zz * omp * (omp + 2 * epp) * cos(om),
        ]

        # loop closures g(q) = 0: the point F of bodies 1-2 reached through the other bodies
        fx_, fy_ = (
            p["rr"] * cos(be) - p["d"] * cos(be + th),
            p["rr"] * sin(be) - p["d"] * sin(be + th),
        )
        closures = [
            fx_ - p["ss"] * sin(ga) - p["xb"],
            fy_ + p["ss"] * cos(ga) - p["yb"],
            fx_ - p["e"] * sin(ph + de) - p["zt"] * cos(de) - p["xa"],
            fy_ + p["e"] * cos(ph + de) - p["zt"] * sin(de) - p["ya"],
            fx_ - p["zf"] * cos(om + ep) - p["u"] * sin(ep) - p["xa"],
            fy_ - p["zf"] * sin(om + ep) + p["u"] * cos(ep) - p["ya"],
        ]
        # their Jacobian G = dg/dq (nonzero entries), the directions of the joint forces
        dfx = {0: -p["rr"] * sin(be) + p["d"] * sin(be + th), 1: p["d"] * sin(be + th)}
        dfy = {0: p["rr"] * cos(be) - p["d"] * cos(be + th), 1: -p["d"] * cos(be + th)}
        jac = [
            {**dfx, 2: -p["ss"] * cos(ga)},
            {**dfy, 2: -p["ss"] * sin(ga)},
            {**dfx, 3: -p["e"] * cos(ph + de), 4: -p["e"] * cos(ph + de) + p["zt"] * sin(de)},
            {**dfy, 3: -p["e"] * sin(ph + de), 4: -p["e"] * sin(ph + de) - p["zt"] * cos(de)},
            {**dfx, 5: p["zf"] * sin(om + ep), 6: p["zf"] * sin(om + ep) - p["u"] * cos(ep)},
            {**dfy, 5: -p["zf"] * cos(om + ep), 6: -p["zf"] * cos(om + ep) - p["u"] * sin(ep)},
        ]

        eqs = []
        for i in range(7):
            eqs += [der(q[i]) == v[i], der(v[i]) == a[i]]
        for i in range(7):
            inertia = sum(mass[(i, j)] * a[j] for j in range(7) if (i, j) in mass)
            joints = sum(jac[k][i] * lam[k] for k in range(6) if i in jac[k])
            eqs.append((inertia == force[i] - joints).named(f"motion of body {i + 1}"))
        for k, g in enumerate(closures):
            eqs.append((g == 0).named(f"loop closure {k + 1}"))
        self.equations(*eqs)


# ---------------------------------------------------------------------------------------
# Reference solutions at the end time: the Test Set's ``solut`` subroutines
# ---------------------------------------------------------------------------------------

#: hires.f, solut (RADAU5 in Cray double precision, rtol = atol = h0 = 1.1e-18)
HIRES_REF = (
    0.7371312573325668e-3, 0.1442485726316185e-3, 0.5888729740967575e-4, 0.1175651343283149e-2,
    0.2386356198831331e-2, 0.6238968252742796e-2, 0.2849998395185769e-2, 0.2850001604814231e-2,
)  # fmt: skip
#: chemakzo.f, solut (PSIDE on a Cray C90, rtol = atol = 1e-19)
AKZO_REF = (
    0.1150794920661702, 0.1203831471567715e-2, 0.1611562887407974,
    0.3656156421249283e-3, 0.1708010885264404e-1, 0.4873531310307455e-2,
)  # fmt: skip
#: andrews.f, solut (PSIDE on a Cray C90, rtol = atol = 1e-14)
ANDREWS_REF = (
    0.1581077119629904e2, -0.1575637105984298e2, 0.4082224013073101e-1, -0.5347301163226948,
    0.5244099658805304, 0.5347301163226948, 0.1048080741042263e1,
    0.1139920302151208e4, -0.1424379294994111e4, 0.1103291221937134e2, 0.1929337464421385e2,
    0.5735699284790808, -0.1929337464421385e2, 0.3231791658026955,
    -0.2463176316945196e5, 0.5185037701610329e5, 0.3241025686413781e6, 0.5667493645176213e6,
    0.1674362929479361e5, -0.5667493645176222e6, 0.9826520791458422e4,
    0.1991753333731910e3, -0.2975531228015052e2, 0.2306654119098399e2, 0.3145271365475927e2,
    0.2264249232082739e2, 0.1161740700019673e2,
)  # fmt: skip
#: caraxis.f, solut (GAMD in quadruple precision)
CAR_REF = (
    0.4934557842755629e-1, 0.4969894602303324, 0.1041742524885400e1, 0.3739110272652214,
    -0.7705836840321485e-1, 0.7446866596327776e-2, 0.1755681574942899e-1, 0.7703410437794031,
    -0.4736886750784630e-2, -0.1104680411345730e-2,
)  # fmt: skip


@dataclass(frozen=True)
class Problem:
    component: type[bs.Component]
    t_end: float
    names: tuple[str, ...]  # the Test Set's components y(1..n), in order
    reference: tuple[float, ...]  # at t_end
    start: tuple[float, ...]  # the Test Set's consistent initial values


PROBLEMS = {
    "hires": Problem(Hires, 321.8122, tuple(f"y{i}" for i in range(1, 9)), HIRES_REF, HIRES_Y0),
    "chemakzo": Problem(
        ChemAkzo,
        180.0,
        tuple(f"y{i}" for i in range(1, 7)),
        AKZO_REF,
        (*AKZO_Y0, AKZO["Ks"] * AKZO_Y0[0] * AKZO_Y0[3]),
    ),
    "andrews": Problem(
        Andrews,
        0.03,
        ANDREWS_NAMES,
        ANDREWS_REF,
        (*ANDREWS_Q0, *[0.0] * 7, *ANDREWS_A0, *ANDREWS_LAM0),
    ),
    "caraxis": Problem(CarAxis, 3.0, CAR_NAMES, CAR_REF, CAR_Y0),
}


def mescd(y, ref, atol_over_rtol: float = 1.0) -> float:
    """The Test Set's mixed-error significant correct digits (report.f, getscd)."""
    y, ref = np.asarray(y, dtype=float), np.asarray(ref, dtype=float)
    err = float(np.max(np.abs(y - ref) / (atol_over_rtol + np.abs(ref))))
    return -math.log10(max(err, 1e-16))  # getscd puts an exact answer at the rounding unit


@dataclass(frozen=True)
class Run:
    t_last: float
    start: np.ndarray
    end: np.ndarray


@functools.cache
def run(name: str, tol: float, n_points: int) -> Run:
    p = PROBLEMS[name]
    sim = bs.build(
        bs.Model(p.component()), p.t_end, init="start", n_points=n_points, rtol=tol, atol=tol
    )
    res = sim.run()
    assert res.complete, res.message
    return Run(
        float(res.time[-1]),
        np.array([res[n][0] for n in p.names]),
        np.array([res[n][-1] for n in p.names]),
    )


# ---------------------------------------------------------------------------------------
# 1. The output grid does not change the answer
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", PROBLEMS)
def test_end_values_do_not_depend_on_the_output_grid(name):
    """At rtol = atol = 1e-7 every component at t_end agrees within 10 rtol (|ref| + 1)
    whether 11, 101 or 2001 points are written: far below the runs' global error (which
    the accuracy tests measure), so a grid that changed the integration would show."""
    p, tol = PROBLEMS[name], 1e-7
    ends = {n: run(name, tol, n) for n in GRIDS}
    bound = 10 * tol * (np.abs(p.reference) + 1)
    for n, r in ends.items():
        assert r.t_last == p.t_end, f"{n} points: the last output is at {r.t_last}"
    for n1, n2 in ((11, 101), (101, 2001), (11, 2001)):
        diff = np.abs(ends[n1].end - ends[n2].end)
        bad = [
            f"{p.names[i]}: {diff[i]:.3g} > {bound[i]:.3g}" for i in np.flatnonzero(diff > bound)
        ]
        assert not bad, f"{n1} vs {n2} output points: " + "; ".join(bad)


def test_the_consistent_start_is_the_test_sets():
    """The transcription at t = 0: from the initial conditions alone (one angle and its
    velocity for Andrews, the two heights and vertical velocities for the car axis),
    backsim's initialization finds the Test Set's consistent values of every other
    component, the accelerations and multipliers included."""
    for name, p in PROBLEMS.items():
        got = run(name, 1e-7, 101).start
        np.testing.assert_allclose(got, p.start, rtol=1e-9, atol=1e-9, err_msg=name)


# ---------------------------------------------------------------------------------------
# 2. Accuracy: backsim's mescd against the weakest code of the Test Set report
# ---------------------------------------------------------------------------------------

#: mescd of the weakest code in the Test Set report (report/<problem>.pdf, section
#: "Numerical solution of the problem", table of run characteristics) at rtol = atol =
#: 1e-7 and 1e-10. NOT YET FILLED IN: the report's tables could not be read where this
#: file was written (its problem files and driver source could). Put each number here
#: with the code's name and the page; while a value is None the test uses the stand-in
#: below, and without one it is skipped.
REPORTED_WEAKEST_MESCD: dict[tuple[str, float], float | None] = {
    (name, tol): None for name in PROBLEMS for tol in TOLERANCES
}

#: Stand-ins until the report's numbers are in, each a Test Set-family code at the same
#: tolerances scored the same way (all components, atol/rtol = 1):
#: - "scipy": computed here, the weakest of SciPy's stiff codes (Radau: Hairer and Wanner's
#:   RADAU5 method; BDF: a variable-order BDF like DASSL and VODE; LSODA) on the same
#:   problem as an ODE (Akzo Nobel's y6 = Ks y1 y4 substituted, which is exact for this
#:   index-1 equation);
#: - a number: Andrews at 1e-7 solved by MEBDFI (J. Cash's code, one of those the Test
#:   Set's drivers run) through deTestSet, whose vignette prints mescd 1.406 for
#:   andrews() at its default rtol = atol = 1e-7 (K. Soetaert, J. Cash, F. Mazzia,
#:   "Package deTestSet", inst/doc/deTestSet.pdf, page 1);
#: - None: no stand-in (the index-3 problems are beyond SciPy's codes).
STAND_IN_MESCD: dict[tuple[str, float], str | float | None] = {
    ("hires", 1e-7): "scipy",
    ("hires", 1e-10): "scipy",
    ("chemakzo", 1e-7): "scipy",
    ("chemakzo", 1e-10): "scipy",
    ("andrews", 1e-7): 1.406,
    ("andrews", 1e-10): None,
    ("caraxis", 1e-7): None,
    ("caraxis", 1e-10): None,
}


def _hires_rhs(t, y):
    flux = 280.0 * y[5] * y[7] - 1.81 * y[6]
    return [
        -1.71 * y[0] + 0.43 * y[1] + 8.32 * y[2] + 0.0007,
        1.71 * y[0] - 8.75 * y[1],
        -10.03 * y[2] + 0.43 * y[3] + 0.035 * y[4],
        8.32 * y[1] + 1.71 * y[2] - 1.12 * y[3],
        -1.745 * y[4] + 0.43 * (y[5] + y[6]),
        -280.0 * y[5] * y[7] + 0.69 * y[3] + 1.71 * y[4] - 0.43 * y[5] + 0.69 * y[6],
        flux,
        -flux,
    ]


def _akzo_y6(y):
    return AKZO["Ks"] * y[0] * y[3]


def _akzo_rhs(t, y):
    c = AKZO
    y1, y2, y3, y4, y5 = y
    root = math.sqrt(max(y2, 0.0))
    r1 = c["k1"] * y1**4 * root
    r2 = c["k2"] * y3 * y4
    r3 = c["k2"] / c["K"] * y1 * y5
    r4 = c["k3"] * y1 * y4**2
    r5 = c["k4"] * _akzo_y6(y) ** 2 * root
    f_in = c["klA"] * (c["pCO2"] / c["H"] - y2)
    return [-2 * r1 + r2 - r3 - r4, -0.5 * r1 - r4 - 0.5 * r5 + f_in, r1 - r2 + r3,
            -r2 + r3 - 2 * r4, r2 - r3 + r5]  # fmt: skip


@functools.cache
def scipy_weakest_mescd(name: str, tol: float) -> tuple[float, str]:
    rhs, y0, full = {
        "hires": (_hires_rhs, HIRES_Y0, lambda y: list(y)),
        "chemakzo": (_akzo_rhs, AKZO_Y0, lambda y: [*y, _akzo_y6(y)]),
    }[name]
    p = PROBLEMS[name]
    scores = {}
    for method in ("Radau", "BDF", "LSODA"):
        sol = solve_ivp(rhs, (0.0, p.t_end), y0, method=method, rtol=tol, atol=tol)
        assert sol.success, f"SciPy {method}: {sol.message}"
        scores[method] = mescd(full(sol.y[:, -1]), p.reference)
    weakest = min(scores, key=scores.get)
    detail = ", ".join(f"{k} {v:.2f}" for k, v in scores.items())
    return scores[weakest], f"SciPy {weakest}; all: {detail}"


@pytest.mark.parametrize("tol", TOLERANCES)
@pytest.mark.parametrize("name", PROBLEMS)
def test_mescd_reaches_the_weakest_code(name, tol):
    got = mescd(run(name, tol, 101).end, PROBLEMS[name].reference)
    reported = REPORTED_WEAKEST_MESCD[(name, tol)]
    if reported is not None:
        floor, source = reported, "the Test Set report's weakest code"
    else:
        stand_in = STAND_IN_MESCD[(name, tol)]
        if stand_in is None:
            pytest.skip(
                f"backsim's mescd is {got:.2f}; the report's weakest mescd for {name} at "
                f"rtol = atol = {tol:g} is not in REPORTED_WEAKEST_MESCD and has no stand-in"
            )
        if stand_in == "scipy":
            floor, source = scipy_weakest_mescd(name, tol)
        else:
            floor, source = float(stand_in), "MEBDFI through deTestSet (vignette)"
    assert got >= floor, f"{name}, rtol = atol = {tol:g}: mescd {got:.2f} < {floor:.2f} ({source})"


def test_tighter_tolerance_gains_digits():
    """Three decades less tolerance buy at least one more correct digit on every problem:
    the error follows the tolerance, rather than stalling at some other limit."""
    gains = {
        name: mescd(run(name, 1e-10, 101).end, p.reference)
        - mescd(run(name, 1e-7, 101).end, p.reference)
        for name, p in PROBLEMS.items()
    }
    # Andrews' mechanism (index 3) scores its accelerations and multipliers too, whose
    # error follows the tolerance more slowly: half a digit is asked there.
    need = {name: 0.5 if name == "andrews" else 1.0 for name in gains}
    assert all(g >= need[name] for name, g in gains.items()), gains
