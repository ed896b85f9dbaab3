"""``optimize`` as a study type: settings from ``[study.optimize]`` and the options,
the search into a locked, staged output folder, its files committed with
``optimum.json`` last.

The journal (``evaluations.jsonl``) is the one file written while the search runs, into
the final folder and not staged: an interrupted optimization keeps it, and the same
study run again into the folder goes on from it.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from backsim import interrupts
from backsim.errors import BacksimWarning
from backsim.io import OutputFolder
from backsim.studies.case import Case, Reader
from backsim.studies.optimize.journal import JOURNAL, kept_in_words
from backsim.studies.optimize.optimum import Optimum
from backsim.studies.optimize.outputs import OPTIMUM, parse_pareto, write_outputs
from backsim.studies.optimize.search import optimize
from backsim.studies.optimize.settings import Settings, settings_from_options
from backsim.studies.parallel import default_workers
from backsim.studies.study import ProgressCallback, StudyType, register

__all__ = ["OPTIMIZE", "OptimizeOutcome", "OptimizeSettings", "OptimizeStudy"]


@dataclass(frozen=True)
class OptimizeSettings:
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


class OptimizeStudy(StudyType[OptimizeSettings, OptimizeOutcome]):
    """Constrained sizing (see :mod:`backsim.studies.optimize`).

    The overrides of :meth:`read_settings` (and of :meth:`run`) are the options as the
    command line writes them: ``design`` (``NAME=LOW:HIGH`` texts), ``objective``,
    ``constraints`` (texts), ``variant``, ``starts``, ``max_evals``, ``seed``,
    ``method``, ``time_limit_s`` [s] (None: none), ``jit`` (None: automatic), ``workers`` (None: all
    cores) and ``pareto`` (``NAME`` or ``NAME:max``). The ``progress`` of :meth:`run`
    gets a line of text per finished local search.
    """

    name = "optimize"
    marker = OPTIMUM

    def read_settings(
        self, case: Case, table: Mapping[str, Any], overrides: Mapping[str, Any]
    ) -> OptimizeSettings:
        options = dict(overrides)
        workers = options.pop("workers", None)
        pareto = options.pop("pareto", None)
        if workers is not None:
            Reader(case.path).integer(workers, "--workers", 1)
        problem = settings_from_options(case, table, **options)
        return OptimizeSettings(
            problem=problem,
            workers=default_workers() if workers is None else workers,
            pareto=parse_pareto(case, problem, pareto) if pareto else None,
        )

    def compute(
        self,
        case: Case,
        settings: OptimizeSettings,
        folder: OutputFolder,
        *,
        progress: ProgressCallback | None = None,
    ) -> OptimizeOutcome:
        """The multi-start search (:func:`~backsim.studies.optimize.search.optimize`);
        a stop says what the journal kept. Its notes are given as warnings
        (:class:`~backsim.errors.BacksimWarning`), each once."""
        journal = folder.final(JOURNAL)  # written as the search goes, not staged
        try:
            opt = optimize(
                case,
                settings.problem,
                workers=settings.workers,
                progress=progress,
                journal=journal,
            )
        except KeyboardInterrupt as err:  # Ctrl-C, SIGTERM: say what is kept
            raise interrupts.as_interrupted(
                err, kept_in_words(case, settings.problem, journal)
            ) from None
        # The notes of the builds and runs, in every process, come back as texts (the
        # journal keeps them so): handed up as warnings, as compare and sweep do.
        for text in opt.notes:
            warnings.warn(text, BacksimWarning, stacklevel=2)
        return OptimizeOutcome(opt, settings.pareto)

    def write(self, outcome: OptimizeOutcome, folder: OutputFolder, *, figures: bool) -> list[Path]:
        """The files of :func:`~backsim.studies.optimize.outputs.write_outputs`."""
        return write_outputs(outcome.optimum, folder, pareto=outcome.pareto, figures=figures)


#: The registered ``optimize`` study (``backsim optimize``).
OPTIMIZE = OptimizeStudy()
register(OPTIMIZE)
