"""Evaluating variants of a sweep, in whichever process runs them: one row per variant.

A worker (this process, a pool's process or a Dask worker) gets a :class:`Task` (what
to build: the case file, its hash, the base parameters, the build and time-limit
options) and chunks of variants; :func:`run_chunk` evaluates a chunk on the worker's
simulator and returns a :class:`ChunkOutcome`, the rows and their units.

The simulator is built once per process and task, on first use, and kept for every
later chunk (:mod:`backsim.studies.simulators`). A row holds the varied parameters,
``ok``/``refused``/``feasible``/``error``, the energies in total and per phase [the
case's energy unit], losses by kind, peaks, the worst excess per bound and
``simulate_s`` [s]. A variant whose simulation fails, or runs past the time limit, is a
row with its error; a variant with a parameter outside its domain is *refused*: not
run, and not counted as failed.
"""

from __future__ import annotations

import contextlib
import os
import socket
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from backsim.io import file_sha256
from backsim.simulate import Simulator
from backsim.simulate.errors import ParameterDomainError, SimulationError
from backsim.studies.case import Case, CaseError, Variant, load_case
from backsim.studies.parallel import send_stderr_to, stderr_to
from backsim.studies.simulators import BuiltSimulator, Note, cached_simulator
from backsim.studies.sweep.design import SweepVariant

__all__ = ["ChunkOutcome", "Task", "init_worker", "run_chunk", "worker_name"]


@dataclass(frozen=True)
class Task:
    """What a worker needs to evaluate variants (picklable): the case file and its
    SHA-256, the base variant's full parameter set [SI], the build option ``jit``
    (None: automatic), the time limit of one simulation ``time_limit_s`` [s] (None:
    none) and the file that takes the solvers' messages on stderr (None: leave stderr
    alone)."""

    case_path: str
    case_sha256: str
    base: Mapping[str, float]
    jit: bool | None = None
    time_limit_s: float | None = None
    log: str | None = None

    @property
    def key(self) -> tuple[str, str, bool | None, float | None]:
        """What the built simulator depends on: the case file, its contents, jit and
        the time limit (a build option of the simulator)."""
        return (self.case_path, self.case_sha256, self.jit, self.time_limit_s)


@dataclass(frozen=True)
class ChunkOutcome:
    """Rows of one chunk of variants and the column units; ``notes``: the build's
    warnings as (category, text), sent with every chunk (the caller shows each once);
    ``setup_error``: the message if the worker could not load the case or build the
    model (then no rows); ``worker``: which process (``host:pid``); ``compiled_code``:
    whether its simulator runs compiled C code (None: no simulator)."""

    rows: tuple[dict[str, Any], ...]
    units: Mapping[str, str]
    notes: tuple[Note, ...] = ()
    setup_error: str = ""
    worker: str = ""
    compiled_code: bool | None = None


def worker_name() -> str:
    """This process as a row names it: ``host:pid``."""
    return f"{socket.gethostname()}:{os.getpid()}"


# -- the worker's simulator ----------------------------------------------------------------


def _simulator(task: Task) -> BuiltSimulator:
    """The simulator of ``task`` in this process, built on first use
    (:func:`backsim.studies.simulators.cached_simulator`)."""
    return cached_simulator(task.key, lambda: _build(task))


def _build(task: Task) -> tuple[Case, Simulator]:
    # Looked up at call time (not imported at the top): a test counts the builds by
    # replacing build_simulator.
    from backsim.studies import evaluate as variant_runs

    if file_sha256(task.case_path) != task.case_sha256:
        raise CaseError(task.case_path, "", "has changed since the sweep started", "the same file")
    case = load_case(task.case_path)
    return case, variant_runs.build_simulator(case, jit=task.jit, max_wall_s=task.time_limit_s)


def init_worker(task: Task) -> None:
    """Initializer of a pool's worker process (after it has been tied to its parent,
    :class:`backsim.studies.parallel.WorkerPool`): the solvers' messages go to
    ``task.log`` for good, and the simulator is built once, right away."""
    if task.log:
        send_stderr_to(task.log)
    with contextlib.suppress(Exception):  # kept in the cache: the first chunk reports it
        _simulator(task)


# -- rows ----------------------------------------------------------------------------------


def run_chunk(task: Task, chunk: Sequence[SweepVariant]) -> ChunkOutcome:
    """Evaluate ``chunk`` on this process's simulator of ``task`` (built on first use):
    one row per variant, in order."""
    try:
        built = _simulator(task)
    except Exception as err:  # a CaseError, BuildError, a failed jit compilation, ...
        # Sent back as the chunk's setup error: the sweep's process reports it once.
        error = f"{type(err).__name__}: {err}"
        return ChunkOutcome((), {}, setup_error=error, worker=worker_name())
    # One simulator, one run at a time (the threads of a Dask worker share it).
    with built.lock, stderr_to(task.log):
        units: dict[str, str] = {}
        rows = tuple(_evaluate(built, task, v, units) for v in chunk)
    return ChunkOutcome(
        rows, units, built.notes, worker=worker_name(), compiled_code=built.sim.compiled_code
    )


def _failed_row(error: str, failed_at_s: float, tic: float, *, refused: bool) -> dict[str, Any]:
    """The entries of a row whose variant did not run through (``refused``: not run)."""
    return {
        "ok": False,
        "refused": refused,
        "feasible": False,
        "violations": None,
        "error": error,
        "failed_at_s": failed_at_s,
        "simulate_s": time.perf_counter() - tic,
        "worker": worker_name(),
    }


def _evaluate(
    built: BuiltSimulator, task: Task, sv: SweepVariant, units: dict[str, str]
) -> dict[str, Any]:
    """One variant's row: backward simulation and analysis; a failure is a row too, and
    so is a variant refused before it runs (a parameter outside its domain)."""
    from backsim.studies.evaluate import analyse

    case = built.case
    params = dict(task.base)
    params.update(sv.values)
    row: dict[str, Any] = {"variant_id": sv.id, "index": sv.index, **sv.values}
    for name in sv.values:
        units[name] = case.model.parameters[name].unit
    tic = time.perf_counter()
    nan = float("nan")
    try:
        built.sim.check_parameter_domains(params)
    except ParameterDomainError as err:
        # Nonsense physics (m <= 0) is the design's fault, not the solver's: not run.
        row.update(_failed_row(" ".join(str(err).split()), nan, tic, refused=True))
        return row
    try:
        # A run past the time limit is stopped by the simulator (max_wall_s): a
        # SimulationError like any other failure, with the results up to the stop.
        result = built.sim.run(params)
        variant = Variant(sv.id, sv.id, MappingProxyType(params), tuple(sv.values))
        run = analyse(case, variant, result, built.build_s, built.aliases)
    except (SimulationError, ArithmeticError, ValueError, RuntimeError) as err:
        # RuntimeError: a CasADi/SUNDIALS failure that the simulator did not translate.
        kind = "" if isinstance(err, SimulationError) else f"{type(err).__name__}: "
        text = kind + " ".join(str(err).split())
        at = getattr(err, "time", None)
        row.update(_failed_row(text, nan if at is None else at, tic, refused=False))
        return row
    row.update(
        ok=True,
        refused=False,
        feasible=not run.violations,
        violations=len(run.violations),
        error="",
        failed_at_s=nan,
    )
    row.update(_figures(case, run, units))
    row.update(
        events=len(result.events),
        warnings=len(result.warnings),
        simulate_s=result.simulate_s,
        worker=worker_name(),
    )
    units.update(simulate_s="s", failed_at_s="s")
    return row


def _figures(case: Case, run: Any, units: dict[str, str]) -> dict[str, float]:
    """Energies, peaks and worst violations of ``run`` (a VariantRun) as columns; their
    units go into ``units``."""
    nan = float("nan")
    energy = case.unit(case.report.energy_in)
    out: dict[str, float] = {}

    def balance(prefix: str, b: Any) -> None:
        out[f"{prefix}energy_in_J"] = b.energy_in
        out[f"{prefix}energy_mech_J"] = nan if b.energy_out is None else b.energy_out
        for kind, value in b.losses.items():
            out[f"{prefix}loss_{kind}_J"] = value
        out[f"{prefix}losses_total_J"] = b.losses_total
        out[f"{prefix}unaccounted_J"] = b.unaccounted
        out[f"{prefix}efficiency"] = nan if b.efficiency is None else b.efficiency

    balance("", run.total)
    for name, b in run.phases.items():
        balance(f"{name}.", b)
    for col in out:
        units[col] = "1" if col.endswith("efficiency") else energy
    for p in run.peaks:
        out[f"max({p.variable})"] = p.max
        out[f"min({p.variable})"] = p.min
        units[f"max({p.variable})"] = units[f"min({p.variable})"] = p.unit
    for b in run.bounds:
        col = f"excess({b.variable} {b.side})"
        worst = [
            v.excess for v in run.violations if (v.variable, v.bound.side) == (b.variable, b.side)
        ]
        out[col] = max([out.get(col, 0.0), *worst])
        units[col] = b.unit
    return out
