"""Re-run time of the electromechanical spindle cases, beside a hand-written scipy peer.

Run:  python benchmarks/bench_spindle.py [CASE ...]
(default: the three cases of examples/electromechanical_spindle)

Prints figures; asserts nothing (timing depends on the machine). Measured in one run,
for each case:

- loading the case file and building the inverse model (all compiler passes), the build
  with compiled code (gcc, the first time, in a fresh cache folder of this run; then from
  that on-disk cache);
- one backward simulation, interpreted and compiled (median of 5);
- the peer (``peer_spindle_scipy.py``): the same computation derived by hand, the filters
  integrated by scipy's DOP853 at rtol 1e-13 and the energies by Gauss-Legendre
  quadrature, peaks located (median of 3); with its energy drawn checked against
  backsim's at rtol = atol = 1e-11 (the two must agree to 1e-8).

The peer does not solve the same problem the same way: it integrates only the linear
reference filters and evaluates the drive in closed form, where backsim integrates the
whole index-reduced inverse model with its energy meters and events at P_el = 0. Its
time is what a hand derivation of this drive costs at run time, not a like-for-like
solver comparison.
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import peer_spindle_scipy as peer

from backsim.simulate import Simulator
from backsim.studies.case import load_case
from backsim.studies.evaluate import build_simulator

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "examples" / "electromechanical_spindle"
#: Case file -> the peer's variant.
CASES = {"case.toml": "dc", "inverter.toml": "dc_inverter", "pmsm.toml": "pmsm"}
#: Agreement required of the energy drawn, backsim at rtol = atol = TIGHT against the peer.
TIGHT, AGREE = 1e-11, 1e-8


def _median_run(sim: Simulator, parameters: dict[str, float], repeats: int = 5) -> tuple:  # type: ignore[type-arg]
    """The last result of ``repeats`` runs and the median simulation time [s]."""
    times, res = [], None
    for _ in range(repeats):
        res = sim.run(parameters)
        times.append(res.simulate_s)
    return res, statistics.median(times)


def _tight_energy(sim: Simulator, parameters: dict[str, float]) -> float:
    """E_drawn [J] of one run of ``sim``'s model at rtol = atol = TIGHT."""
    options = dataclasses.replace(sim.options, rtol=TIGHT, atol=TIGHT)
    return float(Simulator(sim.compilation, options).run(parameters)["E_drawn"][-1])


def bench(path: Path) -> None:
    """Print the build and re-run times of the case ``path`` and of its peer."""
    variant = CASES[path.name]
    tic = time.perf_counter()
    case = load_case(path)
    load_s = time.perf_counter() - tic
    plain = build_simulator(case, jit=False)
    tic = time.perf_counter()
    fast = build_simulator(case, jit=True)
    first_jit_s = time.perf_counter() - tic
    tic = time.perf_counter()
    fast = build_simulator(case, jit=True)
    cached_jit_s = time.perf_counter() - tic
    s = case.simulation
    print(
        f"case {path.name} ({variant}): rtol {s.rtol:g}, atol {s.atol:g}, "
        f"output step {s.output_step:g} s"
    )
    print(f"  load case file                   {load_s * 1e3:8.1f} ms")
    print(f"  build (interpreted)              {plain.build_s * 1e3:8.1f} ms")
    print(
        f"  build (compiled)                 {first_jit_s * 1e3:8.1f} ms first, "
        f"{cached_jit_s * 1e3:.1f} ms from the cache"
        + ("" if fast.compiled_code else f"  [{fast.jit_note}]")
    )
    p = dict(case.baseline.parameters)
    _res_i, t_i = _median_run(plain, p)
    res_c, t_c = _median_run(fast, p)
    refs = peer.filter_references()
    ref = peer.run(variant, refs=refs)
    peer_t = statistics.median(peer.run(variant)["wall_s"] for _ in range(3))
    e_peer = ref["energies"]["E_drawn"]
    e_tight = _tight_energy(fast, p)
    gap = abs(e_tight - e_peer) / abs(e_peer)
    print(f"  E_drawn backsim {res_c['E_drawn'][-1]:.4f} J, peer {e_peer:.4f} J")
    print(
        f"  re-run: interpreted {t_i * 1e3:7.1f} ms, compiled {t_c * 1e3:7.1f} ms, "
        f"peer (scipy DOP853 + quadrature) {peer_t * 1e3:7.1f} ms  ->  "
        f"{peer_t / t_i:.1f}x / {peer_t / t_c:.1f}x faster than the peer"
    )
    print(
        f"  at rtol = atol = {TIGHT:g}: backsim {e_tight:.7f} J, peer {e_peer:.7f} J, "
        f"relative difference {gap:.1e} ({'agree' if gap < AGREE else 'DISAGREE'} to "
        f"{AGREE:g})"
    )
    st = res_c.stats
    print(
        f"  {st.get('steps', '?')} steps, {st['residual_evaluations']} residuals, "
        f"{st['restarts']} restarts, {st['roots_located']} roots located, "
        f"{len(res_c.events)} events"
    )


def main(paths: list[Path]) -> None:
    warnings.simplefilter("ignore")
    # A fresh compiled-code cache, so that "first" is a build with gcc.
    os.environ["BACKSIM_CACHE_DIR"] = tempfile.mkdtemp(prefix="bench-spindle-")
    for path in paths or [FOLDER / name for name in CASES]:
        bench(path)


if __name__ == "__main__":
    main([Path(arg) for arg in sys.argv[1:]])
