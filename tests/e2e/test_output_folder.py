"""One output folder, one run: concurrent commands and killed runs leave it consistent.

A folder is *consistent* when its ``summary.json`` (the marker, written last) describes
exactly the time series beside it: the files recorded for the run are there, no staging
folder or temporary file is left, and the energy drawn in the summary is the final value
of the cumulated energy in each variant's CSV.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from backsim.io import OutputFolder
from conftest import SERVO_CASE

SERVO = SERVO_CASE
#: A hang guard for one command; no verdict depends on time.
GUARD_S = 300


def _backsim(*argv: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "backsim.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "BACKSIM_JIT": "0"},
    )


def _consistent(out: Path) -> dict[str, float]:
    """Check ``out`` as the module docstring says; returns energy_in per variant."""
    names = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert not any(n.startswith(".staging") or n.endswith(".tmp") for n in names), names
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    files = json.loads((out / ".backsim-files.json").read_text(encoding="utf-8"))["files"]
    assert set(files) <= names
    energies = {}
    for name, run in summary["variants"].items():
        frame = pd.read_csv(out / name / "timeseries.csv")
        column = next(c for c in frame.columns if c.startswith("E_in "))
        assert run["energy_in_J"] == pytest.approx(frame[column].iloc[-1], rel=1e-8)
        energies[name] = run["energy_in_J"]
    return energies


def _digest(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.name.startswith(".")
    }


@pytest.mark.slow
def test_two_concurrent_compares_into_one_folder(tmp_path: Path) -> None:
    out = tmp_path / "out"
    a = _backsim("compare", str(SERVO), "--no-figures", "--out", str(out))
    b = _backsim("compare", str(SERVO), "--no-figures", "--out", str(out))
    results = [(p.wait(GUARD_S), *p.communicate()) for p in (a, b)]
    codes = sorted(r[0] for r in results)
    assert codes in ([0, 0], [0, 2]), results
    for code, _, err in results:
        assert "Traceback" not in err
        if code == 2:
            assert "another backsim command" in err and "--out" in err
    energies = _consistent(out)
    assert set(energies) == {"table1", "table2"}


@pytest.mark.slow
def test_a_run_killed_midway_leaves_the_previous_result(tmp_path: Path) -> None:
    out = tmp_path / "out"
    first = _backsim("run", str(SERVO), "--no-figures", "--out", str(out))
    assert first.wait(GUARD_S) == 0, first.communicate()
    before = _digest(out)
    second = _backsim("compare", str(SERVO), "--no-figures", "--out", str(out))
    # Kill it once it holds the folder (its staging folder exists), before it is done.
    deadline = time.monotonic() + GUARD_S
    while not any(p.name.startswith(".staging") for p in out.iterdir()):
        assert second.poll() is None, second.communicate()
        assert time.monotonic() < deadline, "the second run never started writing"
        time.sleep(0.02)
    second.send_signal(signal.SIGKILL)
    second.wait(GUARD_S)
    second.communicate()
    assert _digest(out) == before  # the old summary with its own time series, untouched
    # The next command cleans what the killed one left and writes a consistent folder.
    third = _backsim("compare", str(SERVO), "--no-figures", "--out", str(out))
    assert third.wait(GUARD_S) == 0, third.communicate()
    assert set(_consistent(out)) == {"table1", "table2"}


def test_a_commit_replaces_the_previous_run_as_a_whole(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with OutputFolder(out, marker="summary.json") as f:
        f.write_text("a/timeseries.csv", "1")
        f.write_text("b/timeseries.csv", "1")
        f.write_text("summary.json", "{}")
        f.commit()
    with OutputFolder(out, marker="summary.json") as f:
        f.write_text("a/timeseries.csv", "2")
        # Before the commit the folder still holds the first run only.
        assert (out / "b" / "timeseries.csv").read_text() == "1"
        f.write_text("summary.json", "{}")
        f.commit()
    assert (out / "a" / "timeseries.csv").read_text() == "2"
    assert not (out / "b").exists()  # the first run's file that the second did not write
    # A command that fails before its commit leaves the folder as it was.
    with pytest.raises(RuntimeError), OutputFolder(out, marker="summary.json") as f:
        f.write_text("a/timeseries.csv", "3")
        raise RuntimeError("simulation failed")
    assert (out / "a" / "timeseries.csv").read_text() == "2"
    assert not [p for p in out.iterdir() if p.name.startswith(".staging")]
