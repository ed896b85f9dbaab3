"""``optimize`` as a study type: settings from ``[study.optimize]`` and the options,
the search into a locked, staged output folder, its files committed with
``optimum.json`` last.

The journal (``evaluations.jsonl``) is the one file written while the search runs, into
the final folder and not staged: an interrupted optimization keeps it, and the same
study run again into the folder goes on from it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from backsim import interrupts
from backsim.io import OutputFolder
from backsim.studies.case import Case, Reader
from backsim.studies.optimize.journal import JOURNAL, kept_in_words
from backsim.studies.optimize.optimum import Optimum
from backsim.studies.optimize.outputs import OPTIMUM, parse_pareto, write_outputs
from backsim.studies.optimize.search import optimize
from backsim.studies.optimize.settings import Settings, settings_from_options
from backsim.studies.parallel import default_workers
from backsim.studies.study import StudyType, register

__all__ = ["OptimizeOutcome", "OptimizePlan", "OptimizeStudy"]


@dataclass(frozen=True)
class OptimizePlan:
    """The settings of an optimize study: the ``problem`` (and its search), the worker
    processes (``workers``) and the Pareto front to write (a design parameter, maximize
    it?; None: none)."""

    problem: Settings
    workers: int
    pareto: tuple[str, bool] | None = None


@dataclass(frozen=True, eq=False)
class OptimizeOutcome:
    """What an optimize study computed: the ``optimum`` and the Pareto front asked for."""

    optimum: Optimum
    pareto: tuple[str, bool] | None = None


class OptimizeStudy(StudyType[OptimizePlan, OptimizeOutcome]):
    """Constrained sizing (see :mod:`backsim.studies.optimize`).

    The overrides of :meth:`read_settings` (and of :meth:`run`) are the options as the
    command line writes them: ``design`` (``NAME=LOW:HIGH`` texts), ``objective``,
    ``constraints`` (texts), ``variant``, ``starts``, ``max_evals``, ``seed``,
    ``method``, ``time_limit`` [s], ``jit`` (None: automatic), ``workers`` (None: all
    cores) and ``pareto`` (``NAME`` or ``NAME:max``). ``progress`` gets a line per
    finished local search.
    """

    name = "optimize"
    marker = OPTIMUM

    def __init__(self, progress: Callable[[str], None] | None = None) -> None:
        self.progress = progress

    def read_settings(
        self, case: Case, table: Mapping[str, Any], overrides: Mapping[str, Any]
    ) -> OptimizePlan:
        options = dict(overrides)
        workers = options.pop("workers", None)
        pareto = options.pop("pareto", None)
        if workers is not None:
            Reader(case.path).integer(workers, "--workers", 1)
        problem = settings_from_options(case, table, **options)
        return OptimizePlan(
            problem=problem,
            workers=default_workers() if workers is None else workers,
            pareto=parse_pareto(case, problem, pareto) if pareto else None,
        )

    def compute(self, case: Case, settings: OptimizePlan, folder: OutputFolder) -> OptimizeOutcome:
        journal = folder.final(JOURNAL)  # written as the search goes, not staged
        try:
            opt = optimize(
                case,
                settings.problem,
                workers=settings.workers,
                progress=self.progress,
                journal=journal,
            )
        except KeyboardInterrupt as err:  # Ctrl-C, SIGTERM: say what is kept
            raise interrupts.as_interrupted(
                err, kept_in_words(case, settings.problem, journal)
            ) from None
        return OptimizeOutcome(opt, settings.pareto)

    def write(self, outcome: OptimizeOutcome, folder: OutputFolder, *, figures: bool) -> list[Path]:
        return write_outputs(outcome.optimum, folder, pareto=outcome.pareto, figures=figures)


register(OptimizeStudy())
