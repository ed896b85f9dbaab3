"""Architecture comparison: several drives (cases) on one duty cycle, side by side.

``backsim compare A.toml B.toml ...`` runs it. Each case is loaded and each of its
variants simulated (:func:`backsim.studies.evaluate.evaluate`, one build per case);
every variant of every case is an *architecture*. The cases must share a duty cycle
(the same references, phases and interval, :mod:`.duty_cycle`); else a
:class:`DutyCycleMismatch` names both files and what differs.

The outcome (:class:`ArchitectureOutcome`) holds a table (a pandas DataFrame, one row
per architecture, :mod:`.table`): the energy drawn [J] in total and per phase, the
work delivered, the losses by kind [J] (the union of the kinds over the cases; empty
where a case books no such kind), the energy regenerated [J] (``[report]
regenerated``; empty where a case names none: a valve fed by a pump cannot send
energy back), the peak power drawn [W] (``[report] power_in``, else the derivative
of ``energy_in`` where it is a state of the model, located between output points) and
the limits broken (number and variables). :func:`run_architectures` writes it as
``architecture.csv`` and ``architecture.json``, the figure ``architecture.png``
(:mod:`.figure`) and each case's usual ``compare`` files in a subfolder per case.

The package, one concept a module: :mod:`.errors`, :mod:`.duty_cycle` (the shared
duty cycle), :mod:`.table` (the rows), :mod:`.figure`, :mod:`.study` (compute and
write).
"""

from __future__ import annotations

from backsim.studies.architecture.duty_cycle import (
    check_same_duty_cycle,
    duty_cycle_difference,
    signal_difference,
)
from backsim.studies.architecture.errors import ArchitectureError, DutyCycleMismatch
from backsim.studies.architecture.figure import architecture_figure
from backsim.studies.architecture.study import (
    FILES,
    MARKER,
    ArchitectureOutcome,
    case_folders,
    compare_architectures,
    load_cases,
    run_architectures,
    write_architectures,
)
from backsim.studies.architecture.table import Architecture, loss_column, phase_column

__all__ = [
    "FILES",
    "MARKER",
    "Architecture",
    "ArchitectureError",
    "ArchitectureOutcome",
    "DutyCycleMismatch",
    "architecture_figure",
    "case_folders",
    "check_same_duty_cycle",
    "compare_architectures",
    "duty_cycle_difference",
    "load_cases",
    "loss_column",
    "phase_column",
    "run_architectures",
    "signal_difference",
    "write_architectures",
]
