"""Whether a closed loop is stable along its run: the poles of its linearization.

A design holds at its design point; along the cycle the drive changes (friction that
sticks at rest, pressures that set the oil's stiffness), and so does the loop. The
closed loop is linearized (:func:`backsim.linearize`, from the setpoint to the tracked
output) at evenly spaced output times of its own run; :func:`~.linear.tracked_part`
keeps the states the output depends on, the setpoint's filter left out (it is not part
of the loop). The largest real part of their eigenvalues over those times, and where it
is reached, says how close the loop comes to instability. A loop held at the actuator's
limit is open there, and its integrator gives a pole at 0: a largest real part of at
most ``1/T`` in magnitude (``T`` the run's duration: a deviation grows or decays by less
than a factor e over the run) is *marginal*; below, *stable*; above, *unstable*.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from backsim.errors import BacksimError
from backsim.simulate.linearize import linearize
from backsim.simulate.result import Result
from backsim.simulate.simulator import Simulator
from backsim.studies.track.linear import nearest_output_time, tracked_part
from backsim.studies.track.loop import LoopSignals

__all__ = ["CHECKS", "LoopStability", "loop_stability"]

#: The number of times along a run at which the loop is linearized.
CHECKS = 21


@dataclass(frozen=True)
class LoopStability:
    """The largest real part ``worst`` [1/s] of the linearized loop's poles over the
    ``checked`` times, reached at ``time`` [s]; ``problem``: why it could not be
    checked (then ``worst`` is NaN)."""

    worst: float
    time: float
    checked: int
    duration: float
    problem: str = ""

    @property
    def verdict(self) -> str:
        """``"stable"`` (every pole in the open left half plane at every time checked),
        ``"marginal"``, ``"unstable"`` (see the module docstring) or ``"not checked"``."""
        if np.isnan(self.worst):
            return "not checked"
        if abs(self.worst) * self.duration <= 1.0:
            return "marginal"
        return "stable" if self.worst < 0.0 else "unstable"

    def to_dict(self) -> dict[str, object]:
        return {
            "largest_real_part_per_s": None if np.isnan(self.worst) else self.worst,
            "at_s": self.time,
            "times_checked": self.checked,
            "verdict": self.verdict,
            "problem": self.problem,
        }


def loop_stability(sim: Simulator, result: Result, signals: LoopSignals) -> LoopStability:
    """The poles of the loop ``sim`` (run: ``result``) at :data:`CHECKS` times."""
    t0, t1 = float(result.time[0]), float(result.time[-1])
    times = sorted({nearest_output_time(result, t) for t in np.linspace(t0, t1, CHECKS)})
    worst, where = -np.inf, t0
    try:
        for t in times:
            lin = linearize(sim, inputs=signals.setpoint, outputs=signals.output, at=result, time=t)
            own = tuple(s for s in lin.states if s.startswith(f"{signals.setpoint}.signal["))
            poles = tracked_part(lin, skip=own).poles()
            if poles.size and poles.real.max() > worst:
                worst, where = float(poles.real.max()), t
    except BacksimError as err:
        return LoopStability(float("nan"), where, 0, t1 - t0, " ".join(str(err).split()))
    return LoopStability(float(worst), where, len(times), t1 - t0)
