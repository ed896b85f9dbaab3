"""Constrained sizing: the design that minimizes a figure while every limit holds.

The problem: choose design parameters ``x`` (each within ``[lower, upper]``) to minimize a
figure of the duty cycle (by default the energy drawn, ``energy_in`` [J]) subject to

- every limit of the case (``[limits]`` and the model's declared min/max) over the whole
  cycle: one constraint per bound, normalized by the variable's scale
  (:mod:`~backsim.studies.optimize.evaluation`);
- optional extra constraints such as ``max(p_A) <= 180 bar``
  (:mod:`~backsim.studies.optimize.criteria`).

The search is derivative-free (the simulator gives no sensitivities): scipy's COBYQA
or COBYLA on normalized coordinates, from several Latin-hypercube starts with a fixed
seed (:mod:`~backsim.studies.optimize.search`, :mod:`~backsim.studies.optimize.local`).
Each evaluation is one backward simulation of the model, built once per process; a
simulation that fails is an infeasible design with its error recorded. The optimum is
simulated once more, analysed like a variant of the case and compared with every named
variant.

The modules, one concept each:

- :mod:`~backsim.studies.optimize.design`: design variables and their bounds;
- :mod:`~backsim.studies.optimize.criteria`: figures (objectives) and extra constraints;
- :mod:`~backsim.studies.optimize.settings`: the settings, from ``[study.optimize]``
  and the options;
- :mod:`~backsim.studies.optimize.evaluation`: one simulated design and its measures;
- :mod:`~backsim.studies.optimize.journal`: ``evaluations.jsonl``, every simulated
  design kept as it finishes, reused by a later run of the same problem;
- :mod:`~backsim.studies.optimize.local`: one local search within its budget;
- :mod:`~backsim.studies.optimize.search`: the multi-start search, :func:`optimize`;
- :mod:`~backsim.studies.optimize.optimum`: its outcome, :class:`Optimum`;
- :mod:`~backsim.studies.optimize.outputs`: the files;
- :mod:`~backsim.studies.optimize.study`: ``optimize`` as a
  :class:`~backsim.studies.study.StudyType` (:class:`OptimizeStudy`).

``backsim optimize CASE --design A_p=3cm^2:10cm^2 ...`` (:mod:`backsim.cli.optimize`)
writes ``optimum.json``, ``evaluations.csv`` (every simulation of the search),
``evaluations.jsonl`` (the journal) and the time series of the optimum and of the
variants (``NAME/timeseries.parquet``) to the output folder.

Example
-------
>>> from backsim.studies.case import load_case
>>> from backsim.studies.optimize import OPTIMIZE
>>> case = load_case("examples/servo_hydraulic/case.toml")  # doctest: +SKIP
>>> outcome, files = OPTIMIZE.run(
...     case, "out/opt", design=["A_p=3cm^2:10cm^2", "alpha=0.3:1"], starts=2, max_evals=40
... )  # doctest: +SKIP
>>> outcome.optimum.design  # doctest: +SKIP
"""

from __future__ import annotations

from backsim.studies.optimize.criteria import (
    FIGURE_HELP,
    Constraint,
    Figure,
    parse_constraint,
    parse_figure,
)
from backsim.studies.optimize.design import DesignVariable, parse_design, parse_design_option
from backsim.studies.optimize.evaluation import Evaluation, bound_name, measure, simulate_design
from backsim.studies.optimize.journal import JOURNAL
from backsim.studies.optimize.optimum import Optimum, StartReport
from backsim.studies.optimize.outputs import OPTIMUM, parse_pareto, write_outputs
from backsim.studies.optimize.search import optimize
from backsim.studies.optimize.settings import (
    MAX_EVALS,
    MAX_STARTS,
    METHODS,
    Settings,
    settings_from_case,
    settings_from_options,
)
from backsim.studies.optimize.study import (
    OPTIMIZE,
    OptimizeOutcome,
    OptimizeSettings,
    OptimizeStudy,
)

__all__ = [
    "FIGURE_HELP",
    "JOURNAL",
    "MAX_EVALS",
    "MAX_STARTS",
    "METHODS",
    "OPTIMIZE",
    "OPTIMUM",
    "Constraint",
    "DesignVariable",
    "Evaluation",
    "Figure",
    "OptimizeOutcome",
    "OptimizeSettings",
    "OptimizeStudy",
    "Optimum",
    "Settings",
    "StartReport",
    "bound_name",
    "measure",
    "optimize",
    "parse_constraint",
    "parse_design",
    "parse_design_option",
    "parse_figure",
    "parse_pareto",
    "settings_from_case",
    "settings_from_options",
    "simulate_design",
    "write_outputs",
]
