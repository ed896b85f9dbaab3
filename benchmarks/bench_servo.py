"""Build and backward-simulation time of the canonical servo-hydraulic case.

Run:  python benchmarks/bench_servo.py [CASE]
Prints figures; asserts nothing (timing depends on the machine). Measures

- loading the case file (parsing, unit checks, describing the model),
- building the inverse model (all compiler passes, integrators),
- one backward simulation per variant,
- repeated runs with other parameter values on the same build (20 piston areas between
  the two designs): runs per second without any symbolic work.
"""

from __future__ import annotations

import inspect
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from backsim.simulate import Simulator, build
from backsim.simulate.errors import SimulationError
from backsim.studies.case import Case, load_case
from backsim.studies.evaluate import analyse, build_simulator

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "examples" / "servo_hydraulic" / "case.toml"


def main(path: Path = CASE) -> None:
    warnings.simplefilter("ignore")
    tic = time.perf_counter()
    case = load_case(path)
    load_s = time.perf_counter() - tic

    builds = []
    for _ in range(3):
        sim = build_simulator(case)
        builds.append(sim.build_s)  # type: ignore[attr-defined]
    print(f"case {path.name}: model {case.model.name}, {len(case.variants)} variants")
    print(f"  load case file        {load_s * 1e3:8.1f} ms")
    print(f"  build inverse model   {statistics.median(builds) * 1e3:8.1f} ms (median of 3)")

    for v in case.variants:
        times = []
        for _ in range(3):
            res = sim.run(dict(v.parameters))
            times.append(res.simulate_s)
        run = analyse(case, v, res)
        print(
            f"  simulate {v.name:<12} {statistics.median(times) * 1e3:8.1f} ms (median of 3), "
            f"{len(res.time)} output points, {len(res.events)} events, "
            f"E_in = {run.total.energy_in:.1f} J"
        )

    base = dict(case.baseline.parameters)
    areas = np.linspace(6.08e-4, 7.6e-4, 20)
    sweep(sim, case, base, areas, "")
    if "jit" in inspect.signature(build).parameters:
        tic = time.perf_counter()
        try:
            fast = build_simulator(case, jit=True)
        except Exception as err:  # no C compiler, for instance: report and go on
            print(f"  JIT build failed: {type(err).__name__}: {err}")
            return
        print(f"  build with JIT        {(time.perf_counter() - tic) * 1e3:8.1f} ms")
        sweep(fast, case, base, areas, " (JIT)")


def sweep(sim: Simulator, case: Case, base: dict[str, float], areas: np.ndarray, tag: str) -> None:
    """Run ``sim`` once per piston area in ``areas`` and print runs per second."""
    tic = time.perf_counter()
    energies, failed = [], []
    for a in areas:
        try:
            res = sim.run({**base, "A_p": float(a)})
        except SimulationError as err:
            failed.append(f"A_p = {a:.4g} m^2: {err}")
            continue
        energies.append(res[case.report.energy_in][-1])
    wall = time.perf_counter() - tic
    span = f"E_in from {min(energies):.0f} to {max(energies):.0f} J" if energies else "no result"
    print(
        f"  {len(areas)} runs varying A_p{tag}  {wall:8.2f} s total, "
        f"{len(areas) / wall:.2f} runs/s ({span}; {len(failed)} failed)"
    )
    for text in failed:
        print(f"    failed: {text}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else CASE)
