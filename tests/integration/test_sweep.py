"""Parameter sweeps: designs, one table, resume after interruption, processes and Dask.

The sweeps run on a copy of the canonical servo case with a 2 ms output step. The
200-variant sweep runs with jit (bitwise the same numbers as without, twice as fast) on
two worker processes; one of them is killed half way, and the sweep is run again.

The build of the model depends on the hash seed of the process (the order of the
unknowns of a torn loop), which changes results by up to ~1e-8 relative; worker
processes and the reference run therefore all get the hash seed that Dask gives its
workers (6640: distributed replaces an unset or zero PYTHONHASHSEED by it).
"""

from __future__ import annotations

import argparse
import importlib
import io
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pandas as pd
import pytest

from backsim.cli import sweep as sweep_command
from backsim.cli.progress import ProgressBar
from backsim.cli.sweep import design_from_args
from backsim.io import LOCK, OutputFolderError
from backsim.simulate.simulator import Simulator
from backsim.studies import simulators, sweep
from backsim.studies.case import CaseError, load_case
from backsim.studies.sweep import (
    Design,
    Progress,
    SweepInterrupted,
    design_from_case,
    load_table,
    parse_range,
    run_sweep,
)
from backsim.studies.sweep import study as sweep_study
from conftest import SERVO_CASE, invoke

CASE = SERVO_CASE
#: Ranges of the 200-variant sweep (the valve saturates in most, no run fails).
PARAMS = ("A_p=6cm^2:9cm^2", "alpha=0.5:1", "c_V=8.9e-8:1.8e-7")
N = 200
#: The hash seed of every process of these tests (the one Dask forces on its workers).
SEED = "6640"

pytestmark = pytest.mark.filterwarnings("ignore:.*is not differentiable where it switches")


def fast_copy(folder: Path, extra: str = "") -> Path:
    """The canonical case with a 2 ms output step (and ``extra`` TOML appended)."""
    text = CASE.read_text(encoding="utf-8").replace('output_step = "1 ms"', 'output_step = "2 ms"')
    assert 'output_step = "2 ms"' in text
    path = folder / "case.toml"
    path.write_text(text + extra, encoding="utf-8")
    return path


def part_rows(out: Path) -> list[str]:
    """Variant ids of every row of every part file."""
    ids: list[str] = []
    for p in sorted((out / sweep.PARTS).glob("part-*.parquet")):
        ids += pd.read_parquet(p, columns=["variant_id"])["variant_id"].tolist()
    return ids


@pytest.fixture(scope="module", autouse=True)
def same_hash_seed() -> Any:
    """PYTHONHASHSEED=SEED for every process started here (pool and Dask workers)."""
    old = os.environ.get("PYTHONHASHSEED")
    os.environ["PYTHONHASHSEED"] = SEED
    yield
    if old is None:
        del os.environ["PYTHONHASHSEED"]
    else:
        os.environ["PYTHONHASHSEED"] = old


#: Energies of variants by ``evaluate``, in a fresh process: argv = case, variant names.
EVALUATE = """
import json, sys, warnings
warnings.simplefilter("ignore")
from backsim.studies.case import load_case
from backsim.studies.evaluate import evaluate
study = evaluate(load_case(sys.argv[1]), sys.argv[2:])
print(json.dumps([
    {
        "energy_in_J": r.total.energy_in,
        "energy_mech_J": r.total.energy_out,
        "losses_total_J": r.total.losses_total,
        "loss_throttle_J": r.total.losses["throttle"],
        "working.energy_in_J": r.phases["working"].energy_in,
        "return.energy_in_J": r.phases["return"].energy_in,
        "max(x_V)": max(p.max for p in r.peaks if p.variable == "x_V"),
        "violations": len(r.violations),
    }
    for r in study.runs
]))
"""


@pytest.fixture(scope="module")
def case_path(tmp_path_factory: pytest.TempPathFactory, same_hash_seed: None) -> Path:
    return fast_copy(tmp_path_factory.mktemp("case"))


@pytest.fixture(scope="module")
def case(case_path: Path) -> Any:
    return load_case(case_path)


@pytest.fixture(scope="module")
def design(case: Any) -> Design:
    return Design(tuple(parse_range(p, case) for p in PARAMS), "lhs", N, seed=7)


@pytest.fixture(scope="module")
def big(case: Any, design: Design, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The 200-variant sweep on 2 processes: a worker killed after 100 variants, then
    the same sweep again."""
    out = tmp_path_factory.mktemp("big")
    killed: list[int] = []

    def kill_a_worker(p: Progress) -> None:
        if p.done >= N // 2 and not killed:
            child = multiprocessing.active_children()[0]
            killed.append(child.pid or 0)
            os.kill(child.pid or 0, signal.SIGKILL)

    tic = time.perf_counter()
    with pytest.raises(SweepInterrupted) as info:
        run_sweep(case, design, out, workers=2, jit=True, progress=kill_a_worker)
    first_s = time.perf_counter() - tic
    first = {"done": info.value.done, "ids": part_rows(out), "killed": killed, "wall_s": first_s}
    outcome = run_sweep(case, design, out, workers=2, jit=True)
    return {"out": out, "first": first, "outcome": outcome}


# -- a 200-variant sweep, interrupted and resumed --------------------------------------


@pytest.mark.slow
def test_the_200_variant_sweep_completes(big: dict[str, Any], design: Design) -> None:
    t = big["outcome"].table
    assert len(t) == N
    assert t["variant_id"].is_unique
    assert list(t["index"]) == list(range(N))
    assert t["ok"].all(), t.loc[~t["ok"], "error"].tolist()
    for name, r in zip(("A_p", "alpha", "c_V"), design.ranges, strict=True):
        assert t[name].between(r.low, r.high).all()
    for col in ("energy_in_J", "working.energy_in_J", "return.loss_throttle_J", "max(p_A)"):
        assert t[col].notna().all(), col
    assert {"excess(x_V upper)", "violations", "feasible", "simulate_s", "error"} <= set(t)
    # the table on disk is the one returned
    on_disk = pd.read_parquet(big["out"] / sweep.TABLE)
    pd.testing.assert_frame_equal(on_disk, t)
    assert t["worker"].nunique() >= 2  # two processes took part


@pytest.mark.slow
def test_the_interrupted_sweep_kept_what_was_done(big: dict[str, Any]) -> None:
    first = big["first"]
    assert first["killed"], "no worker was killed"
    assert N // 2 <= first["done"] < N
    assert len(first["ids"]) == first["done"] == len(set(first["ids"]))


@pytest.mark.slow
def test_the_resumed_sweep_ran_only_the_rest(big: dict[str, Any]) -> None:
    first, outcome = big["first"], big["outcome"]
    assert outcome.resumed == first["done"]
    assert outcome.evaluated == N - first["done"]
    ids = part_rows(big["out"])
    assert len(ids) == N == len(set(ids))  # each variant in one part: none ran twice
    assert set(first["ids"]) <= set(ids)


@pytest.mark.slow
def test_the_table_matches_evaluate_of_the_same_variants(
    big: dict[str, Any], case: Any, tmp_path: Path
) -> None:
    t = big["outcome"].table
    rows = t.iloc[[3, N // 2, N - 1]]
    base = case.variant("table1").parameters
    extra = ""
    for _, row in rows.iterrows():
        extra += f"\n[variants.s{row['index']}]\n"
        for name in ("A_p", "alpha", "c_V", "omega_V"):
            value = row[name] if name in row else base[name]
            extra += f"{name} = {float(value)!r}\n"
    copy = fast_copy(tmp_path, extra)
    names = [f"s{i}" for i in rows["index"]]
    done = subprocess.run(
        [sys.executable, "-c", EVALUATE, str(copy), *names],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "BACKSIM_JIT": "1"},  # the sweep ran compiled code (jit=True)
    )
    runs = json.loads(done.stdout)
    for (_, row), ref in zip(rows.iterrows(), runs, strict=True):
        for col, value in ref.items():
            assert row[col] == pytest.approx(value, rel=1e-9, abs=1e-12), col


@pytest.mark.slow
def test_dask_cluster_gives_the_same_results(
    big: dict[str, Any], case: Any, design: Design, tmp_path: Path
) -> None:
    """A real LocalCluster of 2 worker processes resumes a copy of the finished sweep
    with about 20 variants taken out, and gets the same rows."""
    distributed = pytest.importorskip("distributed")
    out = tmp_path / "dask"
    (out / sweep.PARTS).mkdir(parents=True)
    (out / sweep.MANIFEST).write_bytes((big["out"] / sweep.MANIFEST).read_bytes())
    removed: list[str] = []
    for p in sorted((big["out"] / sweep.PARTS).glob("part-*.parquet")):
        if len(removed) < 20:
            removed += pd.read_parquet(p, columns=["variant_id"])["variant_id"].tolist()
        else:
            (out / sweep.PARTS / p.name).write_bytes(p.read_bytes())
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        outcome = run_sweep(case, design, out, scheduler=cluster.scheduler_address, jit=True)
    assert outcome.evaluated == len(removed) >= 20
    t, ref = outcome.table, big["outcome"].table
    dask_rows = t["variant_id"].isin(removed)
    assert dask_rows.sum() == len(removed)
    assert set(t.loc[dask_rows, "worker"]).isdisjoint(set(ref["worker"]))
    skip = ["simulate_s", "worker"]
    pd.testing.assert_frame_equal(t.drop(columns=skip), ref.drop(columns=skip), check_exact=True)


# -- failures, time limits, runs counted -----------------------------------------------


def test_failing_variants_are_recorded_and_the_sweep_goes_on(case: Any, tmp_path: Path) -> None:
    # A negative area is outside its domain (A_p > 0): refused, not run. An overlapped
    # valve (x_o > 0) cannot give the flow the motion needs at the start: the run fails.
    grid = Design((parse_range("A_p=-7e-4:7.6e-4:2", case), parse_range("x_o=-0.01:0.01:2", case)))
    outcome = run_sweep(case, grid, tmp_path, workers=1, time_limit_s=30)
    t = outcome.table.set_index(["A_p", "x_o"])
    assert len(t) == 4
    assert t["ok"].sum() == 1 and outcome.failed == 1 and outcome.refused == 2
    for x_o in (-0.01, 0.01):
        row = t.loc[(-7e-4, x_o)]
        assert row["refused"] and "parameter 'A_p' of the model (piston area)" in row["error"]
        assert "it must be > 0 m^2" in row["error"]
    failure = t.loc[(7.6e-4, 0.01)]
    assert not failure["refused"] and "have no effect on" in failure["error"]
    good = t.loc[(7.6e-4, -0.01)]
    assert good["ok"] and not good["refused"] and good["error"] == ""
    assert good["energy_in_J"] > 0
    failed = t[~t["ok"]]
    assert failed["energy_in_J"].isna().all() and not failed["feasible"].any()
    assert failed["violations"].isna().all()
    assert (failed["error"].str.len() > 20).all()
    # sweep.json says what ran (conftest: BACKSIM_JIT=0, the interpreter).
    assert json.loads((tmp_path / "sweep.json").read_text())["compiled_code"] is False
    # Resumed, the progress counts the failure alone: a refused variant did not fail.
    seen: list[Progress] = []
    run_sweep(case, grid, tmp_path, workers=1, time_limit_s=30, progress=seen.append)
    assert (seen[0].done, seen[0].failed) == (4, 1)
    assert (tmp_path / sweep.LOG).exists()  # the solvers' messages went there


def test_a_variant_past_the_time_limit_fails_alone(
    case: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The simulator's clock is replaced: it runs 1000 s per reading during the runs with
    # a small area and stands still otherwise. No real time is waited for or measured,
    # so a busy machine cannot change the outcome.
    engine = importlib.import_module("backsim.simulate.run")
    clock = {"now": 0.0, "step": 0.0}

    def perf_counter() -> float:
        clock["now"] += clock["step"]
        return clock["now"]

    monkeypatch.setattr(engine, "_time", SimpleNamespace(perf_counter=perf_counter))
    real = Simulator.run

    def slow_for_small_areas(self: Simulator, parameters: Any = None, start: Any = None) -> Any:
        clock["step"] = 1000.0 if parameters["A_p"] < 7e-4 else 0.0
        return real(self, parameters, start)

    monkeypatch.setattr(Simulator, "run", slow_for_small_areas)
    grid = Design((parse_range("A_p=6e-4:8e-4:2", case),))
    t = run_sweep(case, grid, tmp_path, workers=1, time_limit_s=5.0).table
    assert list(t["ok"]) == [False, True]
    assert "time limit of 5 s" in t.loc[0, "error"]
    assert "--time-limit" in t.loc[0, "error"]


def test_in_process_resume_runs_each_variant_once(
    case: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from backsim.studies import evaluate as ev

    runs: list[float] = []
    builds: list[int] = []
    real_run, real_build = Simulator.run, ev.build_simulator

    def counted_run(self: Simulator, parameters: Any = None, start: Any = None) -> Any:
        runs.append(parameters["alpha"])
        return real_run(self, parameters, start)

    def counted_build(*args: Any, **kwargs: Any) -> Any:
        builds.append(1)
        return real_build(*args, **kwargs)

    monkeypatch.setattr(Simulator, "run", counted_run)
    monkeypatch.setattr(ev, "build_simulator", counted_build)
    monkeypatch.setattr(simulators, "_CACHE", {})
    grid = Design((parse_range("alpha=0.5:1:6", case),))

    class Stop(Exception):
        pass

    def stop(p: Progress) -> None:
        if p.evaluated:  # after the first chunk
            raise Stop

    with pytest.raises(Stop):
        run_sweep(case, grid, tmp_path, workers=1, chunk_size=2, progress=stop)
    assert len(runs) == 2
    assert len(load_table(tmp_path)) == 2
    outcome = run_sweep(case, grid, tmp_path, workers=1, chunk_size=2)
    assert len(runs) == 6 == len(set(runs))  # the 2 done before did not run again
    assert builds == [1]  # one build for both runs in this process
    assert outcome.resumed == 2 and outcome.evaluated == 4
    assert np.allclose(outcome.table["alpha"], np.linspace(0.5, 1.0, 6))


def test_one_sweep_at_a_time_in_a_folder(case: Any, tmp_path: Path) -> None:
    fcntl = pytest.importorskip("fcntl")
    grid = Design((parse_range("alpha=0.5:1:2", case),))
    with open(tmp_path / LOCK, "a+b") as f:  # another backsim command: a compare, a sweep
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        with pytest.raises(OutputFolderError, match="another backsim command"):
            run_sweep(case, grid, tmp_path, workers=1)
    assert not (tmp_path / sweep.MANIFEST).exists()


def test_ctrl_c_keeps_the_parts_and_says_how_to_resume(
    case_path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def interrupted(p: Progress) -> None:
        if p.evaluated:  # after the first chunk
            raise KeyboardInterrupt

    real = sweep_study.run_sweep
    monkeypatch.setattr(
        sweep_study, "run_sweep", lambda *a, **k: real(*a, **dict(k, progress=interrupted))
    )
    argv = ["sweep", str(case_path), "--param", "alpha=0.5:1:4", "--workers", "1"]
    code, _, stderr = invoke(*argv, "--chunk", "2", "--out", str(tmp_path))
    assert code == 130
    assert "interrupted: 2 variants are kept" in stderr and "again to resume" in stderr
    manifest = json.loads((tmp_path / sweep.MANIFEST).read_text(encoding="utf-8"))
    assert (manifest["status"], manifest["done"]) == ("interrupted", 2)


# -- designs ---------------------------------------------------------------------------


def test_ranges_take_units(case: Any) -> None:
    r = parse_range("A_p=3cm^2:10cm^2:5", case)
    assert (r.low, r.high, r.levels, r.unit) == (pytest.approx(3e-4), pytest.approx(1e-3), 5, "m^2")
    r = parse_range("x_o = -1 % : 1 %", case)
    assert (r.low, r.high, r.levels) == (pytest.approx(-0.01), pytest.approx(0.01), None)
    assert parse_range("p_S=150 bar:2.5e7:2", case).grid() == pytest.approx([1.5e7, 2.5e7])


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("A_p", "is not a parameter range"),
        ("A_p=1:2:x", "not an integer"),
        ("A_q=1e-4:2e-4:3", "did you mean A_p"),
        ("A_p=3 bar:5 bar:2", "dimension"),
        ("A_p=9e-4:6e-4:3", "low"),
        ("omega_V=10 Hz:20 Hz:2", "2*pi"),
    ],
)
def test_bad_ranges_are_refused_naming_the_argument(case: Any, text: str, says: str) -> None:
    with pytest.raises(CaseError, match="--param") as info:
        parse_range(text, case)
    assert says in str(info.value)


def test_designs_are_reproducible_and_fill_the_ranges(case: Any) -> None:
    ranges = tuple(parse_range(p, case) for p in ("A_p=6e-4:9e-4:3", "alpha=0.5:1:4"))
    grid = Design(ranges)
    pts = grid.points()
    assert pts.shape == (12, 2) and grid.size == 12
    assert pts[:4, 0] == pytest.approx([6e-4] * 4)  # the first parameter varies slowest
    assert pts[:4, 1] == pytest.approx([0.5, 2 / 3, 5 / 6, 1.0])
    lhs = Design(ranges, "lhs", 16, seed=3)
    a, b = lhs.points(), lhs.points()
    assert np.array_equal(a, b)
    assert not np.array_equal(a, Design(ranges, "lhs", 16, seed=4).points())
    for j, r in enumerate(ranges):  # a Latin hypercube: one point in each of 16 bins
        bins = np.floor((a[:, j] - r.low) / (r.high - r.low) * 16).astype(int)
        assert sorted(bins) == list(range(16))
    sob = Design(ranges, "sobol", 10, seed=3).points()
    assert sob.shape == (10, 2)
    assert np.array_equal(sob, Design(ranges, "sobol", 10, seed=3).points())
    ids = [v.id for v in lhs.variants()]
    assert ids == [v.id for v in lhs.variants()] and len(set(ids)) == 16
    assert ids[0].startswith("000000-")


def test_a_case_file_can_hold_the_study(tmp_path: Path) -> None:
    extra = """
[study.sweep]
method = "sobol"
samples = 8
seed = 5
variant = "table2"
[study.sweep.parameters]
A_p = ["5 cm^2", "9 cm^2"]
alpha = [0.5, 1.0, 3]
c_V = { low = 8e-8, high = 2e-7, levels = 4 }
"""
    case = load_case(fast_copy(tmp_path, extra))  # the case file itself ignores [study]
    d = design_from_case(case)
    assert d is not None
    assert (d.method, d.samples, d.seed, d.base) == ("sobol", 8, 5, "table2")
    assert d.names == ("A_p", "alpha", "c_V")
    assert d.ranges[0].low == pytest.approx(5e-4) and d.ranges[2].levels == 4

    def args(*argv: str) -> argparse.Namespace:
        p = argparse.ArgumentParser()
        sweep_command.register(p.add_subparsers())
        return p.parse_args(["sweep", str(case.path), *argv])

    assert design_from_args(case, args()) == d
    over = design_from_args(case, args("--param", "m=40:60:3", "--method", "grid"))
    assert (over.method, over.samples, over.names) == ("grid", None, ("m",))
    assert design_from_args(case, args("--samples", "16")).samples == 16

    bad = load_case(fast_copy(tmp_path, "\n[study.sweep]\nsampels = 8\n"))
    with pytest.raises(CaseError, match=r"study\.sweep\.sampels.*did you mean samples"):
        design_from_case(bad)


def test_progress_bar_draws_in_place_on_a_terminal_and_prints_lines_elsewhere() -> None:
    log = io.StringIO()
    bar = ProgressBar(log, interval_s=3600)
    p = Progress(total=10, done=4, failed=1, resumed=2, elapsed_s=2.0)
    bar.update(p)
    bar.update(p)  # within the interval: nothing
    bar.update(Progress(10, 10, 1, 2, 4.0, final=True))
    lines = log.getvalue().splitlines()
    assert len(lines) == 2 and "\r" not in log.getvalue()
    assert "4/10 done, 1 failed, 1.00/s, 0:06 left" in lines[0]
    assert "10/10 done" in lines[1]

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty = Terminal()
    bar = ProgressBar(tty)
    bar.update(p)
    bar.update(Progress(10, 10, 1, 2, 4.0, final=True))
    assert tty.getvalue().startswith("\r") and tty.getvalue().endswith("\n")
    assert tty.getvalue().count("\n") == 1


# -- command line ----------------------------------------------------------------------


def test_cli_sweep_writes_the_files(case_path: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    code, stdout, _ = invoke(
        "sweep", str(case_path), "--param", "A_p=6e-4:8e-4:3", "--workers", "1", "--out", str(out)
    )
    assert code == 0
    for name in (sweep.TABLE, sweep.MANIFEST, sweep.PARTS):
        assert (out / name).exists(), name
    t = pd.read_parquet(out / sweep.TABLE)
    assert list(t["A_p"]) == pytest.approx([6e-4, 7e-4, 8e-4])
    assert "3 variants (grid) over A_p" in stdout and "variants/s" in stdout
    assert "done 3, failed 0" in stdout

    code, _, stderr = invoke(
        "sweep", str(case_path), "--param", "A_p=6e-4:8e-4:4", "--workers", "1", "--out", str(out)
    )
    assert code == 2
    assert "holds another sweep" in stderr and "--restart" in stderr
    code, stdout, _ = invoke(
        "sweep", str(case_path), "--param", "A_p=6e-4:8e-4:3", "--workers", "1", "--out", str(out)
    )
    assert code == 0 and "0 evaluated" in stdout and "3 were done before" in stdout


@pytest.mark.parametrize(
    ("argv", "names"),
    [
        (["--param", "A_p=abc"], "--param"),
        (["--param", "A_p=3 bar:5 bar:2"], "--param"),
        (["--param", "A_p=6e-4:8e-4"], "--param"),  # a grid needs levels
        (["--param", "A_p=6e-4:8e-4", "--method", "sobol"], "--samples"),
        (["--param", "A_p=6e-4:8e-4:3", "--variant", "table9"], "table9"),
    ],
)
def test_cli_bad_arguments_exit_2_naming_them(
    case_path: Path, tmp_path: Path, argv: list[str], names: str
) -> None:
    code, _, stderr = invoke("sweep", str(case_path), *argv, "--out", str(tmp_path))
    assert code == 2
    assert stderr.startswith("backsim: error:") and names in stderr
    assert not (tmp_path / sweep.MANIFEST).exists()


def test_cli_help_names_the_options() -> None:
    code, stdout, _ = invoke("sweep", "--help")
    assert code == 0
    options = ("--param", "--samples", "--method", "--workers", "--scheduler", "--no-jit")
    for option in (*options, "--time-limit", "--quiet", "--variant", "--out"):
        assert option in stdout
    assert "--timeout" not in stdout
