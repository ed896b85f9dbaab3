"""Index-3 forward problem: the elastic slider crank (crank phi1 driven at omega).

Independent truth, reduced by hand (no backsim): phi1 = omega t is known, the elastic length
s of the rod is the one degree of freedom. With r = L2 + s, a = L1 sin(omega t) the closed
loop gives sin phi2 = -a / r, x3 = L1 cos(omega t) + c with c = sqrt(r^2 - a^2). Virtual
displacements in s are dq/ds = (0, -tan(phi2)/r, 1/cos(phi2), 1), and projecting the
equations of motion on them eliminates the multipliers (minimal coordinates):

    -J2 tan(phi2)/r phi2'' + m3/cos(phi2) x3'' + ms s'' + k s = 0,

with phi2'' and x3'' linear in s'' (chain rule on u = sin phi2 and on c). SciPy's DOP853 at
rtol 1e-11 integrates it; the multipliers then follow from the index-1 linear system
[M G^T; G 0] [q''; lam] = [f; -(dG/dt) q']. A second reduction (that acceleration-level form
integrated for all four coordinates) checks the first, with its constraint drift and the
energy balance E(t) - E(0) = -omega * integral(lam3).

Consistent start: "at rest" cannot hold for all coordinates: phi1' = omega is forced by the
drive, and differentiating the loop at phi1 = phi2 = s = 0 gives L1 omega + L2 phi2' = 0 and
x3' = s'. Chosen free: s = 0, s' = 0, hence phi2' = -L1 omega / L2 = -75 rad/s and x3' = 0.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.integrate import solve_ivp

import backsim as bs
from conftest import assert_output_step_does_not_matter

L1, L2, OMEGA = 0.15, 0.30, 150.0
J1, J2, M3, MS, K = 0.002727, 0.0045339259, 0.075552, 0.1, 1e5
T_END = 0.1  # about 2.4 crank revolutions; the rod vibrates at about 750 rad/s
LAM2_0 = (L1 * OMEGA**2 + L2 * (L1 * OMEGA / L2) ** 2) / (1 / M3 + 1 / MS)  # by hand at t = 0


class SliderCrank(bs.Component):
    def __init__(self, name: str = "crank"):
        super().__init__(name)
        phi1 = self.variable("phi1", start=0.0, unit="rad")
        phi2 = self.variable("phi2", start=0.0, unit="rad")
        x3 = self.variable("x3", start=L1 + L2, unit="m")
        s = self.variable("s", start=0.0, fixed=True, unit="m")
        v_s = self.variable("v_s", start=0.0, fixed=True, unit="m/s")
        lam1, lam3 = self.variable("lam1", start=0.0), self.variable("lam3", start=0.0)
        lam2 = self.variable("lam2", start=LAM2_0)
        l1, l2 = self.parameter("L1", L1, unit="m"), self.parameter("L2", L2, unit="m")
        w = self.parameter("omega", OMEGA, unit="rad/s")
        j1, j2 = self.parameter("J1", J1), self.parameter("J2", J2)
        m3, ms, k = self.parameter("m3", M3), self.parameter("ms", MS), self.parameter("k", K)
        d, sin, cos = bs.der, bs.sin, bs.cos
        self.equations(
            j1 * d(phi1, 2) + lam1 * l1 * cos(phi1) + lam2 * l1 * sin(phi1) + lam3 == 0,
            j2 * d(phi2, 2) + lam1 * (l2 + s) * cos(phi2) + lam2 * (l2 + s) * sin(phi2) == 0,
            m3 * d(x3, 2) + lam2 == 0,
            ms * d(s, 2) + lam1 * sin(phi2) - lam2 * cos(phi2) == -k * s,
            d(s) == v_s,
            (0 == l1 * sin(phi1) + (l2 + s) * sin(phi2)).named("loop y"),
            (0 == x3 - l1 * cos(phi1) - (l2 + s) * cos(phi2)).named("loop x"),
            (0 == phi1 - w * bs.time).named("drive"),
        )


def _kinematics(t: float, s: float, v: float) -> tuple[np.ndarray, np.ndarray, float, float]:
    """q, q' on the closed loop, and phi2'', x3'' as (part free of s'', factor of s'')."""
    r, wt = L2 + s, OMEGA * t
    a, da, dda = L1 * np.sin(wt), L1 * OMEGA * np.cos(wt), -(OMEGA**2) * L1 * np.sin(wt)
    c = np.sqrt(r * r - a * a)
    u, cos2 = -a / r, c / r  # sin phi2, cos phi2
    du = -da / r + a * v / r**2
    dc = (r * v - a * da) / c
    dphi2 = du / cos2
    ddu0 = -dda / r + 2 * da * v / r**2 - 2 * a * v * v / r**3  # u'' = ddu0 + a/r^2 s''
    ddc0 = (v * v - da * da - a * dda - dc * dc) / c  # c'' = ddc0 + r/c s''
    q = np.array([wt, np.arcsin(u), L1 * np.cos(wt) + c, s])
    qd = np.array([OMEGA, dphi2, -L1 * OMEGA * np.sin(wt) + dc, v])
    proj = -J2 * (u / cos2) / r / cos2 * (ddu0 + u * dphi2**2) + M3 / cos2 * (
        -L1 * OMEGA**2 * np.cos(wt) + ddc0
    )
    mass = -J2 * (u / cos2) / r / cos2 * (a / r**2) + M3 / cos2 * (r / c) + MS
    return q, qd, proj, mass


def _minimal_rhs(t: float, y: np.ndarray) -> list[float]:
    _, _, proj, mass = _kinematics(t, y[0], y[1])
    return [y[1], -(proj + K * y[0]) / mass]


def _kkt(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q'' and lam from [M G^T; G 0] [q''; lam] = [f; -(dG/dt) q'] (the issue's equations)."""
    p1, p2, _, s = q
    w1, w2, _, ws = qd
    r = L2 + s
    g = np.array(
        [
            [L1 * np.cos(p1), r * np.cos(p2), 0.0, np.sin(p2)],
            [L1 * np.sin(p1), r * np.sin(p2), 1.0, -np.cos(p2)],
            [1.0, 0.0, 0.0, 0.0],
        ]
    )
    gamma = [
        -L1 * np.sin(p1) * w1**2 - r * np.sin(p2) * w2**2 + 2 * np.cos(p2) * ws * w2,
        L1 * np.cos(p1) * w1**2 + r * np.cos(p2) * w2**2 + 2 * np.sin(p2) * ws * w2,
        0.0,
    ]
    a = np.block([[np.diag([J1, J2, M3, MS]), g.T], [g, np.zeros((3, 3))]])
    sol = np.linalg.solve(a, np.concatenate([[0, 0, 0, -K * s], np.negative(gamma)]))
    return sol[:4], sol[4:]


def slider_crank_reference(t: np.ndarray, rtol: float = 1e-11) -> dict[str, np.ndarray]:
    """The truth at times ``t`` (repeats allowed): minimal coordinates, multipliers by KKT."""
    grid, back = np.unique(t, return_inverse=True)
    span = (0.0, grid[-1])
    sol = solve_ivp(_minimal_rhs, span, [0, 0], "DOP853", t_eval=grid, rtol=rtol, atol=1e-14)
    assert sol.success, sol.message
    rows = []
    for ti, (s, v) in zip(grid, sol.y.T):
        q, qd, _, _ = _kinematics(ti, s, v)
        rows.append(np.concatenate([q, [v], _kkt(q, qd)[1]]))
    table = np.array(rows)[back]
    names = ("phi1", "phi2", "x3", "s", "v_s", "lam1", "lam2", "lam3")
    return {name: table[:, i] for i, name in enumerate(names)}


def test_reference_is_consistent():
    t = np.linspace(0.0, T_END, 2001)
    ref = slider_crank_reference(t)
    assert abs(ref["lam2"][0] - LAM2_0) < 1e-9 and abs(ref["lam3"][0]) < 1e-9
    # Converged: a tighter tolerance changes s by 1e-9 of its amplitude at most.
    assert np.max(np.abs(slider_crank_reference(t, rtol=1e-13)["s"] - ref["s"])) < 7e-12

    # The acceleration-level form, integrated for all coordinates plus the drive's work.
    def rhs(ti: float, y: np.ndarray) -> np.ndarray:
        qdd, lam = _kkt(y[:4], y[4:8])
        return np.concatenate([y[4:8], qdd, [-OMEGA * lam[2]]])

    y0 = [0.0, 0.0, L1 + L2, 0.0, OMEGA, -L1 * OMEGA / L2, 0.0, 0.0, 0.0]
    acc = solve_ivp(rhs, (0, T_END), y0, method="DOP853", t_eval=t, rtol=1e-12, atol=1e-14)
    (p1, p2, x3, s), qd, work = acc.y[:4], acc.y[4:8], acc.y[8]
    for name, value in (("phi2", p2), ("x3", x3), ("s", s)):
        assert np.max(np.abs(value - ref[name])) < 1e-10, name
    drift = [L1 * np.sin(p1) + (L2 + s) * np.sin(p2), x3 - L1 * np.cos(p1) - (L2 + s) * np.cos(p2)]
    assert np.max(np.abs(drift)) < 1e-8 and np.max(np.abs(p1 - OMEGA * t)) < 1e-8
    energy = 0.5 * (np.array([J1, J2, M3, MS]) @ qd**2 + K * s**2)
    assert np.max(np.abs(energy - energy[0] - work)) < 1e-9 * np.max(np.abs(work))
    # The rod really vibrates: several mm, changing sign many times.
    assert 6e-3 < np.max(np.abs(ref["s"])) < 8e-3
    assert np.sum(np.diff(np.sign(ref["s"][1:])) != 0) >= 10


@functools.cache
def _run(output_step: float) -> bs.Result:
    model = bs.Model(SliderCrank())
    sim = bs.build(model, T_END, output_step=output_step, rtol=1e-10, atol=1e-12, init="start")
    report = sim.compilation.report()
    assert len(report["states"]) == 2  # one degree of freedom (s) of four coordinates
    return sim.run()


def test_slider_crank_matches_hand_reduction():
    res = _run(1e-4)
    assert res.complete, res.message
    assert abs(res.time[-1] - T_END) < 1e-12
    ref = slider_crank_reference(res.time)
    # Tolerance: 1e-6 of each amplitude at rtol 1e-10 (SciPy's BDF at that rtol: 4e-8).
    for name in ("s", "phi2", "x3", "phi1"):
        err = np.max(np.abs(res[name] - ref[name]))
        assert err < 1e-6 * np.max(np.abs(ref[name])), f"{name}: max error {err:.3g}"
    # The drive torque (a multiplier: a second derivative of s, looser).
    err = np.max(np.abs(res["lam3"] - ref["lam3"]))
    assert err < 1e-4 * np.max(np.abs(ref["lam3"])), f"lam3: max error {err:.3g}"
    phi1, phi2, x3, s = res["phi1"], res["phi2"], res["x3"], res["s"]
    assert np.max(np.abs(L1 * np.sin(phi1) + (L2 + s) * np.sin(phi2))) < 1e-8
    assert np.max(np.abs(x3 - L1 * np.cos(phi1) - (L2 + s) * np.cos(phi2))) < 1e-8
    assert np.max(np.abs(phi1 - OMEGA * res.time)) < 1e-8


def test_slider_crank_coarse_output_step_agrees():
    fine, coarse = _run(1e-4), _run(5e-3)
    assert_output_step_does_not_matter(
        fine, coarse, ("s", "phi2", "x3"), T_END, 1e-6, relative=True
    )
