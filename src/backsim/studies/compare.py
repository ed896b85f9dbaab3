"""The ``compare`` study: simulate variants of a case side by side and write their files.

``backsim compare`` runs it for every variant of the case, ``backsim run`` for one: the
inverse model is built once and simulated for each variant (:func:`backsim.studies.
evaluate.evaluate`), and the output folder gets

- ``NAME/timeseries.csv`` and ``NAME/timeseries.parquet`` for each variant ``NAME``
  (every variable over time, SI units in the header or the field metadata);
- PNG figures, unless ``figures=False``: ``NAME/duty_cycle.png`` (if the case shows
  duty-cycle variables) and ``NAME/valve.png`` (a case that names a valve or
  pressures) or ``NAME/drive.png`` (freed inputs, limited variables, energies) per
  variant (:func:`backsim.studies.figures.variant_figures`), ``friction.png`` (if the
  case has a ``[figures] friction`` entry) and ``comparison.png`` (two variants or more);
- ``summary.json`` last, the marker of a complete study (:meth:`CompareOutcome.summary`).

A failed simulation keeps its results up to the failure in
``NAME/partial_timeseries.csv``, beside the previous complete contents of the folder.
A stop by the user keeps what is finished: the time series of the variants simulated to
the end and the results of the interrupted one up to the interrupt, in a folder without
``summary.json`` (see :meth:`CompareStudy.keep`).

The settings come from the caller (the command's options): the case file's
``[study.compare]`` table takes no keys.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import backsim.studies.evaluate as evaluation
from backsim import interrupts
from backsim.errors import BacksimError, BacksimWarning
from backsim.io import OutputFolder
from backsim.simulate.errors import SimulationError
from backsim.studies import figures as fg
from backsim.studies.case import Case
from backsim.studies.evaluate import CompareOutcome
from backsim.studies.outputs import json_text, write_csv, write_parquet, write_png
from backsim.studies.study import ProgressCallback, StudyType, register

__all__ = ["COMPARE", "CompareSettings", "CompareStudy", "FrictionNote", "write_files"]


class FrictionNote(BacksimWarning):
    """The friction figure was left out: its velocity sweep failed (the study goes on)."""


@dataclass(frozen=True)
class CompareSettings:
    """What a ``compare`` study simulates.

    ``variants``: the names of the variants simulated, in the case file's order;
    ``baseline``: the variant the others are compared against (the case's ``[report]
    baseline`` unless the caller names another; a study of one variant other than the
    baseline compares it with itself); ``jit``: compiled model code (True), the
    interpreter (False) or automatic (None: compiled when a C compiler is there).
    """

    variants: tuple[str, ...]
    baseline: str
    jit: bool | None = None


class CompareStudy(StudyType[CompareSettings, CompareOutcome]):
    """Variants of a case, simulated with one build of the inverse model: energies,
    peaks and limit violations of each, and the reduction of the energy drawn against
    the baseline."""

    name = "compare"
    marker = "summary.json"

    def read_settings(
        self, case: Case, table: Mapping[str, Any], overrides: Mapping[str, Any]
    ) -> CompareSettings:
        """The settings from the ``overrides`` ``variants`` (names; None: all),
        ``baseline`` (a name; None: the case's) and ``jit`` (None: automatic).

        Raises
        ------
        CaseError
            A variant that the case does not have (the message lists those it has), or a
            key in the case's ``[study.compare]`` table (it takes none).
        """
        self.refuse_keys(
            case,
            table,
            "no keys: compare is set by the command's options (--variant, --baseline, --jit)",
        )
        names = overrides.get("variants")
        variants = case.variants if names is None else tuple(case.variant(n) for n in names)
        baseline = overrides.get("baseline")
        base = case.baseline if baseline is None else case.variant(baseline)
        jit = overrides.get("jit")
        return CompareSettings(
            variants=tuple(v.name for v in variants),
            baseline=base.name,
            jit=None if jit is None else bool(jit),
        )

    def compute(
        self,
        case: Case,
        settings: CompareSettings,
        folder: OutputFolder,
        *,
        progress: ProgressCallback | None = None,
    ) -> CompareOutcome:
        """Build the inverse model once and simulate each variant of ``settings`` (it
        reports no progress)."""
        for name in settings.variants:  # each folder must lie under the output folder:
            folder.final(name)  # checked before the simulations, not after them
        if settings.baseline != case.report.baseline:
            case = dataclasses.replace(
                case, report=dataclasses.replace(case.report, baseline=settings.baseline)
            )
        # Looked up at call time, so that a test can stand in for the simulations.
        return evaluation.evaluate(case, settings.variants, jit=settings.jit)

    def write(self, outcome: CompareOutcome, folder: OutputFolder, *, figures: bool) -> list[Path]:
        """The time series and figures of each variant, the friction and comparison
        figures, then ``summary.json`` (:func:`write_files`)."""
        return write_files(outcome, folder, figures=figures)

    def keep(
        self, error: BaseException, folder: OutputFolder, outcome: CompareOutcome | None
    ) -> None:
        """Keep the results of a failed or stopped study.

        A failed simulation (:class:`SimulationError`): its results up to the failure go
        to ``NAME/partial_timeseries.csv`` at once, beside the previous complete contents
        of the folder, and the error is raised again with the file's path in its message.

        A stop (:class:`~backsim.interrupts.Interrupted`): the time series of the
        variants simulated to the end (all of them if ``outcome`` is there, else those
        the interrupted simulations had finished) and the results of the interrupted
        variant up to the interrupt are moved in as an incomplete folder (the previous
        marker is removed, no new one is written); the error's ``kept`` says what.
        """
        if isinstance(error, interrupts.Interrupted):
            _keep_finished(error, folder, outcome)
        elif isinstance(error, SimulationError):
            _keep_failed(error, folder)


def write_files(
    outcome: CompareOutcome, folder: OutputFolder, *, figures: bool, under: str = ""
) -> list[Path]:
    """Stage the files of a ``compare`` study in ``folder``, in the subfolder ``under``
    (empty: at the top; an architecture comparison puts each case in one): each
    variant's time series and figures, the friction and comparison figures, then
    ``summary.json``. Returns the paths, in that order."""
    case = outcome.case
    top = f"{under}/" if under else ""
    written: list[Path] = []
    for run in outcome.runs:
        sub = f"{top}{run.name}"  # a checked name (backsim.io.name_problem): a folder
        written.append(write_csv(run.result, folder, f"{sub}/timeseries.csv"))
        written.append(write_parquet(run, folder, f"{sub}/timeseries.parquet"))
        if figures:
            for name, fig in fg.variant_figures(run, case):
                written.append(write_png(fig, folder, f"{sub}/{name}"))
    if figures and case.figures.friction is not None:
        written += _friction(case, folder, f"{top}friction.png")
    if figures and len(outcome.runs) > 1:
        written.append(write_png(fg.comparison_figure(outcome), folder, f"{top}comparison.png"))
    written.append(folder.write_text(f"{top}{CompareStudy.marker}", json_text(outcome.summary())))
    return written


def _keep_finished(
    err: interrupts.Interrupted, folder: OutputFolder, outcome: CompareOutcome | None
) -> None:
    finished = list(outcome.runs) if outcome is not None else list(getattr(err, "finished", ()))
    kept: list[str] = []
    for run in finished:
        write_csv(run.result, folder, f"{run.name}/timeseries.csv")
        write_parquet(run, folder, f"{run.name}/timeseries.parquet")
    if finished:
        names = ", ".join(r.name for r in finished)
        kept.append(
            f"the time series of the finished variant(s) {names} "
            f"({folder.root}/NAME/timeseries.csv)"
        )
    partial: Any = err.partial
    if partial is not None and len(partial.time) and outcome is None:
        name = err.variant or "run"
        path = write_csv(partial, folder, f"{name}/partial_timeseries.csv")
        kept.append(f"the results of variant {name!r} up to t = {partial.time[-1]:.6g} s ({path})")
    if kept:
        folder.commit()
        err.kept = (
            f"kept {' and '.join(kept)}; no {folder.marker}: the folder is incomplete, "
            "run the command again for the whole study"
        )
    else:
        err.kept = f"nothing was finished; {folder.root} is as it was"


def _keep_failed(err: SimulationError, folder: OutputFolder) -> None:
    partial: Any = err.partial
    if partial is None or not len(partial.time):
        return
    name = err.variant or "run"
    path = write_csv(partial, folder, f"{name}/partial_timeseries.csv", now=True)
    raise SimulationError(
        f"{err} The results up to t = {partial.time[-1]:.6g} s are in {path}.",
        time=err.time,
        partial=partial,
        variant=err.variant,
    ) from err


def _friction(case: Case, folder: OutputFolder, relative: str) -> list[Path]:
    """The friction figure, staged at ``relative``; a failed velocity sweep is a
    :class:`FrictionNote` (a warning), not an error of the study."""
    try:
        curve = fg.friction_curve(case)
    except BacksimError as err:
        text = " ".join(str(err).split())
        warnings.warn(
            f"no friction figure, the velocity sweep failed: {text}", FrictionNote, stacklevel=2
        )
        return []
    return [write_png(fg.friction_figure(curve, case), folder, relative)]


#: The registered ``compare`` study (``backsim run`` and ``backsim compare``).
COMPARE = CompareStudy()
register(COMPARE)
