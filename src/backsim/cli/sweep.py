"""``backsim sweep CASE``: simulate a case over a grid or a sample of parameter values.

The options replace the entries of the case's ``[study.sweep]`` table one by one; the
sweep itself is :mod:`backsim.studies.sweep`. The output on stdout: what was swept, how
fast, how many variants failed or were refused, the best feasible variant by energy
drawn and the files written. Ctrl-C or SIGTERM stops the sweep at once (exit code 130
or 143) with one line on stderr that says how many variants are kept; a worker that
died ends it with exit code 1. Either way the same command resumes it.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, TextIO

from backsim import interrupts
from backsim.cli.options import (
    add_case_argument,
    add_simulation_options,
    add_variant_option,
    add_workers_option,
    simulation_overrides,
)
from backsim.cli.printing import notes
from backsim.cli.progress import ProgressBar
from backsim.studies.case import Case, load_case
from backsim.studies.sweep import (
    MANIFEST,
    METHODS,
    PARTS,
    SWEEP,
    TABLE,
    Design,
    SweepInterrupted,
    SweepOutcome,
    read_design,
)

__all__ = ["command", "design_from_args", "overrides", "print_summary", "register"]


def register(subparsers: Any) -> None:
    """Add the ``sweep`` command to ``subparsers`` (of the ``backsim`` parser)."""
    p = subparsers.add_parser(
        "sweep",
        help="simulate a case over a grid or a sample of parameter values",
        description="Vary parameters of a case around a base variant and run a backward "
        "simulation for each parameter set on the model built once per process. Results "
        "go to DIR/sweep.parts/ as they arrive and to DIR/sweep.parquet (one row per "
        "variant: parameters, energies per phase, losses, peaks, violations) at the end; "
        "DIR/sweep.json records the design. Ctrl-C or SIGTERM stops the sweep at once "
        "(exit code 130 or 143; the manifest then says interrupted); an interrupted "
        "sweep resumes when run again with the same arguments. The design may also come "
        "from a [study.sweep] table of the case file; arguments given here replace its "
        "entries.",
    )
    add_case_argument(p)
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=LOW:HIGH[:N]",
        help="a parameter range, repeatable; LOW, HIGH in the model's unit or with a unit "
        "(A_p=3cm^2:10cm^2:5); N: levels of a grid, ignored by lhs and sobol (default: "
        "the ranges of [study.sweep])",
    )
    p.add_argument(
        "--samples",
        type=int,
        metavar="N",
        help="number of samples of lhs and sobol (default: [study.sweep] samples)",
    )
    p.add_argument(
        "--method",
        choices=METHODS,
        help="grid (full factorial) or a space-filling sample: lhs (Latin hypercube) or "
        "sobol (default: [study.sweep] method, else grid; with --samples: lhs)",
    )
    p.add_argument(
        "--seed",
        type=int,
        metavar="N",
        help="seed of lhs and sobol (default: [study.sweep] seed, else 0)",
    )
    add_variant_option(p, "the base variant, whose other parameters every variant keeps")
    where = p.add_mutually_exclusive_group()
    add_workers_option(where)
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a Dask cluster, e.g. tcp://host:8786 (default: processes here)",
    )
    p.add_argument(
        "--chunk",
        type=int,
        metavar="N",
        help="variants per task (default: about 4 tasks per worker, at most 8 variants)",
    )
    p.add_argument(
        "--restart",
        action="store_true",
        help="discard the results of an earlier sweep in DIR (default: resume it)",
    )
    add_simulation_options(p)
    p.set_defaults(command=command)


def overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The options of ``backsim sweep`` as the overrides of the sweep study
    (:class:`backsim.studies.sweep.SweepStudy`); None where an option is not given."""
    return {
        **simulation_overrides(args),
        "params": args.param,
        "method": args.method,
        "samples": args.samples,
        "seed": args.seed,
        "scheduler": args.scheduler,
        "chunk": args.chunk,
        "restart": args.restart,
    }


def design_from_args(case: Case, args: argparse.Namespace) -> Design:
    """The design of ``backsim sweep``: [study.sweep] of the case, replaced entry by
    entry by the command-line arguments (not yet checked against the case)."""
    return read_design(case, case.studies.get(SWEEP.name, {}), overrides(args))


def command(args: argparse.Namespace) -> int:
    """Run ``backsim sweep``; returns the exit code (0 done, 1 a worker died, 130/143
    stopped by a signal)."""
    case = load_case(args.case)
    bar = None if args.quiet else ProgressBar()
    with notes():
        try:
            outcome, _ = SWEEP.run(
                case, args.out, progress=None if bar is None else bar.update, **overrides(args)
            )
        except interrupts.Interrupted as err:  # Ctrl-C, SIGTERM: the study says what it kept
            if not err.kept:  # stopped before the sweep began: nothing to say but that
                raise
            start = "\n" if sys.stderr.isatty() else ""  # after the progress bar's line
            print(f"{start}backsim: interrupted: {err.kept}", file=sys.stderr)
            return err.exit_code
        except SweepInterrupted as err:
            print(f"backsim: error: {err}", file=sys.stderr)
            return 1
    print_summary(case, outcome, sys.stdout)
    return 0


def print_summary(case: Case, o: SweepOutcome, out: TextIO) -> None:
    """What a finished sweep prints: the design, this run's speed, the counts, the
    refused variants' first reason, the best feasible variant and the files."""
    d = o.design
    how = "grid" if d.method == "grid" else f"{d.method}, seed {d.seed}"
    t = o.table
    print(
        f"sweep of {case.title} ({case.path}): {len(t)} variants ({how}) over "
        f"{', '.join(d.names)}; base variant {d.base}",
        file=out,
    )
    print(
        f"this run: {o.evaluated} evaluated in {o.wall_s:.1f} s on {o.slots} "
        f"worker(s): {o.throughput:.2f} variants/s"
        + (f"; {o.resumed} were done before" if o.resumed else ""),
        file=out,
    )
    feasible = int(t["feasible"].sum())
    refused = f", refused {o.refused}" if o.refused else ""
    print(f"done {len(t)}, failed {o.failed}{refused}, feasible {feasible}", file=out)
    if o.refused:
        first = t.loc[t["refused"].eq(True), "error"].iloc[0]
        print(f"refused (not run, a parameter outside its domain), e.g.: {first}", file=out)
    best = o.best()
    if best is None:
        print("no feasible variant", file=out)
    else:
        values = ", ".join(f"{r.name} = {best[r.name]:.4g} {r.unit}" for r in d.ranges)
        print(
            f"best feasible by energy in: {best['variant_id']}: "
            f"{best['energy_in_J']:.1f} J; {values}",
            file=out,
        )
    print(f"wrote {o.out / TABLE}, {o.out / MANIFEST} and {o.out / PARTS}/", file=out)
