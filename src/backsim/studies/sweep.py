"""Parameter sweeps: one built inverse model, many parameter sets, one table.

A sweep varies some parameters of a case around a base variant (the case's baseline, or
another one) and runs a backward simulation for every parameter set, on the model built
once per process (no symbolic work, no compilation per variant). Designs:

- ``grid``: full factorial, ``levels`` equally spaced values per parameter;
- ``lhs``: a Latin hypercube of ``samples`` points (``scipy.stats.qmc``);
- ``sobol``: the first ``samples`` points of a scrambled Sobol sequence.

Random designs use a fixed ``seed``: the same arguments give the same variants. Each
variant has a stable id, its index and a hash of its values (``000042-3fa9c1d2e7``).

Results form ONE table (pandas, one row per variant): the varied parameters [model
units], ``ok``/``refused``/``feasible``/``error``, energies in total and per phase,
losses by kind, peaks, the number of violations and the worst excess per bound,
``simulate_s``. A ``refused`` variant was not run: a parameter is outside its domain (a
mass that is not > 0); it is not counted as failed.
Files in the output folder ``DIR``:

- ``DIR/sweep.json``: the manifest (the design, the case file's hash, progress, the
  status: ``running``, ``complete`` or ``interrupted``);
- ``DIR/sweep.parts/part-*.parquet``: one part per finished chunk of variants, written
  atomically as it arrives, so an interrupted sweep (Ctrl-C, SIGTERM, a killed worker,
  a crash) keeps every finished variant; run again with the same arguments, it resumes
  with the variants not yet done (none runs twice);
- ``DIR/sweep.parquet``: the whole table, written when the sweep is complete;
- ``DIR/sweep.log``: what the solvers (SUNDIALS) write on stderr, kept off the terminal;
- ``DIR/sweep.lock``: held while a sweep runs there (a second one is refused).

Parallel runs: ``workers=N`` processes (each builds the simulator once, in its
initializer; they end with the sweep's process, even one killed with SIGKILL) or a
Dask distributed scheduler (``scheduler="tcp://..."``; the workers must import
``backsim`` and read the case file at the same path). A variant whose simulation
fails, or runs past the time limit, is a row with its error; the sweep goes on.

A case file may hold the study itself::

    [study.sweep]
    method = "lhs"          # grid (default), lhs or sobol
    samples = 200           # lhs and sobol
    seed = 0
    variant = "table1"      # the base variant (default: the baseline)
    [study.sweep.parameters]
    A_p = ["5 cm^2", "9 cm^2"]              # [low, high]: lhs, sobol
    alpha = [0.5, 1.0, 3]                   # [low, high, levels]: grid as well
    c_V = { low = 8e-8, high = 2e-7, levels = 4 }

Values are numbers in the model's unit or strings with a unit, as elsewhere in a case
file. The command line (``backsim sweep``) overrides each entry.
"""

from __future__ import annotations

import argparse
import difflib
import hashlib
import itertools
import json
import math
import os
import re
import signal
import socket
import sys
import threading
import time
import tomllib
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, TextIO

import numpy as np

from backsim import __version__, interrupts
from backsim.compiler.errors import BuildError
from backsim.errors import BacksimError
from backsim.io import inside, prepare_folder
from backsim.model.variables import Domain
from backsim.simulate.errors import ParameterDomainError, SimulationError
from backsim.studies.case import Case, CaseError, ModelParameter, convert, load_case, same_dimension
from backsim.units import parse_quantity, registry

__all__ = [
    "METHODS",
    "Design",
    "Progress",
    "ProgressBar",
    "Range",
    "SweepInterrupted",
    "SweepOutcome",
    "SweepVariant",
    "VariantTimeout",
    "check_design",
    "default_workers",
    "design_from_args",
    "design_from_case",
    "load_table",
    "parse_range",
    "register",
    "run_chunk",
    "run_sweep",
    "variant_id",
]

METHODS = ("grid", "lhs", "sobol")
MANIFEST = "sweep.json"
PARTS = "sweep.parts"
TABLE = "sweep.parquet"
LOG = "sweep.log"
LOCK = "sweep.lock"
_FORMAT = "backsim-sweep/1"
#: Largest design accepted (a typo in a grid's levels should not start a week of runs).
MAX_VARIANTS = 1_000_000
#: Columns every row has, in this order, before the varied parameters.
_HEAD = ("variant_id", "index")
#: ``refused``: not run, a parameter is outside its domain (not a failure; ``ok`` is False).
_STATUS = ("ok", "refused", "feasible", "violations", "error")


class VariantTimeout(BaseException):
    """A variant's simulation ran longer than the sweep's time limit. Raised from a
    signal handler, anywhere in the simulator: a BaseException (as KeyboardInterrupt),
    so that the simulator's own ``except RuntimeError`` retries do not swallow it."""


class SweepInterrupted(BacksimError, RuntimeError):
    """The sweep stopped before every variant was done (a worker died); what finished is
    kept: run the sweep again with the same arguments to resume. ``done``/``total``:
    variants finished so far / in the design."""

    def __init__(self, message: str, done: int, total: int) -> None:
        super().__init__(message)
        self.done = done
        self.total = total


# -- the design ------------------------------------------------------------------------


@dataclass(frozen=True)
class Range:
    """Parameter ``name`` varied over ``[low, high]`` [``unit``, the model's unit];
    ``levels``: the number of values in a grid (None: only for lhs and sobol)."""

    name: str
    low: float
    high: float
    levels: int | None = None
    unit: str = "1"

    def grid(self) -> np.ndarray:
        """The ``levels`` values of a grid, equally spaced from low to high."""
        if self.levels is None:
            raise ValueError(f"{self.name}: a grid needs the number of levels")
        if self.levels == 1:
            return np.array([self.low])
        return np.linspace(self.low, self.high, self.levels)

    def scale(self, u: np.ndarray) -> np.ndarray:
        """Points ``u`` of the unit interval mapped onto ``[low, high]``."""
        return self.low + np.asarray(u, dtype=float) * (self.high - self.low)

    def to_dict(self) -> dict[str, object]:
        return {
            "name": self.name,
            "low": self.low,
            "high": self.high,
            "levels": self.levels,
            "unit": self.unit,
        }


@dataclass(frozen=True)
class SweepVariant:
    """One parameter set of a sweep: position ``index`` in the design, stable ``id``
    (index and a hash of the values) and the varied ``values`` [model units] (a plain
    dict, to be pickled to workers: do not change it)."""

    index: int
    id: str
    values: Mapping[str, float]


@dataclass(frozen=True)
class Design:
    """What a sweep varies and how: ``ranges``, ``method`` (grid, lhs, sobol),
    ``samples`` (lhs, sobol), ``seed`` (lhs, sobol) and the ``base`` variant whose
    parameters the others keep (empty: the case's baseline)."""

    ranges: tuple[Range, ...]
    method: str = "grid"
    samples: int | None = None
    seed: int = 0
    base: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.ranges)

    @property
    def size(self) -> int:
        """The number of variants."""
        if self.method == "grid":
            return math.prod(r.levels or 0 for r in self.ranges)
        return int(self.samples or 0)

    def points(self) -> np.ndarray:
        """The parameter values, one row per variant, one column per range."""
        d = len(self.ranges)
        if self.method == "grid":
            grids = [r.grid() for r in self.ranges]
            return np.array(list(itertools.product(*grids)), dtype=float).reshape(-1, d)
        u = _unit_samples(self.method, d, int(self.samples or 0), self.seed)
        return np.column_stack([r.scale(u[:, j]) for j, r in enumerate(self.ranges)])

    def variants(self) -> tuple[SweepVariant, ...]:
        names = self.names
        out = []
        for i, row in enumerate(self.points()):
            values = {n: float(v) for n, v in zip(names, row, strict=True)}
            out.append(SweepVariant(i, variant_id(i, values), values))
        return tuple(out)

    def to_dict(self) -> dict[str, object]:
        return {
            "method": self.method,
            "samples": self.samples,
            "seed": self.seed,
            "base_variant": self.base,
            "parameters": [r.to_dict() for r in self.ranges],
        }


def variant_id(index: int, values: Mapping[str, float]) -> str:
    """``"IIIIII-HHHHHHHHHH"``: the index and a hash of the exact values."""
    text = ";".join(f"{n}={float(v).hex()}" for n, v in sorted(values.items()))
    return f"{index:06d}-{hashlib.sha256(text.encode()).hexdigest()[:10]}"


def _unit_samples(method: str, d: int, n: int, seed: int) -> np.ndarray:
    """``n`` points of the unit cube in ``d`` dimensions (scipy.stats.qmc)."""
    from scipy.stats import qmc

    cls = qmc.LatinHypercube if method == "lhs" else qmc.Sobol
    try:
        engine = cls(d, rng=seed)
    except TypeError:  # scipy < 1.15 names the argument seed
        engine = cls(d, seed=seed)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*balance properties.*")
        return np.asarray(engine.random(n), dtype=float)


# -- reading a design ------------------------------------------------------------------


def parse_range(text: str, case: Case, key: str = "--param") -> Range:
    """``NAME=LOW:HIGH[:N]`` as a :class:`Range`; LOW and HIGH are numbers in the
    model's unit or quantities with their own unit (``A_p=3cm^2:10cm^2:5``). Raises a
    CaseError naming ``key`` and the text."""
    shape = "NAME=LOW:HIGH:N (N levels of a grid) or NAME=LOW:HIGH (lhs, sobol)"
    name, eq, spec = text.partition("=")
    name = name.strip()
    parts = [p.strip() for p in spec.split(":")]
    if not eq or not name or len(parts) not in (2, 3) or not all(parts):
        raise CaseError(case.path, key, f"{text!r} is not a parameter range", shape)
    levels: object = None
    if len(parts) == 3:
        try:
            levels = int(parts[2])
        except ValueError:
            raise CaseError(
                case.path, key, f"{text!r}: the levels {parts[2]!r} are not an integer", shape
            ) from None
    return _range(case, name, _number(parts[0]), _number(parts[1]), levels, key, text)


def _number(text: str) -> float | str:
    """A bare number as a float (in the model's unit), anything else as it is."""
    try:
        return float(text)
    except ValueError:
        return text


def _range(
    case: Case, name: str, low: object, high: object, levels: object, key: str, text: str
) -> Range:
    where = f"{text!r}: " if text else ""
    params = case.model.parameters
    if name not in params:
        close = difflib.get_close_matches(name, list(params), n=3, cutoff=0.6)
        hint = f"; did you mean {' or '.join(close)}?" if close else ""
        raise CaseError(
            case.path,
            key,
            f"{where}the model {case.model.name!r} has no parameter {name!r}{hint}",
            f"one of {', '.join(params)}",
        )
    par = params[name]

    def quantity(value: object, which: str) -> float:
        try:
            return _quantity(value, par)
        except ValueError as err:
            raise CaseError(
                case.path,
                key,
                f"{where}{which} of {name}: {err}",
                f"a number in {par.unit} or a quantity with a unit of the same dimension",
            ) from None

    lo, hi = quantity(low, "the low end"), quantity(high, "the high end")
    if lo > hi:
        raise CaseError(case.path, key, f"{where}low {lo:g} > high {hi:g}", "LOW <= HIGH")
    n: int | None = None
    if levels is not None:
        if isinstance(levels, bool) or not isinstance(levels, int) or levels < 1:
            raise CaseError(
                case.path, key, f"{where}got {levels!r} levels", "an integer number >= 1"
            )
        n = levels
        if n == 1 and lo != hi:
            raise CaseError(case.path, key, f"{where}one level between {lo:g} and {hi:g}", "N >= 2")
    return Range(name, lo, hi, n, par.unit)


_HERTZ = re.compile(r"(?<![A-Za-z])(Hz|hertz)(?![A-Za-z])")


def _quantity(value: object, par: ModelParameter) -> float:
    """``value`` in the unit of ``par``: a number (in that unit) or a string, a number
    and a unit (``"3cm^2"``, ``"150 bar"``, ``"-1 %"``), converted. Raises ValueError."""
    if isinstance(value, bool):
        raise ValueError(f"got {value!r}")
    if isinstance(value, (int, float)):
        number, unit = float(value), ""
        if not math.isfinite(number):
            raise ValueError(f"{value!r} is not finite")
    else:
        number, parsed = parse_quantity(str(value))  # a UnitError is a ValueError
        unit = "" if parsed == registry().dimensionless else str(parsed)
    if not unit:
        return number
    if not same_dimension(unit, par.unit):
        raise ValueError(f"{value!r} does not have the dimension of {par.unit}")
    if bool(_HERTZ.search(unit)) != bool(_HERTZ.search(par.unit)) and (
        "rad" in unit or "rad" in par.unit
    ):
        raise ValueError(f"{value!r}: Hz and rad/s differ by 2*pi")
    return convert(number, unit, par.unit)


def design_from_case(case: Case) -> Design | None:
    """The ``[study.sweep]`` table of the case file, or None if there is none."""
    data = tomllib.loads(Path(case.path).read_text(encoding="utf-8"))
    study = data.get("study", {})
    if not isinstance(study, dict):
        raise CaseError(case.path, "study", "is not a table", "a [study.sweep] table")
    if "sweep" not in study:
        return None
    t = study["sweep"]
    key = "study.sweep"
    allowed = ("parameters", "method", "samples", "seed", "variant")
    if not isinstance(t, dict):
        raise CaseError(case.path, key, "is not a table", f"a table with {', '.join(allowed)}")
    for k in t:
        if k not in allowed:
            close = difflib.get_close_matches(k, allowed, n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise CaseError(
                case.path, f"{key}.{k}", f"unknown key{hint}", f"one of {', '.join(allowed)}"
            )
    ranges = []
    params = t.get("parameters", {})
    if not isinstance(params, dict):
        raise CaseError(case.path, f"{key}.parameters", "is not a table", "NAME = [low, high]")
    for name, body in params.items():
        pkey = f"{key}.parameters.{name}"
        shape = "[low, high], [low, high, levels] or {low = ..., high = ..., levels = ...}"
        if isinstance(body, list) and len(body) in (2, 3):
            low, high, levels = body[0], body[1], body[2] if len(body) == 3 else None
        elif isinstance(body, dict) and {"low", "high"} <= set(body) <= {"low", "high", "levels"}:
            low, high, levels = body["low"], body["high"], body.get("levels")
        else:
            raise CaseError(case.path, pkey, f"got {body!r}", shape)
        ranges.append(_range(case, name, low, high, levels, pkey, ""))
    method = t.get("method", "grid" if "samples" not in t else "lhs")
    if method not in METHODS:
        raise CaseError(case.path, f"{key}.method", f"got {method!r}", f"one of {METHODS}")
    samples = t.get("samples")
    seed = t.get("seed", 0)
    for k, v in (("samples", samples), ("seed", seed)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 0):
            raise CaseError(case.path, f"{key}.{k}", f"got {v!r}", "an integer >= 0")
    base = t.get("variant", "")
    if not isinstance(base, str):
        raise CaseError(case.path, f"{key}.variant", f"got {base!r}", "a variant name")
    return Design(tuple(ranges), method, samples, seed, base)


def check_design(case: Case, design: Design, key: str = "--param") -> Design:
    """``design`` with its base variant resolved, or a CaseError saying what is wrong."""
    if not design.ranges:
        raise CaseError(
            case.path, key, "no parameter is varied", "--param NAME=LOW:HIGH:N or [study.sweep]"
        )
    seen: set[str] = set()
    for r in design.ranges:
        if r.name in seen:
            raise CaseError(case.path, key, f"{r.name} is varied twice", "each parameter once")
        seen.add(r.name)
        if r.name in _HEAD or r.name in _STATUS:
            raise CaseError(case.path, key, f"{r.name!r} would clash with a column", "")
        par = case.model.parameters[r.name]
        if par.domain is not None:
            try:
                par.domain.intersect(Domain(r.low, r.high))
            except ValueError:  # no value of the range is admissible: nothing would run
                where = f"the parameter {r.name} of {par.component or 'the model'}"
                raise CaseError(
                    case.path,
                    key,
                    f"every value of {where} in [{r.low:g}, {r.high:g}] {par.unit} lies "
                    f"outside its domain {par.domain.describe(par.unit)}: every variant "
                    "would be refused",
                    f"a range that meets {par.domain.describe(par.unit)}",
                ) from None
    if design.method not in METHODS:
        raise CaseError(case.path, "--method", f"got {design.method!r}", f"one of {METHODS}")
    if design.method == "grid":
        if design.samples is not None:
            raise CaseError(
                case.path,
                "--samples",
                "a grid has the product of its levels as samples",
                "--samples only with --method lhs or sobol",
            )
        missing = [r.name for r in design.ranges if r.levels is None]
        if missing:
            raise CaseError(
                case.path,
                key,
                f"no number of levels for {', '.join(missing)} in a grid",
                "NAME=LOW:HIGH:N, or --samples N with --method lhs or sobol",
            )
    elif not design.samples:
        raise CaseError(
            case.path, "--samples", f"{design.method} needs a number of samples", "--samples N"
        )
    if design.size > MAX_VARIANTS:
        raise CaseError(
            case.path, key, f"the design has {design.size} variants", f"at most {MAX_VARIANTS}"
        )
    base = case.variant(design.base) if design.base else case.baseline
    ranges = design.ranges
    if design.method != "grid":  # levels mean nothing to a sample: not part of its identity
        ranges = tuple(replace(r, levels=None) for r in ranges)
    return replace(design, ranges=ranges, base=base.name)


# -- evaluation, in whichever process runs it ------------------------------------------


@dataclass(frozen=True)
class Task:
    """What a worker needs to evaluate variants (picklable): the case file and its
    SHA-256, the base variant's full parameter set [SI], the build options, the time
    limit of one simulation [s] (None: none) and the file that takes the solver's
    messages on stderr (None: leave stderr alone)."""

    case_path: str
    case_sha256: str
    base: Mapping[str, float]
    jit: bool | None = None
    timeout_s: float | None = None
    log: str | None = None

    @property
    def key(self) -> tuple[str, str, bool | None]:
        return (self.case_path, self.case_sha256, self.jit)


@dataclass(frozen=True)
class ChunkOutcome:
    """Rows of one chunk of variants and the column units; ``notes``: the build's
    warnings as (category, text), sent once per process; ``setup_error``: the message
    if the worker could not load the case or build the model (then no rows)."""

    rows: tuple[dict[str, Any], ...]
    units: Mapping[str, str]
    notes: tuple[tuple[type[Warning], str], ...] = ()
    setup_error: str = ""
    worker: str = ""


@dataclass(eq=False)
class _WorkerState:
    """A worker process's built simulator for one task (mutable: notes are sent once)."""

    case: Case | None
    sim: Any
    aliases: Any
    build_s: float
    notes: tuple[tuple[type[Warning], str], ...]
    error: str = ""
    lock: threading.Lock = field(default_factory=threading.Lock)


#: Built simulators of THIS process, by (case path, case hash, jit). A module-level cache
#: because CasADi functions cannot be pickled: each worker process (a pool's, or a Dask
#: worker's, which lives on across tasks and sweeps) builds the model once, on its first
#: task, and keeps it for every later chunk. A dict in the module is the one place that
#: outlives a task in both kinds of worker; it holds a few entries at most.
_CACHE: dict[tuple[str, str, bool], _WorkerState] = {}
_CACHE_SIZE = 4
#: True in a pool's worker process, whose stderr goes to the sweep's log for good.
_REDIRECTED = False
_CACHE_LOCK = threading.Lock()


def _sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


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
    from backsim.studies.evaluate import build_simulator
    from backsim.studies.limits import Aliases

    try:
        if _sha256(task.case_path) != task.case_sha256:
            raise CaseError(
                task.case_path, "", "has changed since the sweep started", "the same file"
            )
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            case = load_case(task.case_path)
            sim = build_simulator(case, jit=task.jit)
        notes = tuple(dict.fromkeys((w.category, str(w.message)) for w in caught))
        aliases = Aliases.of_flat(sim.compiled.sorted.model.flat)
        return _WorkerState(case, sim, aliases, float(sim.build_s), notes)
    except Exception as err:  # a CaseError, BuildError, a failed jit compilation, ...
        return _WorkerState(None, None, None, 0.0, (), error=f"{type(err).__name__}: {err}")


def _init_worker(task: Task, parent: int) -> None:
    """Initializer of a pool's worker process: build the simulator once, right away.
    The worker ends with its ``parent`` process (pid), however that ends. Ctrl-C (which
    a terminal sends to every process of the command) is the parent's to handle: it
    stops the pool. The solvers' messages (SUNDIALS writes to the C stderr) go to
    ``task.log``."""
    global _REDIRECTED
    interrupts.become_worker(parent)
    if task.log:
        fd = os.open(task.log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.dup2(fd, 2)
        os.close(fd)
        _REDIRECTED = True
    _worker_state(task)


@contextmanager
def _stderr_to(log: str | None) -> Iterator[None]:
    """The C-level stderr of this process into ``log`` meanwhile (None: unchanged)."""
    if not log:
        yield
        return
    sys.stderr.flush()
    saved = os.dup(2)
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        os.dup2(fd, 2)
        yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)
        os.close(fd)


@dataclass
class _Limit:
    """Whether a time limit has expired (set from the signal handler)."""

    seconds: float | None
    expired: bool = False

    def message(self) -> str:
        return f"the simulation ran past the time limit of {self.seconds:g} s (--timeout)"


#: After the limit, the alarm repeats at this interval [s] until it lands in Python code.
_ALARM_REPEAT_S = 0.001


@contextmanager
def _time_limit(seconds: float | None) -> Iterator[_Limit]:
    """Raise :class:`VariantTimeout` in the body after ``seconds`` (SIGALRM: only in the
    main thread of a process on POSIX; elsewhere, in Dask's worker threads, no limit).

    An alarm that arrives inside a CasADi call is turned by CasADi into a failed call
    (which the simulator may retry), so the alarm repeats every 50 ms until it lands in
    Python code; ``expired`` tells the caller that whatever ended the body, the limit
    did."""
    limit = _Limit(seconds)
    usable = (
        seconds is not None
        and hasattr(signal, "setitimer")
        and threading.current_thread() is threading.main_thread()
    )
    if not usable:
        yield limit
        return

    def alarm(signum: int, frame: object) -> None:
        limit.expired = True
        raise VariantTimeout(limit.message())

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, float(seconds), _ALARM_REPEAT_S)  # type: ignore[arg-type]
    try:
        yield limit
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def run_chunk(task: Task, chunk: Sequence[SweepVariant]) -> ChunkOutcome:
    """Evaluate ``chunk`` on this process's simulator of ``task`` (built on first use)."""
    state = _worker_state(task)
    if state.error:
        return ChunkOutcome((), {}, setup_error=state.error, worker=_worker_name())
    with state.lock, _stderr_to(None if _REDIRECTED else task.log):
        # one simulator, one run at a time (threads of a Dask worker)
        notes, state.notes = state.notes, ()
        units: dict[str, str] = {}
        rows = tuple(_evaluate(state, task, v, units) for v in chunk)
    return ChunkOutcome(rows, units, notes, worker=_worker_name())


def _evaluate(
    state: _WorkerState, task: Task, sv: SweepVariant, units: dict[str, str]
) -> dict[str, Any]:
    """One variant's row: backward simulation and analysis; a failure is a row too, and
    so is a variant refused before it runs (a parameter outside its domain)."""
    from backsim.studies.case import Variant
    from backsim.studies.evaluate import analyse

    case = state.case
    assert case is not None
    params = dict(task.base)
    params.update(sv.values)
    row: dict[str, Any] = {"variant_id": sv.id, "index": sv.index, **sv.values}
    for name in sv.values:
        units[name] = case.model.parameters[name].unit
    tic = time.perf_counter()
    try:
        state.sim.check_parameter_domains(params)
    except ParameterDomainError as err:
        # Nonsense physics (m <= 0) is the design's fault, not the solver's: not run.
        row.update(
            ok=False,
            refused=True,
            feasible=False,
            violations=None,
            error=" ".join(str(err).split()),
            failed_at_s=float("nan"),
            simulate_s=time.perf_counter() - tic,
            worker=_worker_name(),
        )
        return row
    limit = _Limit(None)
    try:
        with _time_limit(task.timeout_s) as limit:
            result = state.sim.run(params)
        variant = Variant(sv.id, sv.id, MappingProxyType(params), tuple(sv.values))
        run = analyse(case, variant, result, state.build_s, state.aliases)
    except (SimulationError, ArithmeticError, ValueError, RuntimeError, VariantTimeout) as err:
        # RuntimeError: a CasADi/SUNDIALS failure that the simulator did not translate.
        if limit.expired:
            text = limit.message()
        else:
            kind = "" if isinstance(err, SimulationError) else f"{type(err).__name__}: "
            text = kind + " ".join(str(err).split())
        row.update(
            ok=False,
            refused=False,
            feasible=False,
            violations=None,
            error=text,
            failed_at_s=float("nan") if getattr(err, "time", None) is None else err.time,
            simulate_s=time.perf_counter() - tic,
            worker=_worker_name(),
        )
        return row
    row.update(
        ok=True,
        refused=False,
        feasible=not run.violations,
        violations=len(run.violations),
        error="",
        failed_at_s=float("nan"),
    )
    row.update(_figures(case, run, units))
    row.update(
        events=len(result.events),
        warnings=len(result.warnings),
        simulate_s=result.simulate_s,
        worker=_worker_name(),
    )
    units.update(simulate_s="s", failed_at_s="s")
    return row


def _figures(case: Case, run: Any, units: dict[str, str]) -> dict[str, float]:
    """Energies, peaks and worst violations of ``run`` (a VariantRun) as columns."""
    nan = float("nan")
    energy = case.unit(case.report.energy_in)
    out: dict[str, float] = {}

    def balance(prefix: str, b: Any) -> None:
        out[f"{prefix}energy_in_J"] = b.energy_in
        out[f"{prefix}energy_mech_J"] = nan if b.energy_mech is None else b.energy_mech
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


# -- where chunks run ------------------------------------------------------------------


class _Backend:
    """Runs chunks somewhere; ``slots``: how many at once; ``results`` yields the
    outcome of each chunk as it finishes and finally ``lost``: chunks whose worker died."""

    slots = 1
    lost: int = 0

    def results(
        self, task: Task, chunks: Sequence[Sequence[SweepVariant]]
    ) -> Iterator[ChunkOutcome]:
        raise NotImplementedError

    def close(self, abort: bool = False) -> None:
        """Release the workers at the end; ``abort``: stop what still runs, now."""


class _InProcess(_Backend):
    def results(
        self, task: Task, chunks: Sequence[Sequence[SweepVariant]]
    ) -> Iterator[ChunkOutcome]:
        for chunk in chunks:
            yield run_chunk(task, chunk)


class _Processes(_Backend):
    """A ProcessPoolExecutor of ``n`` spawned processes (no fork: the parent may hold
    threads and CasADi state), each building the simulator once in its initializer."""

    def __init__(self, n: int, task: Task) -> None:
        import multiprocessing

        self.slots = n
        self.pool = ProcessPoolExecutor(
            max_workers=n,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(task, os.getpid()),
        )

    def results(
        self, task: Task, chunks: Sequence[Sequence[SweepVariant]]
    ) -> Iterator[ChunkOutcome]:
        with interrupts.starting_workers():  # the pool starts its workers as tasks come
            pending: set[Future[ChunkOutcome]] = {
                self.pool.submit(run_chunk, task, c) for c in chunks
            }
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                try:
                    outcome = fut.result()
                except BrokenProcessPool:  # a worker died: its chunk and all pending ones
                    self.lost += 1
                    continue
                yield outcome

    def close(self, abort: bool = False) -> None:
        if abort:  # Ctrl-C, SIGTERM, an error: the running chunks are not waited for
            interrupts.stop_pool(self.pool)
        else:
            self.pool.shutdown(wait=True, cancel_futures=True)


class _Dask(_Backend):
    """A Dask distributed cluster: one task per chunk (``client.map``); each worker
    process builds the simulator on its first chunk and keeps it (module cache)."""

    def __init__(self, scheduler: Any, path: Path) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise CaseError(
                path,
                "--scheduler",
                "dask.distributed is not installed",
                'pip install "dask[distributed]"',
            ) from None
        if isinstance(scheduler, str):
            try:
                self.client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as err:
                raise CaseError(
                    path,
                    "--scheduler",
                    f"cannot reach the scheduler {scheduler!r} ({err})",
                    "the address of a running Dask scheduler, like tcp://host:8786",
                ) from None
            self.own = True
        else:
            self.client, self.own = scheduler, False
        workers = self.client.scheduler_info().get("workers", {})
        self.slots = max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))
        self.futures: list[Any] = []

    def results(
        self, task: Task, chunks: Sequence[Sequence[SweepVariant]]
    ) -> Iterator[ChunkOutcome]:
        from distributed import as_completed

        self.futures = self.client.map(run_chunk, [task] * len(chunks), list(chunks), pure=False)
        for fut in as_completed(self.futures):
            try:
                outcome = fut.result()
            except Exception:  # KilledWorker, a lost connection: the chunk is not done
                self.lost += 1
                continue
            yield outcome

    def close(self, abort: bool = False) -> None:
        if self.futures:
            self.client.cancel(self.futures)
            self.futures = []
        if self.own:
            self.client.close()


# -- progress --------------------------------------------------------------------------


@dataclass(frozen=True)
class Progress:
    """Where a sweep stands: ``total`` variants in the design, ``done`` (``failed`` of
    them), ``resumed``: done before this run; ``elapsed_s`` [s] of this run."""

    total: int
    done: int
    failed: int
    resumed: int
    elapsed_s: float

    @property
    def evaluated(self) -> int:
        """Variants evaluated in this run."""
        return self.done - self.resumed

    @property
    def rate(self) -> float:
        """Variants per second in this run."""
        return self.evaluated / self.elapsed_s if self.elapsed_s > 0 else 0.0

    @property
    def eta_s(self) -> float | None:
        """Seconds left at the present rate (None before the first chunk)."""
        return (self.total - self.done) / self.rate if self.rate > 0 else None


def _clock(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return "--:--"
    s = round(seconds)
    h, rest = divmod(s, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


class ProgressBar:
    """A one-line progress bar on ``stream`` (stderr), redrawn in place on a terminal;
    elsewhere (a log, a pipe) one line every ``interval_s`` seconds and at the end."""

    def __init__(self, stream: TextIO | None = None, interval_s: float = 10.0, width: int = 24):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval_s = interval_s
        self.width = width
        self._last = -math.inf

    def text(self, p: Progress) -> str:
        frac = p.done / p.total if p.total else 1.0
        fill = round(frac * self.width)
        bar = "#" * fill + "." * (self.width - fill)
        return (
            f"sweep [{bar}] {p.done}/{p.total} done, {p.failed} failed, "
            f"{p.rate:.2f}/s, {_clock(p.eta_s)} left"
        )

    def update(self, p: Progress, *, final: bool = False) -> None:
        now = time.monotonic()
        if self.tty:
            if final or now - self._last >= 0.1:
                end = "\n" if final else ""
                self.stream.write("\r" + self.text(p) + "\033[K" + end)
                self.stream.flush()
                self._last = now
        elif final or now - self._last >= self.interval_s:
            self.stream.write(self.text(p) + "\n")
            self.stream.flush()
            self._last = now


# -- the sweep -------------------------------------------------------------------------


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
        return _failed(self.table)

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
    timeout_s: float | None = None,
    solver_log: bool = True,
    restart: bool = False,
    progress: ProgressBar | bool = True,
    on_progress: Callable[[Progress], None] | None = None,
) -> SweepOutcome:
    """Evaluate every variant of ``design`` not yet in ``out`` and return the table.

    ``workers``: processes (default: all cores; 1 runs in this process); ``scheduler``:
    a Dask scheduler address (or a ``distributed.Client``) instead. ``chunk_size``:
    variants per task (default: about four tasks per slot, at most 8 variants).
    ``timeout_s``: time limit of one simulation [s]; a variant that runs longer is a
    failed row (not on Dask, whose tasks run in threads). ``solver_log``: the solvers'
    messages on stderr go to ``out/sweep.log`` (not on Dask) instead of the terminal.
    ``restart`` discards earlier results in ``out``; otherwise a sweep of the same design
    resumes and a different one is refused (CaseError). ``on_progress`` is called after
    each finished chunk, once its part file is written (an exception it raises stops the
    sweep, keeping what is done). Raises :class:`SweepInterrupted` if a worker died.
    """
    design = check_design(case, design)
    out = Path(out)
    with _locked(out, case.path):
        variants = design.variants()
        manifest = _manifest(case, design, variants)
        _prepare(out, manifest, restart, case.path)
        parts = out / PARTS
        finished = _finished(parts)
        wanted = {v.id for v in variants}
        finished = {k: ok for k, ok in finished.items() if k in wanted}
        pending = [v for v in variants if v.id not in finished]
        task = Task(
            str(Path(case.path).resolve()),
            manifest["case_sha256"],
            dict(case.variant(design.base).parameters),
            jit=jit,
            timeout_s=timeout_s,
            log=None if scheduler is not None or not solver_log else str((out / LOG).resolve()),
        )
        bar = ProgressBar() if progress is True else (progress or None)
        resumed = len(finished)
        failed = sum(not ok for ok in finished.values())
        tic = time.perf_counter()
        backend: _Backend = _InProcess()
        snapshot = Progress(len(variants), resumed, failed, resumed, 0.0)
        try:
            if pending:
                backend = _backend(workers, scheduler, task, case.path)
            if bar is not None:
                bar.update(snapshot)
            chunks = _chunks(pending, chunk_size, backend.slots)
            shown: set[str] = set()
            for outcome in backend.results(task, chunks):
                if outcome.setup_error:
                    raise BuildError(f"worker {outcome.worker}: {outcome.setup_error}")
                for category, text in outcome.notes:
                    if text not in shown:
                        shown.add(text)
                        warnings.warn(text, category, stacklevel=2)
                _write_part(parts, outcome)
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
            _update_manifest(out, manifest, "interrupted", snapshot.done, snapshot.failed)
            raise
        backend.close()
        wall = time.perf_counter() - tic
        if bar is not None and pending:
            bar.update(replace(snapshot, elapsed_s=wall), final=True)
        table = _consolidate(out, [v.id for v in variants], design)
        _update_manifest(out, manifest, "complete", len(table), _failed(table))
        return SweepOutcome(table, out, design, len(pending), resumed, wall, backend.slots)


@contextmanager
def _locked(out: Path, case_path: Path) -> Iterator[None]:
    """Hold ``out/sweep.lock`` (an advisory lock, POSIX only): one sweep per folder."""
    prepare_folder(out)
    try:
        import fcntl
    except ImportError:  # Windows: no lock
        yield
        return
    with open(out / LOCK, "a+b") as f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise CaseError(
                case_path,
                "--out",
                f"another sweep is running in {out}",
                "to wait for it, or another --out",
            ) from None
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def _backend(workers: int | None, scheduler: Any, task: Task, path: Path) -> _Backend:
    if scheduler is not None:
        return _Dask(scheduler, path)
    n = default_workers() if workers is None else workers
    if n < 1:
        raise CaseError(path, "--workers", f"got {n}", "at least 1")
    return _InProcess() if n == 1 else _Processes(n, task)


def default_workers() -> int:
    """The number of cores this process may use (the default of ``workers``)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _chunks(
    pending: Sequence[SweepVariant], size: int | None, slots: int
) -> list[tuple[SweepVariant, ...]]:
    if size is None:
        size = max(1, min(8, math.ceil(len(pending) / (4 * max(1, slots)))))
    return [tuple(pending[i : i + size]) for i in range(0, len(pending), size)]


# -- files -----------------------------------------------------------------------------


def _manifest(case: Case, design: Design, variants: Sequence[SweepVariant]) -> dict[str, Any]:
    ids = hashlib.sha256("\n".join(v.id for v in variants).encode()).hexdigest()
    return {
        "format": _FORMAT,
        "backsim_version": __version__,
        "case": str(case.path),
        "case_sha256": _sha256(case.path),
        "title": case.title,
        **case.presentation(),
        **design.to_dict(),
        "variants": len(variants),
        "variants_sha256": ids,
        "parts": PARTS,
        "table": TABLE,
    }


#: Manifest entries that make two sweeps the same (the rest is bookkeeping).
_IDENTITY = (
    "format",
    "case_sha256",
    "method",
    "samples",
    "seed",
    "base_variant",
    "parameters",
    "variants_sha256",
)


def _prepare(out: Path, manifest: dict[str, Any], restart: bool, case_path: Path) -> None:
    """Check ``out`` holds nothing or the same sweep (or clear it with ``restart``)."""
    for name in (MANIFEST, PARTS, TABLE):
        inside(out, name)  # a link that leads out of --out is refused, never followed
    path = out / MANIFEST
    parts = out / PARTS
    if restart:
        for p in parts.glob("*.parquet") if parts.is_dir() else ():
            p.unlink()
        (out / TABLE).unlink(missing_ok=True)
        path.unlink(missing_ok=True)
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            raise CaseError(
                path, "--out", f"is not a sweep manifest ({err})", "another --out, or --restart"
            ) from None
        differ = [k for k in _IDENTITY if old.get(k) != manifest.get(k)]
        if differ:
            what = ", ".join("the case file" if k == "case_sha256" else k for k in differ)
            raise CaseError(
                path,
                "--out",
                f"holds another sweep (it differs in: {what})",
                "the same arguments to resume it, another --out, or --restart to discard it",
            )
    elif parts.is_dir() and any(parts.glob("*.parquet")):
        raise CaseError(
            parts, "--out", "holds results of a sweep without its manifest", "--restart"
        )
    parts.mkdir(parents=True, exist_ok=True)
    _update_manifest(out, manifest, "running", None, None)


def _update_manifest(
    out: Path, manifest: dict[str, Any], status: str, done: int | None, failed: int | None
) -> None:
    from backsim.io import atomic_write

    data = dict(manifest, status=status, updated=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
    if done is not None:
        data.update(done=done, failed=failed)
    text = json.dumps(data, indent=2) + "\n"
    atomic_write(out / MANIFEST, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _finished(parts: Path) -> dict[str, bool]:
    """Variant id -> ok, for the variants of the part files in ``parts``."""
    import pyarrow.parquet as pq

    done: dict[str, bool] = {}
    for p in sorted(parts.glob("part-*.parquet")) if parts.is_dir() else ():
        try:
            t = pq.read_table(p, columns=["variant_id", "ok"])
        except Exception:  # an unreadable part: set it aside, its variants run again
            p.rename(p.with_suffix(".corrupt"))
            continue
        for vid, ok in zip(t.column("variant_id").to_pylist(), t.column("ok").to_pylist()):
            done.setdefault(vid, bool(ok))
    return done


def _write_part(parts: Path, outcome: ChunkOutcome) -> Path:
    import pandas as pd

    from backsim.io import atomic_write

    rows = outcome.rows
    ids = "\n".join(r["variant_id"] for r in rows)
    digest = hashlib.sha256(ids.encode()).hexdigest()[:8]
    name = f"part-{rows[0]['index']:06d}-{len(rows):04d}-{digest}.parquet"
    table = _arrow(pd.DataFrame(list(rows)), outcome.units)
    return atomic_write(parts / name, lambda tmp: _write_parquet(table, tmp))


def _write_parquet(table: Any, path: Path) -> None:
    import pyarrow.parquet as pq

    pq.write_table(table, path)


def _arrow(frame: Any, units: Mapping[str, str]) -> Any:
    """``frame`` as an Arrow table, the unit of each column in its field metadata."""
    import pyarrow as pa

    table = pa.Table.from_pandas(frame, preserve_index=False)
    fields = [
        f.with_metadata({"unit": units[f.name]}) if units.get(f.name) else f for f in table.schema
    ]
    return pa.Table.from_arrays(table.columns, schema=pa.schema(fields, table.schema.metadata))


def _units_of(path: Path) -> dict[str, str]:
    import pyarrow.parquet as pq

    out = {}
    for f in pq.read_schema(path):
        if f.metadata and b"unit" in f.metadata:
            out[f.name] = f.metadata[b"unit"].decode()
    return out


def _read_parts(out: Path) -> tuple[Any, dict[str, str]]:
    import pandas as pd

    files = sorted((out / PARTS).glob("part-*.parquet"))
    units: dict[str, str] = {}
    frames = []
    for p in files:
        units.update(_units_of(p))
        frames.append(pd.read_parquet(p))
    if not frames:
        return pd.DataFrame({c: [] for c in (*_HEAD, *_STATUS)}), units
    table = pd.concat(frames, ignore_index=True, sort=False)
    table = table.drop_duplicates("variant_id").sort_values("index", kind="stable")
    return table.reset_index(drop=True), units


def _consolidate(out: Path, ids: Sequence[str], design: Design) -> Any:
    """The parts as one table in ``out/sweep.parquet`` (atomically); returns it."""
    from backsim.io import atomic_write

    table, units = _read_parts(out)
    table = table[table["variant_id"].isin(set(ids))]
    first = [*_HEAD, *design.names, *_STATUS]
    rest = [c for c in table.columns if c not in first]
    table = table[[c for c in first if c in table.columns] + rest].reset_index(drop=True)
    for col in ("ok", "feasible"):
        table[col] = table[col].astype(bool)
    # (Parts written before refused rows existed have no such column: none was refused.)
    table["refused"] = table["refused"].eq(True) if "refused" in table else False
    for col in ("index", "violations", "events", "warnings"):
        if col in table.columns:  # integers; null where a variant failed
            table[col] = table[col].astype("Int64")
    table["error"] = table["error"].fillna("").astype(str)
    arrow = _arrow(table, units)
    atomic_write(out / TABLE, lambda tmp: _write_parquet(arrow, tmp))
    return table


def _failed(table: Any) -> int:
    """Rows of ``table`` whose simulation failed: not ok, and not refused unrun."""
    failed = ~table["ok"].astype(bool)
    if "refused" in table:
        failed &= ~table["refused"].eq(True)
    return int(failed.sum())


def load_table(out: str | Path) -> Any:
    """The table of the sweep in ``out``: ``sweep.parquet`` if complete, else what the
    part files hold so far (a pandas DataFrame, one row per variant)."""
    import pandas as pd

    out = Path(out)
    if (out / TABLE).exists():
        return pd.read_parquet(out / TABLE)
    return _read_parts(out)[0]


# -- command line ----------------------------------------------------------------------


def register(subparsers: Any) -> None:
    """Add the ``sweep`` command to the ``backsim`` command line."""
    p = subparsers.add_parser(
        "sweep",
        help="simulate a case over a grid or a sample of parameter values",
        description="Vary parameters of a case around a base variant and run a backward "
        "simulation for each parameter set on the model built once per process. Results "
        "go to DIR/sweep.parts/ as they arrive and to DIR/sweep.parquet (one row per "
        "variant: parameters, energies per phase, losses, peaks, violations) at the end; "
        "DIR/sweep.json records the design. Ctrl-C or SIGTERM stops the sweep at once "
        "(exit code 130 or 143; the manifest then says interrupted); an interrupted "
        "sweep resumes when run again with the same arguments. The design may also come "
        "from a [study.sweep] table of the case file; arguments given here replace its "
        "entries.",
    )
    p.add_argument("case", type=Path, metavar="CASE", help="the case file (TOML)")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=LOW:HIGH[:N]",
        help="a parameter range, repeatable; values in the model's unit or with a unit "
        "(A_p=3cm^2:10cm^2:5); N: levels of a grid (ignored by lhs and sobol)",
    )
    p.add_argument("--samples", type=int, metavar="N", help="number of samples (lhs, sobol)")
    p.add_argument(
        "--method",
        choices=METHODS,
        help="grid (full factorial, default) or a space-filling sample: lhs (Latin "
        "hypercube) or sobol (default with --samples: lhs)",
    )
    p.add_argument("--seed", type=int, help="seed of lhs and sobol (default 0)")
    p.add_argument("--variant", help="the base variant (default: the case's baseline)")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=int, metavar="N", help="processes (default: all cores; 1: no pool)"
    )
    where.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on a Dask cluster (tcp://host:8786)"
    )
    p.add_argument("--chunk", type=int, metavar="N", help="variants per task (default: auto)")
    p.add_argument(
        "--no-jit",
        action="store_true",
        help="interpret the model (default: compiled with gcc when there is one, cached)",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=60.0,
        metavar="S",
        help="time limit of one simulation in s, past it the variant fails (default 60; "
        "0: none; not on a Dask cluster)",
    )
    p.add_argument(
        "--restart", action="store_true", help="discard the results of an earlier sweep in DIR"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    from backsim.cli import add_out_option

    add_out_option(p)
    p.set_defaults(command=_command)


def design_from_args(case: Case, args: argparse.Namespace) -> Design:
    """The design of ``backsim sweep``: [study.sweep] of the case, replaced entry by
    entry by the command-line arguments."""
    for k, v in (("--samples", args.samples), ("--seed", args.seed), ("--chunk", args.chunk)):
        if v is not None and v < (0 if k == "--seed" else 1):
            raise CaseError(case.path, k, f"got {v}", "a positive integer")
    base = design_from_case(case) or Design(())
    ranges = tuple(parse_range(t, case) for t in args.param) or base.ranges
    if args.method is not None:
        method = args.method
    elif args.samples is not None and base.method == "grid":
        method = "lhs"
    else:
        method = base.method
    samples = args.samples if args.samples is not None else base.samples
    if method == "grid" and args.samples is None:
        samples = None
    seed = args.seed if args.seed is not None else base.seed
    return Design(ranges, method, samples, seed, args.variant or base.base)


def _command(args: argparse.Namespace) -> int:
    case = load_case(args.case)
    design = check_design(case, design_from_args(case, args))
    with _Notes():
        try:
            outcome = run_sweep(
                case,
                design,
                args.out,
                workers=args.workers,
                scheduler=args.scheduler,
                jit=False if args.no_jit else None,
                chunk_size=args.chunk,
                timeout_s=args.timeout if args.timeout > 0 else None,
                restart=args.restart,
                progress=not args.quiet,
            )
        except KeyboardInterrupt as err:  # Ctrl-C, SIGTERM (interrupts.Interrupted)
            done = len(_finished(args.out / PARTS))
            start = "\n" if sys.stderr.isatty() else ""  # after the progress bar's line
            print(
                f"{start}backsim: interrupted: {done} variants are kept in {args.out / PARTS}; "
                "run the same command again to resume",
                file=sys.stderr,
            )
            return interrupts.exit_code(err)
        except SweepInterrupted as err:
            print(f"backsim: error: {err}", file=sys.stderr)
            return 1
    _print_summary(case, outcome, sys.stdout)
    return 0


class _Notes:
    """Show each warning once, as a one-line note on stderr (context manager)."""

    def __enter__(self) -> None:
        self._catch = warnings.catch_warnings(record=True)
        self._caught = self._catch.__enter__()
        warnings.simplefilter("always")

    def __exit__(self, *exc: object) -> None:
        self._catch.__exit__(*exc)
        for text in dict.fromkeys(" ".join(str(w.message).split()) for w in self._caught):
            print(f"backsim: note: {text}", file=sys.stderr)


def _print_summary(case: Case, o: SweepOutcome, out: TextIO) -> None:
    d = o.design
    how = "grid" if d.method == "grid" else f"{d.method}, seed {d.seed}"
    t = o.table
    print(
        f"sweep of {case.title} ({case.path}): {len(t)} variants ({how}) over "
        f"{', '.join(d.names)}; base variant {d.base}",
        file=out,
    )
    print(
        f"this run: {o.evaluated} evaluated in {o.wall_s:.1f} s on {o.slots} "
        f"worker(s): {o.throughput:.2f} variants/s"
        + (f"; {o.resumed} were done before" if o.resumed else ""),
        file=out,
    )
    feasible = int(t["feasible"].sum())
    refused = f", refused {o.refused}" if o.refused else ""
    print(f"done {len(t)}, failed {o.failed}{refused}, feasible {feasible}", file=out)
    if o.refused:
        first = t.loc[t["refused"].eq(True), "error"].iloc[0]
        print(f"refused (not run, a parameter outside its domain), e.g.: {first}", file=out)
    best = o.best()
    if best is None:
        print("no feasible variant", file=out)
    else:
        values = ", ".join(f"{r.name} = {best[r.name]:.4g} {r.unit}" for r in d.ranges)
        print(
            f"best feasible by energy in: {best['variant_id']}: "
            f"{best['energy_in_J']:.1f} J; {values}",
            file=out,
        )
    print(f"wrote {o.out / TABLE}, {o.out / MANIFEST} and {o.out / PARTS}/", file=out)
