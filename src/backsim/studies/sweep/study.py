"""The sweep study: evaluate every variant of a design, resumably, into one table.

:func:`run_sweep` is the sweep itself; :class:`SweepStudy` is the same as a study type
(:class:`backsim.studies.study.StudyType`, registered as ``sweep``), which reads its
settings from the case's ``[study.sweep]`` table and the caller's options.

Why a sweep does not stage its folder: :class:`backsim.io.OutputFolder` writes a study
into a staging folder and moves it in whole at the end, discarding it on a failure or a
stop. A sweep's results must outlive a stop: every finished chunk is a part file in
``DIR/sweep.parts/`` the moment it arrives, an interrupted sweep (Ctrl-C, SIGTERM, a
killed worker, even SIGKILL of the command) keeps them, and the same sweep run again
resumes with the variants not yet done (:mod:`backsim.studies.sweep.files`). So the
sweep keeps its own scheme: its lock ``DIR/sweep.lock`` (one sweep per folder), the
manifest ``DIR/sweep.json`` that says which sweep the folder holds and whether it is
complete, and ``DIR/sweep.parquet``, written atomically when every variant is done (the
study's marker). :meth:`SweepStudy.run` therefore does not open an OutputFolder:
:meth:`SweepStudy.compute` runs the sweep into the folder's root and
:meth:`SweepStudy.write` only lists the files it wrote.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from backsim.compiler.errors import BuildError
from backsim.errors import BacksimError
from backsim.io import OutputFolder
from backsim.studies.case import Case, CaseError
from backsim.studies.study import StudyType, register
from backsim.studies.sweep.backends import Backend, InProcess, choose_backend, split_chunks
from backsim.studies.sweep.design import Design, check_design, read_design
from backsim.studies.sweep.evaluate import Task
from backsim.studies.sweep.files import (
    LOG,
    MANIFEST,
    PARTS,
    TABLE,
    consolidate,
    count_failed,
    finished_variants,
    locked,
    manifest,
    prepare,
    update_manifest,
    write_part,
)
from backsim.studies.sweep.progress import Progress, ProgressBar

__all__ = [
    "SWEEP",
    "SweepInterrupted",
    "SweepOutcome",
    "SweepSettings",
    "SweepStudy",
    "run_sweep",
]


class SweepInterrupted(BacksimError, RuntimeError):
    """The sweep stopped before every variant was done (a worker died); what finished is
    kept: run the sweep again with the same arguments to resume. ``done``/``total``:
    variants finished so far / in the design."""

    def __init__(self, message: str, done: int, total: int) -> None:
        super().__init__(message)
        self.done = done
        self.total = total


@dataclass(frozen=True, eq=False)
class SweepOutcome:
    """A finished sweep: its ``table`` (one row per variant, by index), the output
    folder, what this run ``evaluated`` (``failed`` of them: of the whole table),
    ``resumed`` (done before) and its wall time [s] and number of parallel slots."""

    table: Any
    out: Path
    design: Design
    evaluated: int
    resumed: int
    wall_s: float
    slots: int

    @property
    def failed(self) -> int:
        """Variants whose simulation failed (not the refused ones)."""
        return count_failed(self.table)

    @property
    def refused(self) -> int:
        """Variants not run: a parameter outside its domain."""
        return int(self.table["refused"].eq(True).sum()) if "refused" in self.table else 0

    @property
    def throughput(self) -> float:
        """Variants evaluated per second of wall time in this run."""
        return self.evaluated / self.wall_s if self.wall_s > 0 else 0.0

    def best(self) -> Any:
        """The feasible row with the least energy drawn, or None."""
        ok = self.table[self.table["feasible"]]
        if ok.empty:
            return None
        return ok.loc[ok["energy_in_J"].idxmin()]


def run_sweep(
    case: Case,
    design: Design,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: Any = None,
    jit: bool | None = None,
    chunk_size: int | None = None,
    time_limit_s: float | None = None,
    solver_log: bool = True,
    restart: bool = False,
    progress: ProgressBar | bool = True,
    on_progress: Callable[[Progress], None] | None = None,
) -> SweepOutcome:
    """Evaluate every variant of ``design`` not yet in ``out`` and return the table.

    Parameters
    ----------
    case, design
        The case and the design (checked here: :func:`check_design`).
    out
        The output folder (see :mod:`backsim.studies.sweep.files`).
    workers
        Processes (default: all cores; 1 runs in this process).
    scheduler
        A Dask scheduler address (or a ``distributed.Client``) instead of processes.
    jit
        Compiled model code (True), the interpreter (False), or automatic (None).
    chunk_size
        Variants per task (default: about four tasks per slot, at most 8 variants).
    time_limit_s
        Wall-clock limit of one simulation [s] (None: none); a variant that runs
        longer is a failed row (not on Dask, whose tasks run in threads).
    solver_log
        The solvers' messages on stderr go to ``out/sweep.log`` (not on Dask) instead
        of the terminal.
    restart
        Discard earlier results in ``out``; otherwise a sweep of the same design
        resumes and a different one is refused.
    progress
        A progress bar on stderr (True), none (False), or the one given.
    on_progress
        Called after each finished chunk, once its part file is written (an exception
        it raises stops the sweep, keeping what is done).

    Raises
    ------
    CaseError
        The design does not fit the case, or ``out`` holds another sweep or is busy.
    SweepInterrupted
        A worker died; the finished variants are kept.
    BuildError
        A worker could not load the case or build the model.
    """
    design = check_design(case, design)
    out = Path(out)
    with locked(out, case.path):
        variants = design.variants()
        record = manifest(case, design, variants)
        prepare(out, record, restart)
        parts = out / PARTS
        wanted = {v.id for v in variants}
        finished = {k: ok for k, ok in finished_variants(parts).items() if k in wanted}
        pending = [v for v in variants if v.id not in finished]
        task = Task(
            str(Path(case.path).resolve()),
            record["case_sha256"],
            dict(case.variant(design.base).parameters),
            jit=jit,
            time_limit_s=time_limit_s,
            log=None if scheduler is not None or not solver_log else str((out / LOG).resolve()),
        )
        bar = ProgressBar() if progress is True else (progress or None)
        resumed = len(finished)
        failed = sum(not ok for ok in finished.values())
        tic = time.perf_counter()
        backend: Backend = InProcess()
        snapshot = Progress(len(variants), resumed, failed, resumed, 0.0)
        try:
            if pending:
                backend = choose_backend(workers, scheduler, task, case.path)
            if bar is not None:
                bar.update(snapshot)
            shown: set[str] = set()
            for outcome in backend.results(task, split_chunks(pending, chunk_size, backend.slots)):
                if outcome.setup_error:
                    raise BuildError(f"worker {outcome.worker}: {outcome.setup_error}")
                for category, text in outcome.notes:
                    if text not in shown:  # each worker sends its build's notes
                        shown.add(text)
                        warnings.warn(text, category, stacklevel=2)
                write_part(parts, outcome)
                failed += sum(not r["ok"] and not r.get("refused") for r in outcome.rows)
                done = snapshot.done + len(outcome.rows)
                snapshot = Progress(len(variants), done, failed, resumed, time.perf_counter() - tic)
                if bar is not None:
                    bar.update(snapshot)
                if on_progress is not None:
                    on_progress(snapshot)
            if backend.lost:
                raise SweepInterrupted(
                    f"{backend.lost} chunk(s) of variants were lost with their worker; "
                    f"{snapshot.done} of {len(variants)} variants are done and kept in {parts}: "
                    "run the same sweep again to resume",
                    snapshot.done,
                    len(variants),
                )
        except BaseException:
            backend.close(abort=True)
            update_manifest(out, record, "interrupted", snapshot.done, snapshot.failed)
            raise
        backend.close()
        wall = time.perf_counter() - tic
        if bar is not None and pending:
            bar.update(replace(snapshot, elapsed_s=wall), final=True)
        table = consolidate(out, [v.id for v in variants], design)
        update_manifest(out, record, "complete", len(table), count_failed(table))
        return SweepOutcome(table, out, design, len(pending), resumed, wall, backend.slots)


# -- the study type ----------------------------------------------------------------------


@dataclass(frozen=True)
class SweepSettings:
    """The settings of a sweep: its ``design`` and how it runs (the keyword arguments
    of :func:`run_sweep`: ``workers``, ``scheduler``, ``jit``, ``chunk_size``,
    ``time_limit_s`` [s], ``restart``, ``progress``)."""

    design: Design
    workers: int | None = None
    scheduler: Any = None
    jit: bool | None = None
    chunk_size: int | None = None
    time_limit_s: float | None = None
    restart: bool = False
    progress: bool = True


class SweepStudy(StudyType[SweepSettings, SweepOutcome]):
    """The parameter sweep as a study type (``[study.sweep]``, ``backsim sweep``).

    Overrides (by name, None: not given): ``params``, ``method``, ``samples``,
    ``seed``, ``variant`` (the design, :func:`~backsim.studies.sweep.design.read_design`)
    and ``workers``, ``scheduler``, ``jit``, ``chunk`` (variants per task),
    ``time_limit`` [s] (0: none), ``restart``, ``progress``.
    """

    name = "sweep"
    marker = TABLE

    def read_settings(
        self, case: Case, table: Mapping[str, Any], overrides: Mapping[str, Any]
    ) -> SweepSettings:
        chunk = overrides.get("chunk")
        if chunk is not None and chunk < 1:
            raise CaseError(case.path, "--chunk", f"got {chunk}", "a positive integer")
        limit = overrides.get("time_limit")
        if limit is not None and not limit >= 0:  # (not >=: NaN too)
            raise CaseError(case.path, "--time-limit", f"got {limit}", "seconds >= 0 (0: none)")
        return SweepSettings(
            design=check_design(case, read_design(case, table, overrides)),
            workers=overrides.get("workers"),
            scheduler=overrides.get("scheduler"),
            jit=overrides.get("jit"),
            chunk_size=chunk,
            time_limit_s=limit or None,
            restart=bool(overrides.get("restart")),
            progress=overrides.get("progress", True) is not False,
        )

    def compute(self, case: Case, settings: SweepSettings, folder: OutputFolder) -> SweepOutcome:
        """Run the sweep into ``folder.root`` with the sweep's own lock and files (the
        folder is not opened: see the module's docstring)."""
        return run_sweep(
            case,
            settings.design,
            folder.root,
            workers=settings.workers,
            scheduler=settings.scheduler,
            jit=settings.jit,
            chunk_size=settings.chunk_size,
            time_limit_s=settings.time_limit_s,
            restart=settings.restart,
            progress=settings.progress,
        )

    def write(self, outcome: SweepOutcome, folder: OutputFolder, *, figures: bool) -> list[Path]:
        """The files the sweep wrote (it writes them as it runs; a sweep has no figures)."""
        return [folder.root / TABLE, folder.root / MANIFEST, folder.root / PARTS]

    def run(
        self,
        case: Case,
        out: str | Path,
        *,
        figures: bool = True,
        **overrides: Any,
    ) -> tuple[SweepOutcome, list[Path]]:
        """Read the settings, run the sweep into folder ``out`` and list its files.

        Unlike other study types the folder is not staged (see the module's docstring):
        finished variants are in ``out`` as they arrive and survive a stop."""
        settings = self.read_settings(case, case.studies.get(self.name, {}), overrides)
        folder = OutputFolder(Path(out), marker=self.marker)  # a path only: never opened
        outcome = self.compute(case, settings, folder)
        return outcome, self.write(outcome, folder, figures=figures)


#: The sweep study type, registered as ``sweep``.
SWEEP = SweepStudy()
register(SWEEP)
