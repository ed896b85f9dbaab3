"""Interrupts: SIGINT (Ctrl-C) and SIGTERM stop a command at once, losing nothing finished.

The ``backsim`` command runs inside :func:`handling`: there a signal raises
:class:`Interrupted` (a :class:`KeyboardInterrupt`, so no ``except Exception`` swallows
it) in the main thread, and the command writes what is finished and exits with
128 + the signal's number (130 for SIGINT, 143 for SIGTERM).

Code that calls back from C into Python (the integrator's residual and root functions)
would turn an exception raised there into a failed call and go on: such code runs in a
:func:`deferred` block, where a signal only sets a flag and :func:`check`, called at safe
points (each pass of the integration loop: one call of the integrator, 200 output points
at most), raises. A second signal while the first is
being handled ends the process at once (``os._exit``), without writing more.

Worker processes of a pool die with the process that started them, however it ends
(:func:`become_worker`, :func:`die_with_parent`); they ignore Ctrl-C, which a terminal
sends to every process of the command, from their first instruction on
(:func:`starting_workers`); :func:`stop_pool` stops a pool's workers without waiting for
their tasks. The module uses the standard library only: every layer may import it.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

__all__ = [
    "Interrupted",
    "as_interrupted",
    "become_worker",
    "check",
    "deferred",
    "die_with_parent",
    "exit_code",
    "guard_start",
    "handling",
    "received",
    "starting_workers",
    "stop_pool",
]

#: The signals that stop a command.
SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: How often a pool's worker checks that its parent is alive [s] (where the parent-death
#: signal of Linux is not there, or did not arrive).
PARENT_POLL_S = 0.2


class Interrupted(KeyboardInterrupt):
    """The command was stopped by signal ``signum`` (SIGINT or SIGTERM).

    A :class:`KeyboardInterrupt`: ``except Exception`` (the simulator's retries, a
    study's "a failed variant is a row" handlers) lets it through. ``partial``: the
    results up to the interrupt (a simulation's :class:`~backsim.simulate.result.Result`)
    or None; ``variant``: the name of the case variant that was running, where a study
    knows it (else None); ``finished``: what the study had finished before the stop (its
    per-variant runs, in order), for the caller to keep; ``kept``: what was kept, in
    words, for the one-line message of the command.
    """

    def __init__(
        self,
        signum: int,
        kept: str = "",
        *,
        partial: object = None,
        variant: str | None = None,
        finished: tuple[object, ...] = (),
    ) -> None:
        super().__init__(signum)
        self.signum = int(signum)
        self.kept = kept
        self.partial = partial
        self.variant: str | None = variant
        self.finished: tuple[object, ...] = finished

    @property
    def signal_name(self) -> str:
        """``"SIGINT"``, ``"SIGTERM"``, ..."""
        try:
            return signal.Signals(self.signum).name
        except ValueError:
            return f"signal {self.signum}"

    @property
    def exit_code(self) -> int:
        """128 + the signal's number, as a shell reports a process killed by it."""
        return 128 + self.signum

    def __str__(self) -> str:
        return f"interrupted by {self.signal_name}" + (f": {self.kept}" if self.kept else "")


def exit_code(err: BaseException) -> int:
    """The exit code of a command stopped by ``err`` (an :class:`Interrupted`, or a plain
    KeyboardInterrupt: 130)."""
    return err.exit_code if isinstance(err, Interrupted) else 128 + signal.SIGINT


def as_interrupted(err: BaseException, kept: str = "") -> Interrupted:
    """``err`` (an Interrupted or a plain KeyboardInterrupt) as an Interrupted that says
    what was ``kept`` (replacing what it said)."""
    if isinstance(err, Interrupted):
        err.kept = kept
        return err
    new = Interrupted(signal.SIGINT, kept)
    new.__cause__ = err
    return new


# -- the state of this process (signal handlers run in the main thread only) -----------


class _State:
    """Which signal arrived (None: none), whether :func:`handling` is active, and how
    deep the main thread is in :func:`deferred` blocks."""

    def __init__(self) -> None:
        self.received: int | None = None
        self.handling = False
        self.depth = 0


_STATE = _State()


def received() -> int | None:
    """The signal that arrived since :func:`handling` (or a :func:`deferred` block of a
    library caller) began, or None."""
    return _STATE.received


def check() -> None:
    """Raise :class:`Interrupted` if a signal has arrived (a safe point). Cheap: call it
    at every step of a long loop."""
    signum = _STATE.received
    if signum is not None:
        raise Interrupted(signum)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _handler(signum: int, frame: object) -> None:
    state = _STATE
    if state.received is not None:
        if state.handling:
            # The second signal: the user does not want to wait for the writing.
            name = signal.Signals(signum).name
            text = f"backsim: interrupted again ({name}): stopped at once\n"
            with contextlib.suppress(OSError):
                os.write(2, text.encode())
            os._exit(128 + state.received)
        raise Interrupted(signum)  # a library caller: as Python's own Ctrl-C would
    state.received = signum
    if state.depth == 0:
        raise Interrupted(signum)


@contextlib.contextmanager
def handling() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` meanwhile (at a safe point inside
    :func:`deferred` blocks); a second signal ends the process at once. The handlers
    before are restored at the end. Outside the main thread (signals go to the main
    thread only) nothing is installed."""
    state = _STATE
    if not _main_thread() or state.handling:
        yield
        return
    old = {s: signal.getsignal(s) for s in SIGNALS}
    state.received, state.handling = None, True
    try:
        for s in SIGNALS:
            signal.signal(s, _handler)
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        state.received, state.handling = None, False


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """A block where a signal does not raise where it lands, only at the next
    :func:`check` (or at the end of the block): for code that C calls back into, which
    would take the exception for a failed call.

    Under :func:`handling` (the command line) this is all. A library caller in the main
    thread whose Ctrl-C is Python's default gets the same for SIGINT during the block:
    :class:`Interrupted` at the next check instead of a KeyboardInterrupt lost in a
    callback. Where SIGINT is ignored (a pool's worker) or handled otherwise, it stays so.
    """
    state = _STATE
    if not _main_thread():
        yield
        return
    own = (
        not state.handling
        and state.depth == 0
        and signal.getsignal(signal.SIGINT) is signal.default_int_handler
    )
    if own:
        state.received = None
        signal.signal(signal.SIGINT, _handler)
    state.depth += 1
    try:
        yield
    finally:
        state.depth -= 1
        if own:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            pending, state.received = state.received, None
    if own:
        if pending is not None:
            raise Interrupted(pending)
    elif state.depth == 0:
        check()  # a signal after the last check of the block


# -- processes -------------------------------------------------------------------------


@contextlib.contextmanager
def starting_workers() -> Iterator[None]:
    """Start a pool's worker processes in this block: SIGINT is blocked in this thread
    meanwhile, so that processes started here begin with it blocked (a Ctrl-C while a
    worker imports would end in its traceback) until :func:`become_worker` ignores it.
    This process does not lose a Ctrl-C: another thread takes it at once, or it is
    delivered at the end of the block."""
    if not hasattr(signal, "pthread_sigmask"):  # not POSIX
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        if signal.SIGINT not in old:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def become_worker(parent: int) -> None:
    """Make this process a pool's worker (call it first in the pool's initializer): it
    ends with the process ``parent`` (pid), however that ends (:func:`die_with_parent`),
    and ignores Ctrl-C: the parent stops the pool."""
    die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):  # blocked by starting_workers: ignored now
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


#: prctl(2) option: the signal this process gets when the thread that created it ends.
_PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int) -> None:
    """Make this process (a pool's worker) end when the process ``parent`` ends, however
    it ends (SIGKILL included): call it first in the worker's initializer.

    On Linux the kernel sends SIGKILL when the parent's thread that started this process
    ends (a pool starts its workers from the thread that submits, the main thread, which
    ends with the process). Everywhere, a daemon thread checks every
    :data:`PARENT_POLL_S` that the parent is still this process's parent and ends the
    process otherwise (it needs the GIL: a long C call delays it). With the workers gone,
    multiprocessing's resource tracker ends too (it ends when the last process holding
    its pipe has ended)."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the watch below still works
            pass
    if os.getppid() != parent:  # the parent ended before the signal was asked for
        os._exit(1)
    watch = threading.Thread(
        target=_watch_parent, args=(parent,), name="backsim-parent-watch", daemon=True
    )
    watch.start()


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(PARENT_POLL_S)
        if os.getppid() != parent:  # reparented: the parent has ended
            os._exit(1)


def stop_pool(pool: Any) -> None:
    """Stop a ``concurrent.futures.ProcessPoolExecutor`` now: its workers are terminated
    (their running tasks are lost), the tasks not started are cancelled, and the pool is
    shut down without waiting for any task."""
    # The executor keeps its worker processes in a private mapping: there is no public
    # way to stop a running task.
    procs = getattr(pool, "_processes", None) or {}
    for proc in list(procs.values()):
        with contextlib.suppress(OSError, ValueError, AttributeError):
            proc.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


# -- the console command's start ---------------------------------------------------------


def _stop_while_starting(signum: int, frame: object) -> None:
    """Before :func:`handling` takes over: nothing is open or written yet, so end at once
    with one line and the usual exit code (not an import's KeyboardInterrupt traceback)."""
    name = signal.Signals(signum).name
    with contextlib.suppress(OSError):
        os.write(
            2, f"backsim: interrupted by {name} while starting; nothing was written\n".encode()
        )
    os._exit(128 + signum)


def guard_start() -> bool:
    """Install :func:`_stop_while_starting` for SIGINT and SIGTERM if this process is the
    ``backsim`` command (``sys.argv[0]`` is the console script, or ``-m`` while ``python
    -m backsim.cli`` imports the package) and the signals have their default handling
    (a caller that ignores them, ``cmd &`` in a script, keeps that). Returns whether it
    did. Called once when backsim is imported; libraries importing backsim are left alone.
    """
    argv0 = os.path.basename(sys.argv[0]) if sys.argv else ""
    orig = list(getattr(sys, "orig_argv", []))
    module = orig[orig.index("-m") + 1] if "-m" in orig[:-1] else ""
    command = argv0 == "backsim" or (argv0 == "-m" and module.split(".")[0] == "backsim")
    if not command or not _main_thread():
        return False
    defaults = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}
    installed = False
    for signum, default in defaults.items():
        if signal.getsignal(signum) is default:
            signal.signal(signum, _stop_while_starting)
            installed = True
    return installed


guard_start()
