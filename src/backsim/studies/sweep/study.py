"""The sweep study: evaluate every variant of a design, resumably, into one table.

:func:`run_sweep` is the sweep itself; :class:`SweepStudy` is the same as a study type
(:class:`backsim.studies.study.StudyType`, registered as ``sweep``), which reads its
settings from the case's ``[study.sweep]`` table and the caller's options.

Why a sweep does not stage its folder: a staged :class:`backsim.io.OutputFolder` writes
a study into a staging folder and moves it in whole at the end, discarding it on a
failure or a stop. A sweep's results must outlive a stop: every finished chunk is a
part file in ``DIR/sweep.parts/`` the moment it arrives, an interrupted sweep (Ctrl-C,
SIGTERM, a killed worker, even SIGKILL of the command) keeps them, and the same sweep
run again resumes with the variants not yet done (:mod:`backsim.studies.sweep.files`).
So the sweep keeps its own scheme in an unstaged folder (:meth:`SweepStudy.folder`),
locked like every output folder (one backsim command per folder): the manifest
``DIR/sweep.json`` that says which sweep the folder holds and whether it is complete,
and ``DIR/sweep.parquet``, written atomically when every variant is done (the study's
marker). :meth:`SweepStudy.compute` runs the sweep into the folder,
:meth:`SweepStudy.write` only lists the files it wrote, and :meth:`SweepStudy.keep`
says how many variants a stop kept.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping
from contextlib import nullcontext
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from backsim import interrupts
from backsim.compiler.errors import BuildError
from backsim.errors import BacksimError
from backsim.io import OutputFolder
from backsim.studies.case import Case, CaseError
from backsim.studies.study import ProgressCallback, StudyType, register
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
    manifest,
    prepare,
    update_manifest,
    write_part,
)
from backsim.studies.sweep.progress import Progress

__all__ = [
    "SWEEP",
    "SweepInterrupted",
    "SweepOutcome",
    "SweepSettings",
    "SweepStudy",
    "run_sweep",
    "sweep_folder",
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


def sweep_folder(out: str | Path) -> OutputFolder:
    """The output folder of a sweep: locked like every output folder, not staged (the
    parts are kept as they arrive; see the module's docstring)."""
    return OutputFolder(Path(out), marker=TABLE, staged=False)


def run_sweep(
    case: Case,
    design: Design,
    out: str | Path | OutputFolder,
    *,
    workers: int | None = None,
    scheduler: Any = None,
    jit: bool | None = None,
    chunk_size: int | None = None,
    time_limit_s: float | None = None,
    solver_log: bool = True,
    restart: bool = False,
    progress: Callable[[Progress], None] | None = None,
) -> SweepOutcome:
    """Evaluate every variant of ``design`` not yet in ``out`` and return the table.

    Parameters
    ----------
    case, design
        The case and the design (checked here: :func:`check_design`).
    out
        The output folder (see :mod:`backsim.studies.sweep.files`): a path, opened and
        locked here (:func:`sweep_folder`), or a folder opened by the caller (the
        study type's).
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
        Called with where the sweep stands (a :class:`Progress`): once before the
        first chunk, after each finished chunk (once its part file is written) and,
        with ``final`` set, at the end of a sweep that ran variants. An exception it
        raises stops the sweep, keeping what is done.

    Raises
    ------
    CaseError
        The design does not fit the case, or ``out`` holds another sweep.
    OutputFolderError
        ``out`` cannot be used, or another backsim command is writing there.
    SweepInterrupted
        A worker died; the finished variants are kept.
    BuildError
        A worker could not load the case or build the model.
    """
    design = check_design(case, design)
    given = isinstance(out, OutputFolder)  # opened by the caller, who commits it
    folder = out if isinstance(out, OutputFolder) else sweep_folder(out)
    with nullcontext(folder) if given else folder:
        outcome = _sweep(
            case,
            design,
            folder.root,
            workers,
            scheduler,
            jit,
            chunk_size,
            time_limit_s,
            solver_log,
            restart,
            progress,
        )
        if not given:
            folder.commit()
    return outcome


def _sweep(
    case: Case,
    design: Design,
    out: Path,
    workers: int | None,
    scheduler: Any,
    jit: bool | None,
    chunk_size: int | None,
    time_limit_s: float | None,
    solver_log: bool,
    restart: bool,
    progress: Callable[[Progress], None] | None,
) -> SweepOutcome:
    """The sweep of :func:`run_sweep` into the locked folder ``out``."""
    variants = design.variants()
    record = manifest(case, design, variants)
    prepare(out, record, restart)
    parts = out / PARTS
    wanted = {v.id for v in variants}
    finished = {k: failed for k, failed in finished_variants(parts).items() if k in wanted}
    pending = [v for v in variants if v.id not in finished]
    task = Task(
        str(Path(case.path).resolve()),
        record["case_sha256"],
        dict(case.variant(design.base).parameters),
        jit=jit,
        time_limit_s=time_limit_s,
        log=None if scheduler is not None or not solver_log else str((out / LOG).resolve()),
    )
    report = progress or (lambda _p: None)
    resumed = len(finished)
    failed = sum(finished.values())  # refused variants did not fail
    tic = time.perf_counter()
    backend: Backend = InProcess()
    snapshot = Progress(len(variants), resumed, failed, resumed, 0.0)
    compiled: set[bool] = set()  # what the workers ran: compiled code, the interpreter
    try:
        if pending:
            backend = choose_backend(workers, scheduler, task, case.path)
        report(snapshot)
        for outcome in backend.results(task, split_chunks(pending, chunk_size, backend.slots)):
            if outcome.setup_error:
                raise BuildError(f"worker {outcome.worker}: {outcome.setup_error}")
            for category, text in outcome.notes:  # the build's notes, with every chunk:
                warnings.warn(text, category, stacklevel=2)  # the caller shows each once
            write_part(parts, outcome)
            if outcome.compiled_code is not None:
                compiled.add(outcome.compiled_code)
            failed += sum(not r["ok"] and not r.get("refused") for r in outcome.rows)
            done = snapshot.done + len(outcome.rows)
            snapshot = Progress(len(variants), done, failed, resumed, time.perf_counter() - tic)
            report(snapshot)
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
    if pending:
        report(replace(snapshot, elapsed_s=wall, final=True))
    table = consolidate(out, [v.id for v in variants], design)
    # True/False where every worker of this run agreed; None where none ran or they
    # differed (a worker without a C compiler falls back to the interpreter).
    record = dict(record, compiled_code=compiled.pop() if len(compiled) == 1 else None)
    update_manifest(out, record, "complete", len(table), count_failed(table))
    return SweepOutcome(table, out, design, len(pending), resumed, wall, backend.slots)


# -- the study type ----------------------------------------------------------------------


@dataclass(frozen=True)
class SweepSettings:
    """The settings of a sweep: its ``design`` and how it runs (the keyword arguments
    of :func:`run_sweep`: ``workers``, ``scheduler``, ``jit``, ``chunk_size``,
    ``time_limit_s`` [s], ``restart``)."""

    design: Design
    workers: int | None = None
    scheduler: Any = None
    jit: bool | None = None
    chunk_size: int | None = None
    time_limit_s: float | None = None
    restart: bool = False


class SweepStudy(StudyType[SweepSettings, SweepOutcome]):
    """The parameter sweep as a study type (``[study.sweep]``, ``backsim sweep``).

    Overrides (by name, None: not given): ``params``, ``method``, ``samples``,
    ``seed``, ``variant`` (the design, :func:`~backsim.studies.sweep.design.read_design`)
    and ``workers``, ``scheduler``, ``jit``, ``chunk`` (variants per task),
    ``time_limit_s`` [s] (None: none), ``restart``. The ``progress`` of :meth:`run` gets a
    :class:`~backsim.studies.sweep.progress.Progress` before the first chunk, after
    each chunk and at the end.
    """

    name = "sweep"
    marker = TABLE

    def read_settings(
        self, case: Case, table: Mapping[str, Any], overrides: Mapping[str, Any]
    ) -> SweepSettings:
        chunk = overrides.get("chunk")
        if chunk is not None and chunk < 1:
            raise CaseError(case.path, "--chunk", f"got {chunk}", "a positive integer")
        limit = overrides.get("time_limit_s")
        if limit is not None and not limit > 0:  # (not >: NaN too)
            raise CaseError(case.path, "--time-limit", f"got {limit}", "seconds > 0 (0: none)")
        return SweepSettings(
            design=check_design(case, read_design(case, table, overrides)),
            workers=overrides.get("workers"),
            scheduler=overrides.get("scheduler"),
            jit=overrides.get("jit"),
            chunk_size=chunk,
            time_limit_s=limit,
            restart=bool(overrides.get("restart")),
        )

    def folder(self, out: Path) -> OutputFolder:
        """The sweep's own folder: locked, not staged (see the module's docstring)."""
        return sweep_folder(out)

    def compute(
        self,
        case: Case,
        settings: SweepSettings,
        folder: OutputFolder,
        *,
        progress: ProgressCallback | None = None,
    ) -> SweepOutcome:
        """Run the sweep into ``folder`` (:func:`run_sweep`)."""
        return run_sweep(
            case,
            settings.design,
            folder,
            workers=settings.workers,
            scheduler=settings.scheduler,
            jit=settings.jit,
            chunk_size=settings.chunk_size,
            time_limit_s=settings.time_limit_s,
            restart=settings.restart,
            progress=progress,
        )

    def write(self, outcome: SweepOutcome, folder: OutputFolder, *, figures: bool) -> list[Path]:
        """The files the sweep wrote (it writes them as it runs; a sweep has no figures)."""
        return [folder.root / TABLE, folder.root / MANIFEST, folder.root / PARTS]

    def keep(
        self, error: BaseException, folder: OutputFolder, outcome: SweepOutcome | None
    ) -> None:
        """A stop by the user keeps every finished chunk (the parts are written as they
        arrive): the error, an :class:`~backsim.interrupts.Interrupted`, says how many
        variants and how to resume. (A lost worker, :class:`SweepInterrupted`, says it
        in its message.)"""
        if isinstance(error, KeyboardInterrupt):
            parts = folder.root / PARTS
            done = len(finished_variants(parts))
            raise interrupts.as_interrupted(
                error, f"{done} variants are kept in {parts}; run the same command again to resume"
            )


#: The sweep study type, registered as ``sweep``.
SWEEP = SweepStudy()
register(SWEEP)
