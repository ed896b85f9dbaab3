"""Where the chunks of a sweep run: this process, a pool of processes, or a Dask cluster.

Each :class:`Backend` takes the sweep's :class:`~backsim.studies.sweep.evaluate.Task`
and its chunks of variants and yields the outcome of each chunk as it finishes, in any
order; a chunk whose worker died is not yielded but counted in :attr:`Backend.lost`
(the sweep then stops, keeping what finished, and resumes when run again):

- :class:`InProcess`: one chunk after the other, here (``workers=1``);
- :class:`ProcessPool`: ``workers`` spawned processes that end with this one and build
  the simulator once each, in their initializer (:class:`backsim.studies.parallel.WorkerPool`);
- :class:`DaskCluster`: one task per chunk on a Dask distributed scheduler; its
  workers must import ``backsim`` and read the case file at the same path.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from backsim.studies.case import CaseError
from backsim.studies.parallel import WorkerPool, default_workers
from backsim.studies.sweep.design import SweepVariant
from backsim.studies.sweep.evaluate import ChunkOutcome, Task, init_worker, run_chunk

__all__ = [
    "Backend",
    "DaskCluster",
    "InProcess",
    "ProcessPool",
    "choose_backend",
    "split_chunks",
]

#: The most variants in one chunk chosen automatically (a chunk is the unit of loss:
#: a killed worker loses its chunk, and the unit of a part file).
MAX_AUTO_CHUNK = 8
#: Chunks per parallel slot chosen automatically (slots that finish early take more).
CHUNKS_PER_SLOT = 4


class Backend(ABC):
    """Runs chunks somewhere; ``slots``: how many at once; ``lost``: chunks whose
    worker died (known once :meth:`results` is exhausted)."""

    slots: int = 1
    lost: int = 0

    @abstractmethod
    def results(
        self, task: Task, chunks: Sequence[Sequence[SweepVariant]]
    ) -> Iterator[ChunkOutcome]:
        """The outcome of each chunk as it finishes."""

    @abstractmethod
    def close(self, abort: bool = False) -> None:
        """Release the workers at the end; ``abort``: stop what still runs, now."""


class InProcess(Backend):
    """The chunks one after the other, in this process."""

    def results(
        self, task: Task, chunks: Sequence[Sequence[SweepVariant]]
    ) -> Iterator[ChunkOutcome]:
        for chunk in chunks:
            yield run_chunk(task, chunk)

    def close(self, abort: bool = False) -> None:
        """Nothing to release: the simulator stays cached in this process."""


class ProcessPool(Backend):
    """``n`` spawned worker processes, each building the simulator once, right away."""

    def __init__(self, n: int, task: Task) -> None:
        self.slots = n
        self.pool = WorkerPool(n, init_worker, (task,))

    def results(
        self, task: Task, chunks: Sequence[Sequence[SweepVariant]]
    ) -> Iterator[ChunkOutcome]:
        pending: set[Future[ChunkOutcome]] = set(
            self.pool.submit_all(run_chunk, [(task, c) for c in chunks])
        )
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
        self.pool.close(abort=abort)


class DaskCluster(Backend):
    """A Dask distributed cluster: one task per chunk (``client.map``); each worker
    process builds the simulator on its first chunk and keeps it.

    ``scheduler``: the scheduler's address (``tcp://host:8786``), or a
    ``distributed.Client`` of the caller (left open at the end); ``path``: the case
    file, named in errors."""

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


def choose_backend(workers: int | None, scheduler: Any, task: Task, path: Path) -> Backend:
    """The backend for ``scheduler`` (a Dask scheduler) or ``workers`` processes
    (None: :func:`~backsim.studies.parallel.default_workers`; 1: this process). Raises
    a CaseError naming ``--workers`` for fewer than 1."""
    if scheduler is not None:
        return DaskCluster(scheduler, path)
    n = default_workers() if workers is None else workers
    if n < 1:
        raise CaseError(path, "--workers", f"got {n}", "at least 1")
    return InProcess() if n == 1 else ProcessPool(n, task)


def split_chunks(
    pending: Sequence[SweepVariant], size: int | None, slots: int
) -> list[tuple[SweepVariant, ...]]:
    """``pending`` in chunks of ``size`` variants (None: about :data:`CHUNKS_PER_SLOT`
    chunks per slot, at most :data:`MAX_AUTO_CHUNK` variants each)."""
    if size is None:
        per_chunk = math.ceil(len(pending) / (CHUNKS_PER_SLOT * max(1, slots)))
        size = max(1, min(MAX_AUTO_CHUNK, per_chunk))
    return [tuple(pending[i : i + size]) for i in range(0, len(pending), size)]
