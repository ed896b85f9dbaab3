"""Throughput of parameter sweeps of the canonical servo-hydraulic case.

Run:  python benchmarks/bench_sweep.py [CASE] [--samples N]
Prints figures; asserts nothing (timing depends on the machine and its load). A Latin
hypercube of N variants over the piston area, the area ratio and the valve gain, swept

- in this process (one core), without and with jit;
- on a pool of one process per core, without and with jit.

Each sweep starts from scratch in a fresh folder, so its wall time includes the builds
(one per process: about 0.15 s, or 2.5 s with jit) and, for the pool, starting the
processes. Printed: variants per second of wall time and the mean simulation time.
"""

from __future__ import annotations

import argparse
import tempfile
import warnings
from pathlib import Path

from backsim.studies.case import load_case
from backsim.studies.sweep import Design, default_workers, parse_range, run_sweep

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "examples" / "servo_hydraulic" / "case.toml"
PARAMS = ("A_p=6cm^2:9cm^2", "alpha=0.5:1", "c_V=8.9e-8:1.8e-7")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("case", nargs="?", type=Path, default=CASE)
    p.add_argument("--samples", type=int, default=32, help="variants per sweep (default 32)")
    args = p.parse_args()
    warnings.simplefilter("ignore")
    case = load_case(args.case)
    design = Design(tuple(parse_range(t, case) for t in PARAMS), "lhs", args.samples, seed=1)
    cores = default_workers()
    print(f"sweep of {case.path}: {args.samples} variants (lhs) over A_p, alpha, c_V")
    print(f"{'where':<22} {'jit':<4} {'wall [s]':>9} {'variants/s':>11} {'run [s]':>8} failed")
    for workers in (1, cores):
        for jit in (False, True):
            with tempfile.TemporaryDirectory() as out:
                o = run_sweep(case, design, out, workers=workers, jit=jit, progress=False)
            where = "this process" if workers == 1 else f"{workers} processes"
            print(
                f"{where:<22} {'yes' if jit else 'no':<4} {o.wall_s:9.2f} {o.throughput:11.2f} "
                f"{o.table['simulate_s'].mean():8.3f} {o.failed}"
            )


if __name__ == "__main__":  # the pool's processes are spawned: they import this file
    main()
