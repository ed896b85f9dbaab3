"""Known signals of time: the sources that drive given inputs and prescribed outputs.

A :class:`Signal` is a function of time that the compiler treats as *known*. Index
reduction may need its time derivatives; a signal states how many it can supply exactly
(:attr:`Signal.supplies`) and gives each one as a CasADi expression. A signal may carry
internal states of its own (a filter does), which the simulator integrates alongside the
model.

Piecewise signals (steps, tables) are evaluated segment by segment: the simulator restarts
the integration at every :meth:`Signal.breakpoints` time and passes ``t_seg``, a time
strictly inside the current segment, so that a piecewise formula is chosen by ``t_seg``
and evaluated at ``t``. This keeps the integrator free of discontinuities.
"""

from __future__ import annotations

import bisect
import math
from abc import ABC, abstractmethod

import casadi as ca
import numpy as np

from backsim.model.errors import ModelError

__all__ = ["Signal", "segment_time"]


class Signal(ABC):
    """A known function of time with exact derivatives up to :attr:`supplies`.

    Subclasses implement :meth:`derivative`; those with internal states also override
    :attr:`n_states`, :meth:`state_rhs` and :meth:`initial_state`.
    """

    #: How many time derivatives the signal supplies exactly (``math.inf`` for a smooth
    #: analytic formula). The k-th derivative may jump at a breakpoint when k equals
    #: ``supplies``; lower ones are continuous.
    supplies: float = math.inf

    @property
    def n_states(self) -> int:
        """Number of internal states (0 for a pure function of time)."""
        return 0

    @abstractmethod
    def derivative(self, k: int, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        """The k-th time derivative of the signal (k = 0: the value), as an SX scalar.

        ``t`` is time, ``t_seg`` a time inside the current segment (selects the piece of a
        piecewise signal), ``x`` the signal's own states (an SX column of length
        :attr:`n_states`). Only called for ``k <= supplies``.
        """

    def state_rhs(self, t: ca.SX, t_seg: ca.SX, x: ca.SX) -> ca.SX:
        """Time derivative of the internal states (SX column of length n_states)."""
        return ca.SX(0, 1)

    def initial_state(self, t0: float) -> np.ndarray:
        """Internal states at ``t0``, at steady state for the input value at ``t0``."""
        return np.zeros(0)

    def breakpoints(self) -> tuple[float, ...]:
        """Times where the signal or one of its derivatives up to ``supplies`` jumps."""
        return ()

    def describe(self) -> str:
        """A short human description used in messages ("5th-order filter of a table")."""
        return type(self).__name__

    def advice(self, needed: int) -> str:
        """What to do when ``needed`` derivatives are required but fewer are supplied."""
        return f"use a filter of order >= {needed}"

    # -- convenience -------------------------------------------------------------------
    def evaluate(
        self, times: np.ndarray, k: int = 0, *, rtol: float = 1e-12, atol: float = 1e-14
    ) -> np.ndarray:
        """Numerically evaluate the k-th derivative at ``times`` (for plots and tests).

        ``times`` must be non-decreasing. Signals with states start at
        :meth:`initial_state` ``(times[0])`` and are integrated with CasADi's CVODES
        (relative/absolute tolerances ``rtol``/``atol``), restarted at every output time and
        every breakpoint, so that each integration interval lies inside one segment. At a
        breakpoint the piece to its right is used (right-continuous, like Modelica's
        ``time >= startTime``), see :func:`segment_time`. This helper is for inspection, the
        simulator integrates the states with the model.
        """
        times = np.asarray(times, dtype=float)
        if times.ndim != 1:
            raise ModelError(f"times must be a 1-D array; got shape {times.shape}")
        if times.size == 0:
            return np.empty(0)
        if np.any(np.diff(times) < 0) or not np.all(np.isfinite(times)):
            raise ModelError("times must be finite and non-decreasing")
        breaks = tuple(sorted({float(b) for b in self.breakpoints()}))
        t = ca.SX.sym("t")
        ts = ca.SX.sym("t_seg")
        x = ca.SX.sym("x", self.n_states)
        f = ca.Function("sig", [t, ts, x], [self.derivative(k, t, ts, x)])
        out = np.empty_like(times)
        if self.n_states == 0:
            for i, ti in enumerate(times):
                out[i] = float(f(ti, segment_time(float(ti), breaks), ca.DM(0, 1)))
            return out
        # One integrator over tau in [0, 1] for t = ta + tau*(tb - ta), p = (ta, tb, t_seg).
        rhs = ca.Function("rhs", [t, ts, x], [self.state_rhs(t, ts, x)])
        tau = ca.SX.sym("tau")
        p = ca.SX.sym("p", 3)
        ode = (p[1] - p[0]) * rhs(p[0] + tau * (p[1] - p[0]), p[2], x)
        integ = ca.integrator(
            "signal_states",
            "cvodes",
            {"x": x, "p": p, "t": tau, "ode": ode},
            0.0,
            1.0,
            {"abstol": atol, "reltol": rtol, "max_num_steps": 1_000_000},
        )
        grid = _segment_grid(times, breaks)
        xi = ca.DM(np.asarray(self.initial_state(float(times[0])), dtype=float))
        ti = float(times[0])
        j = 0
        for tn in grid:
            if tn > ti:
                xi = integ(x0=xi, p=ca.vertcat(ti, tn, 0.5 * (ti + tn)))["xf"]
                ti = tn
            while j < len(times) and times[j] <= tn:
                out[j] = float(f(times[j], segment_time(float(times[j]), breaks), xi))
                j += 1
        return out


def segment_time(t: float, breakpoints: tuple[float, ...]) -> float:
    """A time strictly inside the segment that contains ``t`` (the one to its right at a
    breakpoint): ``t`` itself if it is no breakpoint, else the midpoint to the next
    breakpoint (``t + 1`` after the last one).
    """
    b = sorted({float(v) for v in breakpoints})
    i = bisect.bisect_right(b, t)
    if i == 0 or b[i - 1] != t:
        return float(t)
    if i < len(b):
        return 0.5 * (t + b[i])
    return float(t) + 1.0


def _segment_grid(times: np.ndarray, breaks: tuple[float, ...]) -> list[float]:
    pts = {float(t) for t in times} | {b for b in breaks if times[0] < b < times[-1]}
    return sorted(pts)
