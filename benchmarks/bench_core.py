"""Build and simulation time of the paper's section 3 examples.

Run:  python benchmarks/bench_core.py
Prints figures; asserts nothing (timing depends on the machine).
"""

from __future__ import annotations

import importlib.util
import math
import statistics
import time
from pathlib import Path

import backsim as bs
from backsim.library.blocks import TransferFunction
from backsim.library.signals import Filter, Step

ROOT = Path(__file__).resolve().parents[1]


def _valve_rig():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("paper_valve", ROOT / "examples/paper_valve.py")
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return bs.Model(module.ValveRig()), 1.0


def _linear_inverse():  # type: ignore[no-untyped-def]
    ref = Filter(Step(1.0, start_time=0.5), order=2, f_cut=5 / (2 * math.pi), normalized=False)
    plant = TransferFunction("G", b=[1.0], a=[1.0, 2.0, 1.0])
    return bs.Model(plant).prescribe("y", ref), 4.0


def bench(label: str, make, repeats: int = 10) -> None:  # type: ignore[no-untyped-def]
    builds, runs = [], []
    for _ in range(3):
        model, t_end = make()
        tic = time.perf_counter()
        sim = bs.build(model, t_end, output_step=1e-3)
        builds.append(time.perf_counter() - tic)
    for _ in range(repeats):
        tic = time.perf_counter()
        sim.run()
        runs.append(time.perf_counter() - tic)
    run = statistics.median(runs)
    print(
        f"{label:<28} build {statistics.median(builds) * 1e3:7.1f} ms   "
        f"simulate {run * 1e3:7.1f} ms   {1 / run:7.1f} runs/s"
    )


if __name__ == "__main__":
    print("backsim core benchmarks (median of repeats)")
    bench("paper 3.1 valve inverse", _valve_rig)
    bench("paper 3.2 linear inverse", _linear_inverse)
