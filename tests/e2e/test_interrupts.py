"""Interrupts: SIGINT, SIGTERM and SIGKILL of ``compare``, ``sweep`` and ``optimize``.

Each command runs as a subprocess on a copy of the servo case, in a session of its own
(SIGINT goes to the whole process group, as a terminal's Ctrl-C does; SIGTERM and
SIGKILL to the command's process only). The signal is sent once the command is
demonstrably at work: a file it writes has appeared. Then the exit code is 130 / 143,
stderr holds one line saying what was kept and no traceback, every process the command
started (pool workers, multiprocessing's resource tracker; their pids are read from
/proc before the signal) ends, and what was finished is kept and reused: the sweep
resumes without running a variant twice, the optimization replays its journal.

No verdict depends on timing: the waits only guard against hangs (GUARD_S).
The first tests check :mod:`backsim.interrupts` itself, in this process.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from backsim import interrupts
from conftest import SERVO_CASE

if sys.platform == "win32":
    pytest.skip("POSIX signals and process groups", allow_module_level=True)

#: Every test here runs backsim commands as subprocesses and signals them: slow.
pytestmark = pytest.mark.slow

CASE = SERVO_CASE
#: Longest wait for anything (a hang guard, never a verdict) [s].
GUARD_S = 120.0
POLL_S = 0.02
#: Variants of the interrupted sweep (each takes about half a second on a worker).
#: Enough variants that the sweep is still running when the signal arrives, however fast
#: the machine (the signal follows the first finished part within a poll interval; at 8
#: variants a fast run had finished by then).
SWEEP_N = 32
SWEEP = ["--variant", "table2", "--param", f"alpha=0.5:1:{SWEEP_N}", "--chunk", "1", "--quiet"]
OPTIMIZE = [
    "--design", "A_p=5cm^2:8cm^2", "--design", "alpha=0.5:1", "--variant", "table2",
    "--starts", "2", "--max-evals", "8", "--no-jit", "--quiet",
]  # fmt: skip

linux_only = pytest.mark.skipif(
    not Path("/proc/self/stat").exists(), reason="finds processes through /proc (Linux)"
)


# -- the module itself -------------------------------------------------------------------


def _deliver() -> None:
    """Give a signal sent to this process the chance to run its Python handler (which
    may raise here)."""
    deadline = time.monotonic() + GUARD_S
    while interrupts.received() is None and time.monotonic() < deadline:
        time.sleep(0.001)


def test_in_a_deferred_block_a_signal_raises_at_the_next_check() -> None:
    with interrupts.handling():
        with pytest.raises(interrupts.Interrupted) as info:
            with interrupts.deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                _deliver()  # the handler only takes note
                assert interrupts.received() == signal.SIGTERM
                interrupts.check()
                pytest.fail("check() did not raise")
        assert info.value.signum == signal.SIGTERM and info.value.exit_code == 143
        assert isinstance(info.value, KeyboardInterrupt)  # no `except Exception` takes it
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # restored
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert interrupts.received() is None


def test_outside_a_deferred_block_a_signal_raises_at_once() -> None:
    with interrupts.handling(), pytest.raises(interrupts.Interrupted) as info:
        os.kill(os.getpid(), signal.SIGINT)
        _deliver()
    assert info.value.exit_code == 130 and "SIGINT" in str(info.value)


def test_a_signal_at_the_end_of_a_deferred_block_is_not_lost() -> None:
    with interrupts.handling(), pytest.raises(interrupts.Interrupted):
        with interrupts.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            _deliver()
        pytest.fail("the end of the block did not raise")


def test_a_library_caller_gets_ctrl_c_at_a_check_not_in_a_callback() -> None:
    # No handling(): Python's own Ctrl-C; a deferred block defers it all the same.
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with pytest.raises(interrupts.Interrupted) as info:
        with interrupts.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            _deliver()
            assert interrupts.received() == signal.SIGINT
    assert info.value.signum == signal.SIGINT
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert interrupts.received() is None


SECOND_SIGNAL = """
import os, signal, time
from backsim import interrupts
with interrupts.handling():
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)
    except interrupts.Interrupted:
        os.kill(os.getpid(), signal.SIGINT)  # while "writing what is finished"
        time.sleep(5)
print("not stopped")
"""


def test_a_second_signal_ends_the_process_at_once() -> None:
    done = subprocess.run(
        [sys.executable, "-c", SECOND_SIGNAL], capture_output=True, text=True, timeout=GUARD_S
    )
    assert done.returncode == 130
    assert "interrupted again (SIGINT): stopped at once" in done.stderr
    assert "not stopped" not in done.stdout and "Traceback" not in done.stderr


# -- processes ---------------------------------------------------------------------------


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of process ``pid`` from /proc, None if there is none."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    fields = text[text.rindex(")") + 2 :].split()  # after "pid (command) "
    return fields[0], int(fields[1])


def descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (children, their children, ...)."""
    parent: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            st = _stat(int(entry.name))
            if st is not None:
                parent[int(entry.name)] = st[1]
    found: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        kids = {c for c, pp in parent.items() if pp == p and c not in found}
        found |= kids
        todo.extend(kids)
    return found


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie has ended: only its exit status is left)."""
    st = _stat(pid)
    return st is not None and st[0] not in ("Z", "X")


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def wait_for(what: str, ready: Callable[[], bool], cmd: Command) -> None:
    """Poll until ``ready()``; fail if the command ends first or the guard runs out."""
    deadline = time.monotonic() + GUARD_S
    while not ready():
        if cmd.proc.poll() is not None:
            pytest.fail(f"the command ended (rc {cmd.proc.returncode}) before {what}:\n{cmd.err}")
        if time.monotonic() > deadline:
            pytest.fail(f"no {what} within {GUARD_S:g} s:\n{cmd.err}")
        time.sleep(POLL_S)


def wait_gone(pids: set[int]) -> set[int]:
    """Poll until every process of ``pids`` has ended; returns those still running when
    the guard ran out."""
    deadline = time.monotonic() + GUARD_S
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(POLL_S)
    return {p for p in pids if alive(p)}


class Command:
    """``python -m backsim.cli ARGV`` (or ``python SCRIPT ARGV``) in a session of its
    own, stdout and stderr into files (a pipe would stay open as long as any process
    holding it, an orphan included)."""

    def __init__(self, folder: Path, argv: list[str], script: Path | None = None) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self.stdout_path, self.stderr_path = folder / "stdout.txt", folder / "stderr.txt"
        head = [str(script)] if script is not None else ["-m", "backsim.cli"]
        with open(self.stdout_path, "wb") as out, open(self.stderr_path, "wb") as err:
            self.proc = subprocess.Popen(
                [sys.executable, *head, *argv],
                stdout=out,
                stderr=err,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
                cwd=folder,
            )
        self.seen: set[int] = set()

    @property
    def out(self) -> str:
        return self.stdout_path.read_text(encoding="utf-8", errors="replace")

    @property
    def err(self) -> str:
        return self.stderr_path.read_text(encoding="utf-8", errors="replace")

    def processes(self) -> set[int]:
        """The processes the command runs now (remembered for :meth:`cleanup`)."""
        found = descendants(self.proc.pid)
        self.seen |= found
        return found

    def send(self, sig: int) -> None:
        """SIGINT to the process group (as Ctrl-C in a terminal), others to the command."""
        if sig == signal.SIGINT:
            os.killpg(self.proc.pid, sig)
        else:
            os.kill(self.proc.pid, sig)

    def wait(self) -> int:
        try:
            return self.proc.wait(timeout=GUARD_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"the command did not end within {GUARD_S:g} s:\n{self.err}")

    def cleanup(self) -> None:
        """After a failed test: end what this command started, by pid."""
        for pid in [self.proc.pid, *self.seen]:
            if alive(pid):
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        try:
            self.proc.wait(timeout=GUARD_S)
        except subprocess.TimeoutExpired:
            pass


@pytest.fixture
def commands() -> Iterator[list[Command]]:
    started: list[Command] = []
    yield started
    for cmd in started:
        cmd.cleanup()


def servo_copy(folder: Path, output_step: str) -> Path:
    text = CASE.read_text(encoding="utf-8")
    assert 'output_step = "1 ms"' in text
    path = folder / "case.toml"
    path.write_text(text.replace('output_step = "1 ms"', f'output_step = "{output_step}"'))
    return path


def interrupt(cmd: Command, sig: int) -> tuple[int, set[int]]:
    """Send ``sig`` to the working command; its exit code and the processes it ran."""
    procs = cmd.processes()
    cmd.send(sig)
    rc = cmd.wait()
    left = wait_gone(procs)
    assert not left, "processes left running: " + "; ".join(f"{p}: {cmdline(p)}" for p in left)
    return rc, procs


def check_exit(cmd: Command, sig: int, rc: int, kept: str) -> None:
    """Exit code 128 + sig, one line on stderr saying what was ``kept``, no traceback."""
    err = cmd.err
    assert "Traceback" not in err, err
    if sig == signal.SIGKILL:
        assert rc == -signal.SIGKILL
        return
    assert rc == 128 + sig, err
    lines = [line for line in err.splitlines() if line.startswith("backsim: interrupted")]
    assert len(lines) == 1 and kept in lines[0], err


SIGNALS = pytest.mark.parametrize(
    "sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=["SIGINT", "SIGTERM", "SIGKILL"]
)


# -- compare -------------------------------------------------------------------------------

#: ``python WRAP MARKER ARGV``: the command line, with MARKER written when the first
#: simulation has its start values and integrates (a signal then lands in the
#: integration, mostly inside the integrator's callbacks).
WRAP = """
import sys
from pathlib import Path
from backsim.simulate import run
real = run.Run._start
def start(self, x_start):
    y = real(self, x_start)
    Path(sys.argv[1]).write_text("simulating")
    return y
run.Run._start = start
from backsim.cli import main
sys.exit(main(sys.argv[2:]))
"""


@linux_only
@SIGNALS
def test_compare_stops_at_once_keeping_the_partial_results(
    sig: int, tmp_path: Path, commands: list[Command]
) -> None:
    case = servo_copy(tmp_path, "0.02 ms")  # 80,000 output points: seconds per variant
    wrap = tmp_path / "wrap.py"
    wrap.write_text(WRAP)
    marker = tmp_path / "simulating"
    out = tmp_path / "out"
    argv = [str(marker), "compare", str(case), "--no-figures", "--out", str(out)]
    cmd = Command(tmp_path / "cmd", argv, script=wrap)
    commands.append(cmd)
    wait_for("the first simulation", marker.exists, cmd)
    rc, _ = interrupt(cmd, sig)
    check_exit(cmd, sig, rc, "the results of variant 'table1' up to t = ")
    assert not (out / "summary.json").exists()  # nothing claims to be a complete result
    assert not (out / "table1" / "timeseries.csv").exists()
    if sig != signal.SIGKILL:
        partial = pd.read_csv(out / "table1" / "partial_timeseries.csv")
        assert 0 < len(partial) < 80_001
        assert str(out / "table1" / "partial_timeseries.csv") in cmd.err


# -- sweep ---------------------------------------------------------------------------------


def start_with_workers(
    tmp_path: Path, commands: list[Command], argv: list[str], what: str, ready: Any
) -> tuple[Command, list[Any]]:
    """``backsim ARGV --workers 2`` started and waited for until ``ready()`` (``what``
    it waits for); returns the command and its worker processes."""
    cmd = Command(tmp_path / "first", [*argv, "--workers", "2"])
    commands.append(cmd)
    wait_for(what, ready, cmd)
    return cmd, [p for p in cmd.processes() if "spawn_main" in cmdline(p)]


def part_ids(out: Path) -> list[str]:
    ids: list[str] = []
    for p in sorted((out / "sweep.parts").glob("part-*.parquet")):
        ids += pd.read_parquet(p, columns=["variant_id"])["variant_id"].tolist()
    return ids


@linux_only
@SIGNALS
def test_sweep_stops_its_workers_and_resumes(
    sig: int, tmp_path: Path, commands: list[Command]
) -> None:
    case = servo_copy(tmp_path, "2 ms")
    out = tmp_path / "out"
    argv = ["sweep", str(case), *SWEEP, "--out", str(out)]
    cmd, workers = start_with_workers(
        tmp_path,
        commands,
        argv,
        "a finished variant",
        lambda: any((out / "sweep.parts").glob("part-*")),
    )
    assert len(workers) >= 2, [cmdline(p) for p in cmd.processes()]
    rc, procs = interrupt(cmd, sig)
    assert procs >= set(workers)
    check_exit(cmd, sig, rc, "variants are kept in")
    manifest = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    done = part_ids(out)
    assert 0 < len(done) < SWEEP_N
    if sig != signal.SIGKILL:
        assert manifest["status"] == "interrupted" and manifest["done"] == len(done)
    # The same command again (in one process, to be quick: the number of workers is not
    # part of a sweep's identity): the rest, none of the variants done before.
    again = Command(tmp_path / "again", [*argv, "--workers", "1"])
    commands.append(again)
    assert again.wait() == 0, again.err
    assert f"; {len(done)} were done before" in again.out
    ids = part_ids(out)
    assert len(ids) == len(set(ids)) == SWEEP_N
    manifest = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    assert manifest["status"] == "complete" and manifest["done"] == SWEEP_N
    assert len(pd.read_parquet(out / "sweep.parquet")) == SWEEP_N


# -- optimize ------------------------------------------------------------------------------


def journal(out: Path) -> list[dict[str, Any]]:
    """The lines of the optimization's journal that are whole."""
    rows = []
    path = out / "evaluations.jsonl"
    for line in path.read_text(encoding="utf-8").splitlines() if path.exists() else ():
        try:
            rows.append(json.loads(line))
        except ValueError:  # the last line, cut off by SIGKILL
            pass
    return rows


def designs(rows: list[dict[str, Any]]) -> list[tuple[tuple[str, float], ...]]:
    return [tuple(sorted(r["design"].items())) for r in rows]


@linux_only
@SIGNALS
def test_optimize_keeps_its_evaluations_and_reuses_them(
    sig: int, tmp_path: Path, commands: list[Command]
) -> None:
    case = servo_copy(tmp_path, "2 ms")
    out = tmp_path / "out"
    argv = ["optimize", str(case), *OPTIMIZE, "--out", str(out)]
    cmd, workers = start_with_workers(
        tmp_path, commands, argv, "a simulated design", lambda: bool(journal(out))
    )
    assert len(workers) == 2, [cmdline(p) for p in cmd.processes()]
    rc, _ = interrupt(cmd, sig)
    check_exit(cmd, sig, rc, "simulated designs are kept in")
    assert not (out / "optimum.json").exists()
    first = journal(out)
    assert first
    if sig == signal.SIGTERM:
        return  # the same way out as SIGINT's: the reuse is checked there
    if sig == signal.SIGKILL:  # as if killed in the middle of a line
        with open(out / "evaluations.jsonl", "a", encoding="utf-8") as f:
            f.write('{"problem": "')
    # The same command again (in one process: the journal does not depend on workers):
    # the designs simulated before are not simulated again.
    again = Command(tmp_path / "again", [*argv, "--workers", "1"])
    commands.append(again)
    assert again.wait() == 0, again.err
    added = journal(out)[len(first) :]
    assert not set(designs(added)) & set(designs(first))
    evaluated = len(pd.read_csv(out / "evaluations.csv"))
    assert evaluated >= len(first)
    optimum = json.loads((out / "optimum.json").read_text(encoding="utf-8"))
    assert optimum["evaluations"] == evaluated


_EARLY = (
    "import os, signal, sys, time\n"
    "if sys.argv[1:] == ['ignore']:\n"
    "    signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
    "import backsim\n"
    "os.kill(os.getpid(), signal.SIGINT)\n"
    "time.sleep(0.5)\n"
    "print('alive')\n"
)


@pytest.mark.parametrize(
    ("script", "args", "code", "words"),
    [
        ("backsim", [], 130, "interrupted by SIGINT while starting"),
        ("someone_elses_tool", [], None, "KeyboardInterrupt"),
        ("backsim", ["ignore"], 0, "alive"),
    ],
)
def test_a_signal_while_the_command_starts(
    tmp_path: Path, script: str, args: list[str], code: int | None, words: str
) -> None:
    # The console script's start (imports) is guarded; a library user importing
    # backsim keeps Python's behaviour, and a caller that ignores SIGINT keeps that.
    path = tmp_path / script
    path.write_text(_EARLY, encoding="utf-8")
    done = subprocess.run(
        [sys.executable, str(path), *args], capture_output=True, text=True, timeout=120
    )
    if code is None:
        assert done.returncode not in (0, 130) and words in done.stderr
    else:
        assert done.returncode == code, done.stderr
        assert words in done.stdout + done.stderr and "Traceback" not in done.stderr
