"""The simulators of this process, each built once and kept for the runs after.

CasADi functions cannot be pickled, so every process that simulates designs (the
study's own, a pool's worker process, a Dask worker) builds its simulator itself, on
first use, and keeps it here: a Dask worker, which lives on across tasks and sweeps,
and an optimizer's worker, which runs several starts, reuse it for every later chunk or
start with the same key. The cache is a dict in this module because that is the one
place that outlives a task in every kind of worker; it holds :data:`CACHE_SIZE` entries
at most, the oldest dropped first.

A build's warnings are kept with it (:attr:`BuiltSimulator.notes`, each once, on one
line), for the study to hand up to the caller; a build that fails is kept too, and its
error raised again on every later use with the same key, so a worker does not rebuild
a case that cannot be built for each chunk.
"""

from __future__ import annotations

import threading
import warnings
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field

from backsim.simulate import Simulator
from backsim.simulate.limits import Aliases
from backsim.studies.case import Case

__all__ = ["CACHE_SIZE", "BuiltSimulator", "Note", "cached_simulator", "caught_notes"]

#: A warning as a study hands it up: its category and its message on one line.
Note = tuple[type[Warning], str]

#: The most simulators one process keeps.
CACHE_SIZE = 4


@dataclass(eq=False)
class BuiltSimulator:
    """A case with its simulator and the warnings of its build (``notes``); ``lock``:
    one run at a time (the threads of a Dask worker share a simulator)."""

    case: Case
    sim: Simulator
    notes: tuple[Note, ...]
    lock: threading.Lock = field(default_factory=threading.Lock)

    @property
    def build_s(self) -> float:
        """How long building took [s]."""
        return float(self.sim.build_s)

    @property
    def aliases(self) -> Aliases:
        """Names that stand for the same quantity (the simulator's)."""
        return self.sim.aliases

    def prescribed(self) -> frozenset[str]:
        """Preferred names of the variables the case's duty cycle prescribes."""
        return frozenset(self.aliases.preferred(s.variable)[0] for s in self.case.duty_cycle)


_CACHE: dict[Hashable, BuiltSimulator | Exception] = {}
_CACHE_LOCK = threading.Lock()


def caught_notes(caught: Sequence[warnings.WarningMessage]) -> tuple[Note, ...]:
    """Recorded warnings as notes: (category, message on one line), each once."""
    return tuple(dict.fromkeys((w.category, " ".join(str(w.message).split())) for w in caught))


def cached_simulator(key: Hashable, make: Callable[[], tuple[Case, Simulator]]) -> BuiltSimulator:
    """The simulator this process keeps under ``key`` (what it depends on: the case
    file, its contents, the build options), built by ``make()`` on first use, its
    warnings recorded as notes.

    Raises
    ------
    Exception
        What ``make()`` raised (a CaseError, BuildError, a failed jit compilation),
        the first time and on every later call with the same ``key``.
    """
    with _CACHE_LOCK:
        entry = _CACHE.get(key)
        if entry is None:
            try:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    case, sim = make()
                entry = BuiltSimulator(case, sim, caught_notes(caught))
            except Exception as err:  # kept: a worker reports it for each chunk it gets
                entry = err
            while len(_CACHE) >= CACHE_SIZE:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[key] = entry
    if isinstance(entry, Exception):
        raise entry
    return entry
