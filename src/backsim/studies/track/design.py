"""A state feedback designed on the linearization of the forward model (``kind =
"design"`` in the case's ``[control]`` table).

The forward model is the case's model with its freed input driven (by the backward run's
input, an exact spline: only the operating point matters) and the other inputs given by
the duty cycle; the tracked output is left free. :func:`backsim.linearize` gives its
linearization at the output time of the backward run nearest to the design time, exactly
(CasADi's derivatives of the compiler's DAE); :func:`~.linear.tracked_part` keeps the
states the output depends on. On ``(A, B, C)``:

- ``lqr``: ``K`` minimizes ``integral(dy^2/e^2 + du^2/u_r^2) dt`` (Bryson's rule:
  ``e`` the tracking error [output unit] that costs as much as ``u_r``, half the
  actuator's range, 1 input unit without a saturation), python-control's ``lqr`` with
  ``Q = C^T C/e^2``, ``R = 1/u_r^2``;
- ``pole placement``: ``K`` gives ``A - B K`` the poles asked for (``control.place``).

The law, in the closed loop (:mod:`.loop`): ``u = u_ff - K (x - x_ref)``, every state of
the design measured. With feedforward, ``u_ff`` is the backward run's input and
``x_ref`` its states (the trajectory of perfect control, on which the feedback is zero);
without, ``u_ff = 0`` and ``x_ref`` is the state where the backward run starts (the
drive at rest, for the servo), but for the tracked output, whose reference is the duty
cycle's: a regulator about the start that follows the position setpoint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from backsim.errors import BacksimError
from backsim.library.control import gain_unit
from backsim.library.signals import Spline
from backsim.model.model import Model
from backsim.simulate.build import build
from backsim.simulate.linearize import linearize
from backsim.simulate.result import Result
from backsim.studies.case import Case, ControlSpec, DesignSpec, Reader
from backsim.studies.track.linear import TrackedPart, nearest_output_time, tracked_part

__all__ = ["StateFeedbackDesign", "design_state_feedback", "forward_plant"]


@dataclass(frozen=True, eq=False)
class StateFeedbackDesign:
    """A gain ``K`` [input_unit/state unit] (one row) on the design's states, computed
    by ``method`` at ``time`` [s] of the backward run; ``part``: the linear model it
    was computed on; ``poles``: those of ``A - B K`` there [1/s]."""

    method: str
    time: float
    K: np.ndarray
    part: TrackedPart
    poles: np.ndarray
    input_unit: str = "1"
    #: Which of the states is the tracked output (whose reference is the setpoint).
    output_index: int = 0

    @property
    def states(self) -> tuple[str, ...]:
        return self.part.states

    @property
    def units(self) -> tuple[str, ...]:
        return self.part.units

    def to_dict(self) -> dict[str, object]:
        """Plain data for ``summary.json``: the gains by state with their units, the
        poles of the linear loop at the design point (real and imaginary parts)."""
        return {
            "kind": "design",
            "method": self.method,
            "time_s": self.time,
            "gains": {
                s: {"value": float(k), "unit": gain_unit(self.input_unit, u or "1")}
                for s, k, u in zip(self.states, self.K[0], self.units, strict=True)
            },
            "poles_per_s": [[float(p.real), float(p.imag)] for p in self.poles],
            "open_loop_poles_per_s": [[float(p.real), float(p.imag)] for p in self.part.poles()],
        }


def forward_plant(case: Case, control: ControlSpec, backward: Result) -> Model:
    """The case's model run forward: the freed input given by the backward run's (an
    exact spline), the other prescribed inputs by the duty cycle, the tracked output
    free."""
    model = Model(case.model.factory()).prescribe(
        control.input, Spline.from_result(backward, control.input)
    )
    for signal in case.duty_cycle:
        if signal.variable != control.output:
            model = model.prescribe(signal.variable, signal.signal())
    return model


def design_state_feedback(
    case: Case, control: ControlSpec, spec: DesignSpec, backward: Result
) -> StateFeedbackDesign:
    """The state feedback of ``spec`` for the plant of ``backward`` (its parameters).

    Raises
    ------
    CaseError
        Naming ``control.controller``: the linearization cannot be taken there, or gives
        no gain (a state the input cannot move, poles that cannot be placed, a number of
        poles that is not that of the states).
    """
    key = "control.controller"
    r = Reader(case.path)
    time = nearest_output_time(backward, spec.time)
    s = case.simulation
    try:
        plant = build(
            forward_plant(case, control, backward),
            s.t_end,
            t_start=s.t_start,
            init="start",
            jit=False,  # linearized only, never run
            check_stability=False,
        )
        lin = linearize(plant, inputs=control.input, outputs=control.output, at=backward, time=time)
    except BacksimError as err:
        raise r.error(
            f"{key}.time", f"no linearization at t = {time:g} s: {err}", "another time"
        ) from None
    part = tracked_part(lin)
    # The model's state that is the output (the compiler keeps one name of an alias).
    kept, sign = plant.aliases.canonical(control.output)
    if kept not in part.states or sign != 1.0:
        raise r.error(
            key,
            f"{control.output} is not a state of the forward model (its states: "
            f"{', '.join(part.states)}), so a state feedback has no reference for it",
            'a PID (kind = "pid"), or an output that is a state',
        )
    states = ", ".join(f"{s} [{u or '1'}]" for s, u in zip(part.states, part.units, strict=True))
    if spec.method == "pole placement" and len(spec.poles) != len(part.states):
        n = len(part.states)
        raise r.error(
            f"{key}.poles",
            f"{len(spec.poles)} pole(s) for the {n} state(s) the output {control.output} "
            f"depends on ({states})",
            f"{n} pole(s), one per state",
        )
    try:
        K = _gain(part, spec, control)
    except Exception as err:  # python-control's and scipy's own errors, in words
        raise r.error(
            key,
            f"{spec.method} gives no gain on the linearization at t = {time:g} s "
            f"(states {states}): {' '.join(str(err).split())}",
            "poles or weights the linear model can take (see docs/forward-stage.md)",
        ) from None
    unit = case.unit(control.input)
    index = part.states.index(kept)
    return StateFeedbackDesign(spec.method, time, K, part, part.poles(K), unit, index)


def _gain(part: TrackedPart, spec: DesignSpec, control: ControlSpec) -> np.ndarray:
    """``K`` (1 x n) by LQR or pole placement on ``part``."""
    import control as ct  # python-control, imported on first use

    if spec.method == "lqr":
        assert spec.error is not None  # the case reader requires it
        half_range = (
            0.5 * (control.upper - control.lower)
            if control.upper is not None and control.lower is not None
            else 1.0
        )
        Q = part.C.T @ part.C / spec.error**2
        R = np.array([[1.0 / half_range**2]])
        K, _, _ = ct.lqr(part.A, part.B, Q, R)
    else:
        K = ct.place(part.A, part.B, list(spec.poles))
    return np.atleast_2d(np.asarray(K, dtype=float))
