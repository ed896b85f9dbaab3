"""Compare architectures: load the cases, check their shared duty cycle, simulate each
case's variants, tabulate, write.

:func:`compare_architectures` computes (an :class:`ArchitectureOutcome` with the table
as a DataFrame); :func:`run_architectures` computes and writes into an output folder,
locked and staged as a study's (:class:`backsim.io.OutputFolder`): ``architecture.csv``,
``architecture.png`` (unless ``figures=False``), each case's files of ``compare`` in
the subfolder :func:`case_folders` names, and ``architecture.json`` last, the marker of
a complete comparison.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

import backsim.studies.evaluate as evaluation
from backsim import __version__, interrupts
from backsim.errors import BacksimError
from backsim.io import OutputFolder, name_problem
from backsim.studies.architecture.duty_cycle import check_same_duty_cycle
from backsim.studies.architecture.errors import ArchitectureError
from backsim.studies.architecture.figure import architecture_figure
from backsim.studies.architecture.table import Architecture, architecture_rows, loss_kinds
from backsim.studies.case import Case, Phase, load_case
from backsim.studies.compare import write_files
from backsim.studies.evaluate import CompareOutcome
from backsim.studies.outputs import json_text, write_png

__all__ = [
    "FILES",
    "MARKER",
    "ArchitectureOutcome",
    "case_folders",
    "compare_architectures",
    "load_cases",
    "run_architectures",
    "write_architectures",
]

#: The marker of a complete architecture comparison (written last).
MARKER = "architecture.json"
#: The files of the comparison at the top of its folder.
FILES = ("architecture.csv", "architecture.png", MARKER)

#: What :func:`compare_architectures` calls with where it stands: a line of text.
Progress = Callable[[str], None]


@dataclass(frozen=True, eq=False)
class ArchitectureOutcome:
    """Cases compared on their shared duty cycle: each case's ``compare`` outcome (all
    its variants, :class:`~backsim.studies.evaluate.CompareOutcome`) in the order
    given, the subfolder of each case's files (``folders``) and the ``table``, one row
    per architecture (a variant of a case) indexed by its label (columns:
    :mod:`backsim.studies.architecture.table`)."""

    studies: tuple[CompareOutcome, ...]
    folders: tuple[str, ...]
    architectures: tuple[Architecture, ...]
    rows: tuple[dict[str, Any], ...] = field(repr=False)

    @property
    def cases(self) -> tuple[Case, ...]:
        return tuple(s.case for s in self.studies)

    @property
    def phases(self) -> tuple[Phase, ...]:
        """The phases of the shared duty cycle (the first case's names and labels)."""
        return self.studies[0].case.phases

    @property
    def loss_kinds(self) -> tuple[str, ...]:
        """The kinds of loss any case books, in order of appearance."""
        return loss_kinds(self.architectures)

    @property
    def table(self) -> pd.DataFrame:
        """The table: a row per architecture, indexed by its label."""
        return pd.DataFrame(list(self.rows)).set_index("architecture")

    def summary(self) -> dict[str, object]:
        """Everything for ``architecture.json``: the cases, the shared duty cycle and
        the rows of the table (NaN, a quantity a case does not book, as null)."""
        first = self.studies[0].case
        return {
            "backsim_version": __version__,
            "cases": {
                folder: {
                    "case": str(s.case.path),
                    "title": s.case.title,
                    "model": s.case.model.name,
                    "variants": [r.name for r in s.runs],
                    "power_in": s.case.report.power_in,
                    "regenerated": s.case.report.regenerated,
                    "compiled_code": s.compiled_code,
                }
                for folder, s in zip(self.folders, self.studies, strict=True)
            },
            "duty_cycle": {
                "t_start_s": first.simulation.t_start,
                "t_end_s": first.simulation.t_end,
                "phases": {
                    p.name: {"start_s": p.start, "end_s": p.end, "label": p.label}
                    for p in self.phases
                },
                "prescribed": {
                    folder: [sig.variable for sig in s.case.duty_cycle]
                    for folder, s in zip(self.folders, self.studies, strict=True)
                },
            },
            "loss_kinds": list(self.loss_kinds),
            "architectures": [dict(row) for row in self.rows],
        }


def load_cases(cases: Sequence[Case | str | Path]) -> tuple[Case, ...]:
    """The cases (a path is loaded), checked to share one duty cycle.

    Raises
    ------
    ArchitectureError
        No case, a file that is missing or does not load (the message names it).
    DutyCycleMismatch
        A case whose duty cycle differs from the first one's (naming both files).
    """
    if not cases:
        raise ArchitectureError("<no case>", "no case to compare; name one or more case files")
    loaded = []
    for c in cases:
        if isinstance(c, Case):
            loaded.append(c)
            continue
        try:
            loaded.append(load_case(c))
        except BacksimError as err:
            if str(err).startswith(str(c)):  # a CaseError names the file already
                raise
            raise ArchitectureError(c, str(err)) from err  # a model file's own error
    files = [c.path.resolve() for c in loaded]
    for k, path in enumerate(files):
        if path in files[:k]:
            raise ArchitectureError(
                loaded[k].path,
                "is named twice: each case is one or more architectures (its variants) of "
                "the table; name each case file once",
            )
    check_same_duty_cycle(loaded)
    return tuple(loaded)


def case_folders(cases: Sequence[Case]) -> tuple[str, ...]:
    """The subfolder of each case's files, a short name of the case: its file's name
    without ``.toml`` where no other case has that name (``inverter.toml``), else its
    folder's name (``servo_hydraulic/case.toml``, ``electromechanical_spindle/case.toml``),
    else both joined (``spindle-case``); ``case1``, ``case2``, ... if these still clash
    or cannot name a folder."""
    stems = [c.path.stem for c in cases]
    names = []
    for case, stem in zip(cases, stems, strict=True):
        folder = case.path.resolve().parent.name
        names.append(
            stem
            if [n.lower() for n in stems].count(stem.lower()) == 1
            else folder
            if sum(o.path.resolve().parent.name.lower() == folder.lower() for o in cases) == 1
            else f"{folder}-{stem}"
        )
    usable = all(name_problem(n) is None and n.lower() not in FILES for n in names)
    if usable and len({n.lower() for n in names}) == len(names):
        return tuple(names)
    return tuple(f"case{k}" for k in range(1, len(cases) + 1))


def compare_architectures(
    cases: Sequence[Case | str | Path],
    *,
    jit: bool | None = None,
    progress: Progress | None = None,
) -> ArchitectureOutcome:
    """Simulate every variant of every case on their shared duty cycle and tabulate.

    Parameters
    ----------
    cases
        Loaded cases or paths of case files; their duty cycles must be the same
        (:mod:`backsim.studies.architecture.duty_cycle`).
    jit
        Compiled model code (True), the interpreter (False) or automatic (None).
    progress
        Called with a line of text before each case is built and simulated.

    Raises
    ------
    ArchitectureError
        A case that does not load, build or simulate; the message names its file.
    DutyCycleMismatch
        Cases that do not share a duty cycle.
    """
    loaded = load_cases(cases)
    folders = case_folders(loaded)
    studies = []
    for k, case in enumerate(loaded, start=1):
        if progress is not None:
            n = len(case.variants)
            progress(
                f"case {k} of {len(loaded)}: {case.path}: building the inverse model, "
                f"simulating {n} variant{'s' if n != 1 else ''}"
            )
        try:
            # Looked up at call time, so that a test can stand in for the simulations.
            studies.append(evaluation.evaluate(case, jit=jit))
        except BacksimError as err:
            raise ArchitectureError(case.path, str(err)) from err
    architectures = _architectures(studies, folders)
    rows = architecture_rows(architectures, loaded[0].phases)
    return ArchitectureOutcome(tuple(studies), folders, architectures, tuple(rows))


def _architectures(
    studies: Sequence[CompareOutcome], folders: Sequence[str]
) -> tuple[Architecture, ...]:
    """Each run of each study, labelled "case title / variant label" (with the case's
    folder where two labels would be the same)."""
    found = [
        (f"{s.case.title} / {run.variant.label}", folder, s.case, run)
        for s, folder in zip(studies, folders, strict=True)
        for run in s.runs
    ]
    labels = [f[0] for f in found]
    return tuple(
        Architecture(label if labels.count(label) == 1 else f"{label} ({folder})", folder, c, r)
        for label, folder, c, r in found
    )


def write_architectures(
    outcome: ArchitectureOutcome, folder: OutputFolder, *, figures: bool = True
) -> list[Path]:
    """Stage the comparison's files in ``folder``: ``architecture.csv``, each case's
    ``compare`` files in its subfolder, ``architecture.png`` (if ``figures``) and
    ``architecture.json`` last. Returns the paths, in that order."""
    table = outcome.table.reset_index()
    written = [
        folder.write(
            "architecture.csv",
            lambda tmp: table.to_csv(tmp, index=False, float_format="%.10g"),
        )
    ]
    for study, sub in zip(outcome.studies, outcome.folders, strict=True):
        written += write_files(study, folder, figures=figures, under=sub)
    if figures:
        fig = architecture_figure(outcome.architectures, outcome.rows)
        written.append(write_png(fig, folder, "architecture.png"))
    written.append(folder.write_text(MARKER, json_text(outcome.summary())))
    return written


def run_architectures(
    cases: Sequence[Case | str | Path],
    out: str | Path,
    *,
    figures: bool = True,
    jit: bool | None = None,
    show: Callable[[ArchitectureOutcome], None] | None = None,
    progress: Progress | None = None,
) -> tuple[ArchitectureOutcome, list[Path]]:
    """Compare the architectures of ``cases`` (:func:`compare_architectures`) and
    write the files into folder ``out`` (:func:`write_architectures`).

    The cases are loaded and checked before the folder is touched; the folder is then
    locked and staged: its files appear, complete, when the comparison is done
    (``architecture.json`` last), and a failure or a stop leaves it as it was.
    ``show``, if given, gets the outcome before the files are written. Returns the
    outcome and the paths written.
    """
    loaded = load_cases(cases)
    with OutputFolder(Path(out), marker=MARKER) as folder:
        for case, sub in zip(loaded, case_folders(loaded), strict=True):
            for v in case.variants:  # each folder must lie under the output folder:
                folder.final(f"{sub}/{v.name}")  # checked before the simulations
        try:
            outcome = compare_architectures(loaded, jit=jit, progress=progress)
            if show is not None:
                show(outcome)
            written = write_architectures(outcome, folder, figures=figures)
        except interrupts.Interrupted as err:
            err.kept = f"nothing was kept; {folder.root} is as it was"
            raise
        folder.commit()
    return outcome, written
