"""Running simulations side by side: worker processes and their stderr.

What the studies that run many simulations (``sweep``, ``optimize``) share:

- :func:`default_workers`: the number of cores this process may use, the default of
  ``--workers``;
- :class:`WorkerPool`: a pool of worker processes that are *spawned* (not forked: the
  parent may hold threads and CasADi state), ignore Ctrl-C (the parent stops the pool)
  and end with the parent however it ends, SIGKILL included
  (:func:`backsim.interrupts.become_worker`). Each worker runs the study's initializer
  once, typically to build its simulator (CasADi functions cannot be pickled, so every
  process builds its own);
- :func:`stderr_to` / :func:`send_stderr_to`: what the solvers (SUNDIALS, from C) write
  on stderr goes to a log file instead of the terminal, for a block or for the rest of a
  worker's life.

The wall-clock guard of one simulation (``--time-limit``) is the simulator's own
``max_wall_s``, checked at every integrator call, the same for every study.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any

from backsim import interrupts

__all__ = [
    "WorkerPool",
    "default_workers",
    "send_stderr_to",
    "stderr_to",
]


def default_workers() -> int:
    """The number of cores this process may use (its CPU affinity on Linux), at least 1."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


# -- worker processes --------------------------------------------------------------------


def _start_worker(
    parent: int, initializer: Callable[..., object] | None, initargs: tuple[Any, ...]
) -> None:
    """The initializer of every worker of a :class:`WorkerPool`: first tie the worker to
    its ``parent`` (pid), then run the study's own ``initializer``."""
    interrupts.become_worker(parent)
    if initializer is not None:
        initializer(*initargs)


class WorkerPool:
    """A pool of ``workers`` spawned processes that end with this one.

    Parameters
    ----------
    workers
        The number of processes (at least 1).
    initializer, initargs
        Run once in each worker as it starts (a module-level function and picklable
        arguments), after the worker has been tied to this process.

    Submit with :meth:`submit_all` (the workers start as the tasks come, with Ctrl-C
    blocked meanwhile: see :func:`backsim.interrupts.starting_workers`). Use the pool as
    a context manager: a normal end waits for the tasks submitted; an exception (Ctrl-C,
    SIGTERM, a failed task) stops the workers at once, without waiting for their tasks
    (:meth:`close` with ``abort=True``).
    """

    def __init__(
        self,
        workers: int,
        initializer: Callable[..., object] | None = None,
        initargs: tuple[Any, ...] = (),
    ) -> None:
        self.workers = workers
        self.executor = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_start_worker,
            initargs=(os.getpid(), initializer, initargs),
        )

    def submit_all(
        self, function: Callable[..., Any], calls: Iterable[tuple[Any, ...]]
    ) -> list[Future[Any]]:
        """Submit ``function(*args)`` for each ``args`` of ``calls``; returns the futures,
        in the order of ``calls``. A worker that dies makes its future (and those of the
        tasks not finished) raise ``concurrent.futures.process.BrokenProcessPool``."""
        with interrupts.starting_workers():  # the pool starts its workers as tasks come
            return [self.executor.submit(function, *args) for args in calls]

    def close(self, abort: bool = False) -> None:
        """Release the workers: wait for the tasks submitted, or with ``abort`` stop the
        workers now (their running tasks are lost, the others cancelled)."""
        if abort:
            interrupts.stop_pool(self.executor)
        else:
            self.executor.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close(abort=exc_info[0] is not None)  # an exception: stop the workers now


# -- the solvers' stderr -------------------------------------------------------------------

#: The log that this process's C-level stderr goes to for good (a worker's), or None.
_STDERR_LOG: str | None = None


def send_stderr_to(log: str) -> None:
    """Send the C-level stderr of this process (file descriptor 2) to the file ``log``
    (appended) for the rest of its life: for a worker process, whose messages, the
    build's included, belong to the study's log. :func:`stderr_to` the same log is then
    a no-op."""
    global _STDERR_LOG
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(fd, 2)
    os.close(fd)
    _STDERR_LOG = log


@contextmanager
def stderr_to(log: str | None) -> Iterator[None]:
    """The C-level stderr of this process into the file ``log`` (appended) meanwhile;
    ``None``, or the log stderr already goes to (:func:`send_stderr_to`): unchanged."""
    if not log or log == _STDERR_LOG:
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
