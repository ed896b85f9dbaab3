"""Peer of backsim's electromechanical spindle: the backward computation derived by hand,
solved with numpy and scipy only.

Run:  python benchmarks/peer_spindle_scipy.py
Prints the peaks and energies of the three architectures of
``examples/electromechanical_spindle`` (DC motor on an ideal source, DC motor behind an
H-bridge, PMSM behind a three-phase inverter) and the time per run. Nothing here imports
backsim: the numbers are restated from the case files, the equations from the issue's
case description and the docstrings of ``library/inverter.py`` and ``library/pmsm.py``.
It exists to hold backsim's library build against an independent derivation
(``tests/integration/test_spindle_scipy.py``).

References (case files, ``[duty_cycle]``). The position reference r_x is piecewise linear
through ``POSITION_POINTS``, the load reference r_F piecewise constant (``LOAD_STEPS``:
the new value from each time on). Each passes through the 5th-order critical-damping
low-pass, normalized to -3 dB (half power) at f_cut = 20 Hz: n = 5 identical sections
y_k' = w*(y_(k-1) - y_k), y_0 = r, output y_n. With H(s) = (w/(s + w))^n,
|H(j*w_c)| = 2^(-1/2) gives (1 + (w_c/w)^2)^(n/2) = 2^(1/2), so::

    w = 2*pi*f_cut / sqrt(2^(1/n) - 1)                     (= 325.9 rad/s at 20 Hz, n = 5)

The sections are integrated as a linear ODE (``solve_ivp``, DOP853, tight tolerances)
from rest (all states 0), segment by segment between the knots of the references, where
r is linear and smooth. The derivatives of the output follow from the states by
induction on (D + w)*y_k = w*y_(k-1)::

    y_n^(q) = w^q * sum_(j=0..q) C(q, j)*(-1)^j * y_(n-q+j)        (q < n: states only)

so x, v = x', a = x'', jerk = x''' from the position filter and F_ext, F_ext' from the
load filter.

Drive, backward (derived by hand; ``lead`` [m/rev], the load opposes positive x)::

    F_f  = sigma*v + S*(F_c0 + F_s0*e),  S = (2/pi)*atan(gamma*v),  e = exp(-v*S/c_s)
    F_f' = sigma + S'*(F_c0 + F_s0*e) - S*F_s0*e*(S + v*S')/c_s
    S'   = (2/pi)*gamma/(1 + (gamma*v)^2)
    F_s  = m*a + F_f + F_ext                 F_s' = m*jerk + F_f'*a + F_ext'     [N], [N/s]
    w    = 2*pi*v/lead,  w' = 2*pi*a/lead,  w'' = 2*pi*jerk/lead                 [rad/s...]
    tau  = F_s*lead/(2*pi) + J*w'            tau' = F_s'*lead/(2*pi) + J*w''     [N.m]

DC motor: i = tau/k, i' = tau'/k, u = R*i + L*i' + k*w, P_el = u*i.
H-bridge on U_dc (inverter.py's docstring, two legs each carrying |i|): d = u/U_dc,
S1 = 2*|i|, S2 = 2*i^2, P_cond = V_T0*S1 + r_T*S2, P_sw = f_sw*E_sw*(S1/I_ref)*(U_dc/U_ref),
P_el = u*i + P_cond + P_sw.
PMSM, ideal field-oriented loop (pmsm.py's docstring): i_d = 0, i_q = tau/(3/2*p*psi),
w_el = p*w, v_d = -w_el*L_q*i_q, v_q = R*i_q + L_q*i_q' + w_el*psi,
P_ac = 3/2*v_q*i_q, copper 3/2*R*i_q^2; three-phase inverter: S1 = 6*|i|/pi,
S2 = 3/2*i_q^2, the losses as the H-bridge's, P_el = P_ac + P_cond + P_sw,
m = sqrt(3)*|v|/U_dc.

|i| and |v| are written as the model writes them (``dq.magnitude``):
sqrt(x^2 + delta^2) - delta with the case's delta = 1 mA and 1 mV; the peer reports how
much that changes against the plain |x| (:func:`run`, ``smoothing=False``).

Energies [J] by quadrature: 8-point Gauss-Legendre on sub-intervals of at most
``QUAD_STEP``, the interval cut at the knots of the references and at each root of the
supply power P_el (where max(P_el, 0) has its kink), the roots found by Brent's method
on the dense output::

    E_el = int P_el,  E_drawn = int max(P_el, 0),  E_regen = int max(-P_el, 0)
    E_copper = int R*i^2 (3/2*R*i_q^2),  E_friction = int F_f*v,  E_mech = int F_ext*v
    E_conduction = int P_cond,  E_switching = int P_sw
    E_kinetic = m*v^2/2 + J*w^2/2,  E_magnetic = L*i^2/2 (3/4*L_q*i_q^2)   (at the end)

Peaks: the extremes on a grid of ``PEAK_STEP``, refined by a bounded scalar search.
"""

from __future__ import annotations

import itertools
import math
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar
from scipy.special import comb

__all__ = [
    "AXIS",
    "BREAKPOINTS",
    "DC_MOTOR",
    "INVERTER",
    "PHASES",
    "PMSM_MOTOR",
    "VARIANTS",
    "W_FILTER",
    "Motion",
    "References",
    "dc",
    "filter_references",
    "hbridge",
    "pmsm",
    "run",
]

# The numbers are restated from the case files on purpose (not imported from spindle.py):
# the peer shares no code or data with what it is checked against. SI units.
#: The slide, screw and friction (examples/electromechanical_spindle/*.toml).
AXIS: dict[str, float] = {
    "lead": 0.01,
    "m": 50.0,
    "sigma": 1000.0,
    "F_c0": 100.0,
    "F_s0": 100.0,
    "c_s": 0.01,
    "gamma": 800.0,
}
#: The DC motor (case.toml, inverter.toml).
DC_MOTOR: dict[str, float] = {"R": 0.5, "L": 1e-3, "k": 0.2, "J": 2e-4}
#: The PMSM (pmsm.toml; psi as written there, 3/2*p*psi = 0.2 N.m/A to 1e-12).
PMSM_MOTOR: dict[str, float] = {
    "R": 0.25,
    "L_q": 0.5e-3,
    "psi": 0.0333333333333,
    "p": 4.0,
    "J": 2e-4,
}
#: Supply and semiconductors (inverter.toml, pmsm.toml); i_small, v_small the smoothing.
INVERTER: dict[str, float] = {
    "U_dc": 150.0,
    "I_max": 80.0,
    "V_T0": 0.7,
    "r_T": 0.01,
    "E_sw": 1e-3,
    "f_sw": 16e3,
    "I_ref": 100.0,
    "U_ref": 150.0,
    "i_small": 1e-3,
    "v_small": 1e-3,
}

#: Position reference: (t [s], x [m]) points, linear in between.
POSITION_POINTS: tuple[tuple[float, float], ...] = (
    (0.0, 0.0),
    (0.1, 0.0),
    (1.1, 0.23),
    (1.2, 0.23),
    (1.4875, 0.0),
    (1.6, 0.0),
)
#: Load reference: (t [s], value [N] from then on); 0 before the first.
LOAD_STEPS: tuple[tuple[float, float], ...] = ((0.1, 1e4), (1.1, 0.0))
FILTER_ORDER: int = 5
F_CUT: float = 20.0  # [Hz]
#: Pole of each section [rad/s] (module docstring).
W_FILTER: float = 2.0 * math.pi * F_CUT / math.sqrt(2.0 ** (1.0 / FILTER_ORDER) - 1.0)
#: The knots of both references [s]: the ODE segments and quadrature cuts.
BREAKPOINTS: tuple[float, ...] = (0.0, 0.1, 1.1, 1.2, 1.4875, 1.6)
#: The case's phases: name -> (start, end) [s].
PHASES: dict[str, tuple[float, float]] = {"working": (0.0, 1.2), "return": (1.2, 1.6)}
#: Scale of the load filter's states [N] (the states are O(1) numbers).
F_SCALE: float = 1e4
#: Filter ODE tolerances (DOP853).
RTOL: float = 1e-13
ATOL: float = 1e-16
#: Longest quadrature sub-interval [s] and Gauss-Legendre points on each.
QUAD_STEP: float = 2e-4
QUAD_POINTS: int = 8
#: Grid for locating roots of P_el and the peaks [s].
PEAK_STEP: float = 1e-5


def _position(t: float) -> float:
    """r_x(t) [m]: linear between POSITION_POINTS."""
    times, values = (np.array(column) for column in zip(*POSITION_POINTS, strict=True))
    return float(np.interp(t, times, values))


def _load(t: float) -> float:
    """r_F just after ``t`` (right-continuous steps)."""
    value = 0.0
    for t_k, new in LOAD_STEPS:
        if t >= t_k:
            value = new
    return value


# -- references ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Motion:
    """The filtered references at an array of times: position [m], velocity [m/s],
    acceleration [m/s^2], jerk [m/s^3], load [N] and its rate [N/s]."""

    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    jerk: np.ndarray
    F: np.ndarray
    dF: np.ndarray


@dataclass(frozen=True)
class References:
    """The two filters' states over 0..1.6 s: one dense solution per segment."""

    segments: tuple[tuple[float, float, Callable[[np.ndarray], np.ndarray]], ...]

    def states(self, t: np.ndarray) -> np.ndarray:
        """The 2n filter states at times ``t`` [s], shape (2n, len(t)); the load's scaled."""
        t = np.asarray(t, dtype=float)
        out = np.zeros((2 * FILTER_ORDER, t.size))
        for a, b, dense in self.segments:
            mask = (t >= a) & (t <= b)
            if mask.any():
                out[:, mask] = dense(t[mask])
        return out

    def motion(self, t: np.ndarray) -> Motion:
        """x and its first three derivatives, F_ext and its first (module docstring)."""
        y = self.states(t)
        n, w = FILTER_ORDER, W_FILTER
        pos = y[:n]  # y_1 .. y_n of the position filter (index k-1)
        load = y[n:] * F_SCALE

        def derivative(states: np.ndarray, q: int) -> np.ndarray:
            return w**q * sum(
                comb(q, j, exact=True) * (-1) ** j * states[n - q + j - 1] for j in range(q + 1)
            )

        return Motion(
            pos[n - 1],
            derivative(pos, 1),
            derivative(pos, 2),
            derivative(pos, 3),
            load[n - 1],
            derivative(load, 1),
        )


def filter_references(rtol: float = RTOL, atol: float = ATOL) -> References:
    """Integrate both filters from rest, segment by segment (module docstring)."""
    n, w = FILTER_ORDER, W_FILTER
    y = np.zeros(2 * n)
    segments = []
    for a, b in itertools.pairwise(BREAKPOINTS):
        x_a, slope = _position(a), (_position(b) - _position(a)) / (b - a)
        r_F = _load(a) / F_SCALE

        def rhs(t: float, s: np.ndarray, x_a=x_a, slope=slope, r_F=r_F, a=a) -> np.ndarray:
            inputs = (x_a + slope * (t - a), r_F)
            d = np.empty_like(s)
            for f, r in enumerate(inputs):
                part = s[f * n : (f + 1) * n]
                d[f * n : (f + 1) * n] = w * (np.concatenate(([r], part[:-1])) - part)
            return d

        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=rtol, atol=atol, dense_output=True)
        if not sol.success:
            raise RuntimeError(f"filter ODE failed in [{a}, {b}] s: {sol.message}")
        segments.append((a, b, sol.sol))
        y = sol.y[:, -1].copy()
    return References(tuple(segments))


# -- the drives ------------------------------------------------------------------------------


def _magnitude(*parts: np.ndarray, delta: float, smoothing: bool) -> np.ndarray:
    """The length of the vector ``parts``, as the model writes it
    (sqrt(x_1^2 + ... + delta^2) - delta) or plain."""
    square = sum(x * x for x in parts)
    return np.sqrt(square + delta * delta) - delta if smoothing else np.sqrt(square)


def _mechanics(mo: Motion, J: float) -> dict[str, np.ndarray]:
    """Friction, screw and rotor (module docstring): torque and its rate, speed."""
    p = AXIS
    v, lead = mo.v, p["lead"]
    S = 2.0 / math.pi * np.arctan(p["gamma"] * v)
    dS = 2.0 / math.pi * p["gamma"] / (1.0 + (p["gamma"] * v) ** 2)
    e = np.exp(-v * S / p["c_s"])
    F_f = p["sigma"] * v + S * (p["F_c0"] + p["F_s0"] * e)
    dF_f = (
        p["sigma"] + dS * (p["F_c0"] + p["F_s0"] * e) - S * p["F_s0"] * e * (S + v * dS) / p["c_s"]
    )
    F_s = p["m"] * mo.a + F_f + mo.F
    dF_s = p["m"] * mo.jerk + dF_f * mo.a + mo.dF
    g = 2.0 * math.pi / lead  # [rad/m]
    w = g * v
    return {
        "x": mo.x,
        "v": v,
        "w": w,
        "F_f": F_f,
        "tau": F_s / g + J * g * mo.a,
        "dtau": dF_s / g + J * g * mo.jerk,
        "P_friction": F_f * v,
        "P_mech": mo.F * v,
        "E_kinetic": 0.5 * p["m"] * v**2 + 0.5 * J * w**2,
    }


def dc(mo: Motion, smoothing: bool = True) -> dict[str, np.ndarray]:
    """DC motor on an ideal voltage source: u [V], i [A], the powers [W]
    (``smoothing`` unused: no magnitude here)."""
    R, L, k, J = (DC_MOTOR[key] for key in ("R", "L", "k", "J"))
    out = _mechanics(mo, J)
    i, di = out["tau"] / k, out["dtau"] / k
    u = R * i + L * di + k * out["w"]
    out.update(u=u, i=i, P_el=u * i, P_copper=R * i**2, E_magnetic=0.5 * L * i**2)
    return out


def _semiconductors(
    out: dict[str, np.ndarray], i_abs: np.ndarray, S1: np.ndarray, S2: np.ndarray
) -> None:
    """Conduction and switching losses (inverter.py's docstring) added to ``out``."""
    s = INVERTER
    out["i_abs"] = i_abs
    out["P_conduction"] = s["V_T0"] * S1 + s["r_T"] * S2
    out["P_switching"] = s["f_sw"] * s["E_sw"] * (S1 / s["I_ref"]) * (s["U_dc"] / s["U_ref"])


def hbridge(mo: Motion, smoothing: bool = True) -> dict[str, np.ndarray]:
    """DC motor behind an H-bridge on U_dc: as :func:`dc`, plus d [1] and the losses."""
    out = dc(mo)
    i = out["i"]
    i_abs = _magnitude(i, delta=INVERTER["i_small"], smoothing=smoothing)
    _semiconductors(out, i_abs, 2.0 * i_abs, 2.0 * i**2)
    out["d"] = out["u"] / INVERTER["U_dc"]
    out["P_el"] = out["u"] * i + out["P_conduction"] + out["P_switching"]
    return out


def pmsm(mo: Motion, smoothing: bool = True) -> dict[str, np.ndarray]:
    """PMSM with an ideal FOC loop behind a three-phase inverter (module docstring)."""
    R, L_q, psi, p, J = (PMSM_MOTOR[key] for key in ("R", "L_q", "psi", "p", "J"))
    out = _mechanics(mo, J)
    kt = 1.5 * p * psi
    i_q, di_q = out["tau"] / kt, out["dtau"] / kt
    w_el = p * out["w"]
    v_d = -w_el * L_q * i_q
    v_q = R * i_q + L_q * di_q + w_el * psi
    i_abs = _magnitude(i_q, delta=INVERTER["i_small"], smoothing=smoothing)
    v_abs = _magnitude(v_d, v_q, delta=INVERTER["v_small"], smoothing=smoothing)
    _semiconductors(out, i_abs, 6.0 / math.pi * i_abs, 1.5 * i_q**2)
    out.update(
        tau_ref=out["tau"],
        i_q=i_q,
        v_d=v_d,
        v_q=v_q,
        v_abs=v_abs,
        m_index=math.sqrt(3.0) * v_abs / INVERTER["U_dc"],
        P_copper=1.5 * R * i_q**2,
        E_magnetic=0.75 * L_q * i_q**2,
    )
    out["P_el"] = 1.5 * v_q * i_q + out["P_conduction"] + out["P_switching"]
    return out


#: The architectures: name -> (drive, peaks the case reports, power integrals booked).
VARIANTS: dict[
    str, tuple[Callable[..., dict[str, np.ndarray]], tuple[str, ...], tuple[str, ...]]
] = {
    "dc": (dc, ("u", "i", "P_el"), ("copper", "friction", "mech")),
    "dc_inverter": (
        hbridge,
        ("u", "i", "d", "P_el"),
        ("copper", "friction", "mech", "conduction", "switching"),
    ),
    "pmsm": (
        pmsm,
        ("tau_ref", "i_abs", "v_abs", "P_el"),
        ("copper", "friction", "mech", "conduction", "switching"),
    ),
}


# -- quadrature and peaks --------------------------------------------------------------------

Values = Callable[[np.ndarray], dict[str, np.ndarray]]


def _grid() -> np.ndarray:
    """The PEAK_STEP grid over 0..1.6 s, with every knot on it."""
    pieces = [
        np.linspace(a, b, max(2, round((b - a) / PEAK_STEP) + 1))[:-1]
        for a, b in itertools.pairwise(BREAKPOINTS)
    ]
    return np.concatenate([*pieces, [BREAKPOINTS[-1]]])


def _cuts(values: Values, t: np.ndarray, P: np.ndarray) -> np.ndarray:
    """The knots and every root of the supply power (``P`` [W] on the grid ``t``: its sign
    changes, refined by Brent's method): where max(P_el, 0) has its kink."""

    def power(s: float) -> float:
        return float(values(np.array([s]))["P_el"][0])

    roots = [
        brentq(power, t[k], t[k + 1], xtol=1e-15, rtol=1e-15)
        for k in np.nonzero(P[:-1] * P[1:] < 0.0)[0]
    ]
    return np.unique([*BREAKPOINTS, *roots])


def _gauss_nodes(cuts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the composite Gauss-Legendre rule on the pieces between
    ``cuts``, each cut into sub-intervals of at most QUAD_STEP."""
    xg, wg = np.polynomial.legendre.leggauss(QUAD_POINTS)
    nodes, weights = [], []
    for a, b in itertools.pairwise(cuts):
        edges = np.linspace(a, b, max(1, math.ceil((b - a) / QUAD_STEP)) + 1)
        lo, hi = edges[:-1, None], edges[1:, None]
        nodes.append((0.5 * (hi - lo) * xg + 0.5 * (hi + lo)).ravel())
        weights.append((0.5 * (hi - lo) * wg).ravel())
    return np.concatenate(nodes), np.concatenate(weights)


def _peak(values: Values, name: str, t: np.ndarray, y: np.ndarray, sign: float) -> tuple:
    """(value, time) of the largest ``sign*name``: the best of the grid (``y`` at ``t``),
    refined by a bounded search between its neighbours."""
    k = int(np.argmax(sign * y))

    def f(s: float) -> float:
        return sign * float(values(np.array([s]))[name][0])

    res = minimize_scalar(
        lambda s: -f(s),
        bounds=(t[max(k - 1, 0)], t[min(k + 1, t.size - 1)]),
        method="bounded",
        options={"xatol": 1e-12},
    )
    best = max((float(res.x), float(t[k])), key=f)
    return sign * f(best), best


def run(variant: str = "dc", smoothing: bool = True, refs: References | None = None) -> dict:
    """The figures of ``variant`` (a key of :data:`VARIANTS`).

    Returns ``{"peaks": {name: (max, t_max, min, t_min)}, "energies": {E_...: J},
    "phases": {phase: {E_...: J}}, "refs": References, "wall_s": s}``; energies over the
    whole cycle, and per phase those of the powers (E_el, E_drawn, E_regen, E_<kind>).
    ``smoothing``: |i| and |v| as the model writes them (True) or plain (False).
    ``refs``: filter solutions to reuse (else computed, and timed too).
    """
    tic = time.perf_counter()
    refs = refs or filter_references()
    drive, peak_names, kinds = VARIANTS[variant]

    def values(t: np.ndarray) -> dict[str, np.ndarray]:
        return drive(refs.motion(t), smoothing)

    grid = _grid()
    on_grid = values(grid)
    t, wq = _gauss_nodes(_cuts(values, grid, on_grid["P_el"]))
    at = values(t)
    P = at["P_el"]
    powers = {
        "E_el": P,
        "E_drawn": np.maximum(P, 0.0),
        "E_regen": np.maximum(-P, 0.0),
        **{f"E_{kind}": at[f"P_{kind}"] for kind in kinds},
    }
    phases = {
        phase: {key: float(np.sum((wq * p)[(t > a) & (t < b)])) for key, p in powers.items()}
        for phase, (a, b) in PHASES.items()
    }
    energies = {key: sum(phases[ph][key] for ph in PHASES) for key in powers}
    for key in ("E_kinetic", "E_magnetic"):  # stored: their values at the end
        energies[key] = float(on_grid[key][-1])
    peaks = {
        name: (
            *_peak(values, name, grid, on_grid[name], 1.0),
            *_peak(values, name, grid, on_grid[name], -1.0),
        )
        for name in peak_names
    }
    return {
        "peaks": peaks,
        "energies": energies,
        "phases": phases,
        "refs": refs,
        "wall_s": time.perf_counter() - tic,
    }


def main(argv: list[str]) -> None:
    """Print the figures of every variant (or those named in ``argv``) and the time per
    run (median of 3)."""
    refs = filter_references()
    for variant in argv or list(VARIANTS):
        res = run(variant, refs=refs)
        wall = statistics.median(run(variant)["wall_s"] for _ in range(3))
        plain = run(variant, smoothing=False, refs=refs)
        print(f"{variant}: {wall * 1e3:.1f} ms per run (filters and quadrature, median of 3)")
        for name, (hi, t_hi, lo, t_lo) in res["peaks"].items():
            print(f"  {name:8s} max {hi:12.6f} at {t_hi:.5f} s   min {lo:12.6f} at {t_lo:.5f} s")
        for key, value in res["energies"].items():
            gap = plain["energies"][key] - value
            print(f"  {key:13s} {value:14.6f} J   (plain |i|, |v|: {gap:+.2e} J)")


if __name__ == "__main__":
    main(sys.argv[1:])
