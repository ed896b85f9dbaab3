"""The forward stage: the sized drive run forward in closed loop (``backsim track``).

The paper's design process does not end with sizing: "the same dynamic model can be
used in later stages of system development for the control design". This package runs
the physical model of a case's sizing study forward, its freed input driven by a
controller, over the same duty cycle, and says what the real controller costs beside
the backward run's perfect control. The case's ``[control]`` table
(:mod:`backsim.studies.case.control`) describes the loop; docs/forward-stage.md walks
through the servo drive.

Python API: :func:`track` (the study's runs, a :class:`TrackOutcome`) and
:data:`TRACK`, the registered study type whose ``run`` also writes the files.

The modules, one concept each:

- :mod:`~backsim.studies.track.linear`: the part of a linearization the output depends on;
- :mod:`~backsim.studies.track.design`: a state feedback by LQR or pole placement;
- :mod:`~backsim.studies.track.loop`: the closed loop, a wrapper of the case's model;
- :mod:`~backsim.studies.track.metrics`: tracking error, saturation time, comparison
  with the backward run;
- :mod:`~backsim.studies.track.stability`: the loop's poles along its run;
- :mod:`~backsim.studies.track.runs`: the loop built once, run and judged;
- :mod:`~backsim.studies.track.robustness`: the same controller on changed plants;
- :mod:`~backsim.studies.track.figures`: ``tracking.png``;
- :mod:`~backsim.studies.track.study`: :func:`track`, the outcome and the study type;
- :mod:`~backsim.studies.track.fmu`: :func:`closed_loop_fmu`, the loop as an FMU
  (``backsim export CASE --fmu --closed-loop``).
"""

from __future__ import annotations

from backsim.studies.track.design import StateFeedbackDesign, design_state_feedback, forward_plant
from backsim.studies.track.errors import TrackError
from backsim.studies.track.fmu import ClosedLoopFmu, closed_loop_fmu
from backsim.studies.track.linear import TrackedPart, tracked_part
from backsim.studies.track.loop import ClosedLoop, LoopSignals, closed_loop_model
from backsim.studies.track.metrics import Against, Tracking, saturated_time
from backsim.studies.track.robustness import RobustnessRow
from backsim.studies.track.runs import LoopRun, LoopSimulator
from backsim.studies.track.stability import LoopStability
from backsim.studies.track.study import (
    TRACK,
    TrackOutcome,
    TrackSettings,
    TrackStudy,
    control_of,
    controller_law,
    track,
)

__all__ = [
    "TRACK",
    "Against",
    "ClosedLoop",
    "ClosedLoopFmu",
    "LoopRun",
    "LoopSignals",
    "LoopSimulator",
    "LoopStability",
    "RobustnessRow",
    "StateFeedbackDesign",
    "TrackError",
    "TrackOutcome",
    "TrackSettings",
    "TrackStudy",
    "TrackedPart",
    "Tracking",
    "closed_loop_fmu",
    "closed_loop_model",
    "control_of",
    "controller_law",
    "design_state_feedback",
    "forward_plant",
    "saturated_time",
    "track",
    "tracked_part",
]
