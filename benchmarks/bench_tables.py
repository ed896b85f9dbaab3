"""Build and run time of the servo case against the size of its duty-cycle table.

Run:  python benchmarks/bench_tables.py [--sizes 1e2,1e3,...] [--exact-max N] [--jit]

Prints figures; asserts nothing (timing depends on the machine). For each size n the
canonical position reference is sampled at n points (uniform in time, as a measurement
would be), written to a CSV file, and the case is pointed at it. Measured in one run:

- backsim: reading the CSV (``Table.from_csv``), loading the case file, building the
  inverse model (all compiler passes; interpreted, and with ``--jit`` compiled by gcc
  into a fresh cache), one backward simulation of the first variant; for the table as
  ``sampled`` (CasADi interpolant, no breakpoints: the default above 1000 points) and,
  up to ``--exact-max`` points, as ``exact`` (a breakpoint and a restart at every point:
  the default up to 1000 points, and the only behaviour before sampled tables);
- peers on the same table: ``pandas.read_csv`` of the same file; scipy's ``solve_ivp``
  (LSODA, same tolerances) of the case's 5th-order 20 Hz filter driven by
  ``numpy.interp`` of the table (the part of the case the table feeds); the cost of one
  table evaluation, ``numpy.interp`` on a scalar against the CasADi function of the
  sampled table (median of 2000 calls each).
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from backsim.library.filters import design_lowpass
from backsim.library.signals import Table
from backsim.studies.case import load_case
from backsim.studies.evaluate import build_simulator

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "examples" / "servo_hydraulic" / "case.toml"
#: The canonical case's position reference [s, m].
REFERENCE = np.array([[0.0, 0.0], [0.1, 0.0], [1.1, 0.23], [1.2, 0.23], [1.4875, 0.0], [1.6, 0.0]])
POINTS_LINE = re.compile(r"^points = \[\[0\.0, 0\.0\].*$", re.M)


def write_case(folder: Path, n: int, sampled: bool) -> Path:
    """The canonical case with its position reference sampled at ``n`` points in
    ``folder/ref.csv``, as a sampled or an exact table; returns the case file."""
    t = np.linspace(0.0, 1.6, n)
    csv = folder / "ref.csv"
    if not csv.exists():
        x = np.interp(t, REFERENCE[:, 0], REFERENCE[:, 1])
        np.savetxt(csv, np.column_stack([t, x]), delimiter=",", header="t [s],x [m]",
                   comments="", fmt="%.17g")  # fmt: skip
    source = (
        'csv = "ref.csv"\ntime_column = "t"\nvalue_column = "x"\n'
        f"sampled = {'true' if sampled else 'false'}"
    )
    text = POINTS_LINE.sub(source, CASE.read_text(), count=1)
    path = folder / f"case_{'sampled' if sampled else 'exact'}.toml"
    path.write_text(text)
    return path


def backsim_times(path: Path, jit: bool) -> dict[str, float]:
    """Seconds to read the CSV, load the case, build (and compile) and run one variant."""
    out: dict[str, float] = {}
    tic = time.perf_counter()
    Table.from_csv(path.parent / "ref.csv", "t", "x", sampled=True)
    out["read"] = time.perf_counter() - tic
    tic = time.perf_counter()
    case = load_case(path)
    out["load"] = time.perf_counter() - tic
    tic = time.perf_counter()
    sim = build_simulator(case, jit=False)  # the model with its signals, then compiled
    out["build"] = time.perf_counter() - tic
    if jit:
        with tempfile.TemporaryDirectory() as cache:
            old = os.environ.get("BACKSIM_CACHE_DIR")
            os.environ["BACKSIM_CACHE_DIR"] = cache  # a first build: gcc compiles the data
            try:
                tic = time.perf_counter()
                fast = build_simulator(case, jit=True)
                out["build_jit"] = time.perf_counter() - tic if fast.compiled_code else np.nan
            finally:
                if old is None:
                    del os.environ["BACKSIM_CACHE_DIR"]
                else:
                    os.environ["BACKSIM_CACHE_DIR"] = old
    res = sim.run(dict(case.variants[0].parameters))
    out["run"] = res.simulate_s
    out["E_in"] = float(res["E_in"][-1])
    return out


def peer_times(folder: Path, rtol: float, atol: float) -> dict[str, float]:
    """The peers on the same table: pandas reading it, scipy integrating the filter of
    numpy.interp of it, and the cost of one evaluation (numpy.interp and CasADi)."""
    out: dict[str, float] = {}
    tic = time.perf_counter()
    frame = pd.read_csv(folder / "ref.csv")
    out["pandas"] = time.perf_counter() - tic
    tt, xx = frame.iloc[:, 0].to_numpy(), frame.iloc[:, 1].to_numpy()
    design = design_lowpass("CriticalDamping", 5, 20.0)
    w = [sec.w for sec in design.sections]  # five first-order sections

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        u = np.interp(t, tt, xx)
        inputs = np.concatenate([[u], y[:-1]])
        return np.asarray(w) * (inputs - y)

    tic = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, 1.6), np.zeros(5), method="LSODA", rtol=rtol, atol=atol)
    out["scipy"] = time.perf_counter() - tic
    out["scipy_ok"] = float(sol.success)
    q = np.random.default_rng(0).uniform(0.0, 1.6, 2000)
    calls = []
    for v in q:
        tic = time.perf_counter()
        np.interp(v, tt, xx)
        calls.append(time.perf_counter() - tic)
    out["eval_numpy"] = statistics.median(calls)
    table = Table(tt, xx, sampled=True)
    s = ca.SX.sym("t")
    f = ca.Function("table", [s], [table.derivative(0, s, s, ca.SX(0, 1))])
    calls = []
    for v in q:
        tic = time.perf_counter()
        f(v)
        calls.append(time.perf_counter() - tic)
    out["eval_casadi"] = statistics.median(calls)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="1e2,1e3,1e4,1e5,1e6", help="table sizes (points)")
    p.add_argument("--exact-max", type=float, default=1e3, help="largest size also run as exact")
    p.add_argument("--jit", action="store_true", help="also time the first compiled build")
    args = p.parse_args()
    sizes = [int(float(s)) for s in args.sizes.split(",")]
    warnings.simplefilter("ignore")
    sim = load_case(CASE).simulation
    print(f"servo case {CASE.name}, position reference as a CSV table of n points")
    print(f"rtol {sim.rtol:g}, atol {sim.atol:g}; times in s; interpreted unless 'jit'")
    head = f"{'n':>9} {'table':<8} {'read':>6} {'load':>6} {'build':>6} {'run':>7}"
    head += f" {'jit build':>9}" if args.jit else ""
    head += f" {'E_in [J]':>12} | {'pandas':>6} {'scipy':>6} {'np.interp':>9} {'casadi':>7}"
    print(head + "  (peers; one evaluation in us)")
    for n in sizes:
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            modes = [True] + ([False] if n <= args.exact_max else [])
            peer: dict[str, float] | None = None
            for sampled in modes:
                b = backsim_times(write_case(folder, n, sampled), args.jit)
                if peer is None:
                    peer = peer_times(folder, sim.rtol, sim.atol)
                line = (
                    f"{n:>9,} {'sampled' if sampled else 'exact':<8} {b['read']:6.2f} "
                    f"{b['load']:6.2f} {b['build']:6.2f} {b['run']:7.2f}"
                )
                line += f" {b['build_jit']:9.2f}" if args.jit else ""
                line += f" {b['E_in']:12.4f} | "
                if sampled:  # the peers once per size
                    line += (
                        f"{peer['pandas']:6.2f} {peer['scipy']:6.2f} "
                        f"{peer['eval_numpy'] * 1e6:9.1f} {peer['eval_casadi'] * 1e6:7.1f}"
                    )
                print(line, flush=True)


if __name__ == "__main__":
    main()
