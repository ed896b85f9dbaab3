"""Evaluating variants of a sweep, in whichever process runs them: one row per variant.

A worker (this process, a pool's process or a Dask worker) gets a :class:`Task` (what
to build: the case file, its hash, the base parameters, the build and time-limit
options) and chunks of variants; :func:`run_chunk` evaluates a chunk on the worker's
simulator and returns a :class:`ChunkOutcome`, the rows and their units.

The simulator is built once per process and task, on first use, and kept in a
module-level cache: CasADi functions cannot be pickled, so each worker process builds
its own, and a Dask worker, which lives on across tasks and sweeps, keeps it for every
later chunk. A row holds the varied parameters, ``ok``/``refused``/``feasible``/
``error``, the energies in total and per phase [the case's energy unit], losses by kind,
peaks, the worst excess per bound and ``simulate_s`` [s]. A variant whose simulation
fails, or runs past the time limit, is a row with its error; a variant with a parameter
outside its domain is *refused*: not run, and not counted as failed.
"""

from __future__ import annotations

import hashlib
import os
import socket
import threading
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from backsim.simulate.errors import ParameterDomainError, SimulationError
from backsim.studies.case import Case, CaseError, Variant, load_case
from backsim.studies.parallel import send_stderr_to, stderr_to
from backsim.studies.sweep.design import SweepVariant

__all__ = ["ChunkOutcome", "Task", "file_sha256", "init_worker", "run_chunk", "worker_name"]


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
    warnings as (category, text), sent once per process; ``setup_error``: the message
    if the worker could not load the case or build the model (then no rows);
    ``worker``: which process (``host:pid``)."""

    rows: tuple[dict[str, Any], ...]
    units: Mapping[str, str]
    notes: tuple[tuple[type[Warning], str], ...] = ()
    setup_error: str = ""
    worker: str = ""


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of the file's bytes, as hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def worker_name() -> str:
    """This process as a row names it: ``host:pid``."""
    return f"{socket.gethostname()}:{os.getpid()}"


# -- the worker's simulator ----------------------------------------------------------------


@dataclass(eq=False)
class _WorkerState:
    """A worker process's built simulator for one task (mutable: notes are sent once);
    ``error``: why it could not be built (then ``case`` and ``sim`` are None)."""

    case: Case | None
    sim: Any
    aliases: Any
    build_s: float
    notes: tuple[tuple[type[Warning], str], ...]
    error: str = ""
    lock: threading.Lock = field(default_factory=threading.Lock)


#: Built simulators of THIS process, by :attr:`Task.key`. A dict in the module is the one
#: place that outlives a task in both kinds of worker (a pool's process, a Dask worker);
#: it holds a few entries at most.
_CACHE: dict[tuple[str, str, bool | None, float | None], _WorkerState] = {}
_CACHE_SIZE = 4
_CACHE_LOCK = threading.Lock()


def _worker_state(task: Task) -> _WorkerState:
    """The simulator of ``task`` in this process, built on first use."""
    with _CACHE_LOCK:
        state = _CACHE.get(task.key)
        if state is None:
            state = _build(task)
            while len(_CACHE) >= _CACHE_SIZE:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[task.key] = state
        return state


def _build(task: Task) -> _WorkerState:
    # Looked up at call time (not imported at the top): the variant runner pulls in the
    # simulator, and a test counts the builds by replacing build_simulator.
    from backsim.studies import evaluate as variant_runs
    from backsim.studies.limits import Aliases

    try:
        if file_sha256(task.case_path) != task.case_sha256:
            raise CaseError(
                task.case_path, "", "has changed since the sweep started", "the same file"
            )
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            case = load_case(task.case_path)
            sim = variant_runs.build_simulator(case, jit=task.jit, max_wall_s=task.time_limit_s)
        notes = tuple(dict.fromkeys((w.category, str(w.message)) for w in caught))
        aliases = Aliases.of_flat(sim.compiled.sorted.model.flat)
        return _WorkerState(case, sim, aliases, float(sim.build_s), notes)
    except Exception as err:  # a CaseError, BuildError, a failed jit compilation, ...
        # Sent back as the chunk's setup error: the sweep's process reports it once.
        return _WorkerState(None, None, None, 0.0, (), error=f"{type(err).__name__}: {err}")


def init_worker(task: Task) -> None:
    """Initializer of a pool's worker process (after it has been tied to its parent,
    :class:`backsim.studies.parallel.WorkerPool`): the solvers' messages go to
    ``task.log`` for good, and the simulator is built once, right away."""
    if task.log:
        send_stderr_to(task.log)
    _worker_state(task)


# -- rows ----------------------------------------------------------------------------------


def run_chunk(task: Task, chunk: Sequence[SweepVariant]) -> ChunkOutcome:
    """Evaluate ``chunk`` on this process's simulator of ``task`` (built on first use):
    one row per variant, in order."""
    state = _worker_state(task)
    if state.error:
        return ChunkOutcome((), {}, setup_error=state.error, worker=worker_name())
    # One simulator, one run at a time (the threads of a Dask worker share it).
    with state.lock, stderr_to(task.log):
        notes, state.notes = state.notes, ()
        units: dict[str, str] = {}
        rows = tuple(_evaluate(state, task, v, units) for v in chunk)
    return ChunkOutcome(rows, units, notes, worker=worker_name())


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
    state: _WorkerState, task: Task, sv: SweepVariant, units: dict[str, str]
) -> dict[str, Any]:
    """One variant's row: backward simulation and analysis; a failure is a row too, and
    so is a variant refused before it runs (a parameter outside its domain)."""
    from backsim.studies.evaluate import analyse

    case = state.case
    assert case is not None  # a state without a case has an error: no rows
    params = dict(task.base)
    params.update(sv.values)
    row: dict[str, Any] = {"variant_id": sv.id, "index": sv.index, **sv.values}
    for name in sv.values:
        units[name] = case.model.parameters[name].unit
    tic = time.perf_counter()
    nan = float("nan")
    try:
        state.sim.check_parameter_domains(params)
    except ParameterDomainError as err:
        # Nonsense physics (m <= 0) is the design's fault, not the solver's: not run.
        row.update(_failed_row(" ".join(str(err).split()), nan, tic, refused=True))
        return row
    try:
        # A run past the time limit is stopped by the simulator (max_wall_s): a
        # SimulationError like any other failure, with the results up to the stop.
        result = state.sim.run(params)
        variant = Variant(sv.id, sv.id, MappingProxyType(params), tuple(sv.values))
        run = analyse(case, variant, result, state.build_s, state.aliases)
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
