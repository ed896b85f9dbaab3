"""``backsim check CASE``: the structure of a case's inverse model, without simulating.

Prints the model's equations after index reduction, the states of the inverse model,
the freed inputs, how often each prescribed signal is differentiated against what its
source supplies (with its relative degree), the algebraic loops with their tearing
variables and the compile time of each pass. Nothing is written. The build's warnings
and each cancellation of highest derivatives found by the compiler are ``backsim:
note:`` lines on stderr (:func:`backsim.cli.printing.notes`), each once.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from backsim.cli.options import add_case_argument
from backsim.cli.printing import note, notes, table
from backsim.compiler import BuildError, compile_model
from backsim.studies.case import load_case
from backsim.studies.evaluate import name_case

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``check`` command to ``subparsers`` (of the ``backsim`` parser)."""
    p = subparsers.add_parser(
        "check",
        help="show the structure of the inverse model (no simulation)",
        description="Compile the case's inverse model and print its states, how often each "
        "prescribed signal is differentiated against what its source supplies, and the "
        "algebraic loops with their tearing variables. Nothing is simulated or written.",
    )
    add_case_argument(p)
    p.set_defaults(command=command)


def command(args: argparse.Namespace) -> int:
    """``backsim check``: returns the exit code (0)."""
    case = load_case(args.case)
    with notes():
        try:
            comp = compile_model(
                case.build_model(), init=case.simulation.init, t0=case.simulation.t_start
            )
        except BuildError as err:
            name_case(err, case)
            raise
    rep = comp.report()
    out = sys.stdout
    print(f"{case.title}  ({case.path})", file=out)
    print(
        f"model {case.model.name} ({case.model.target}): {rep['equations']} equations "
        f"after index reduction ({rep['original_equations']} original), "
        f"{len(rep['dummy_derivatives'])} dummy derivatives, {rep['blocks']} blocks; "
        f"compiled in {comp.build_s:.3f} s",
        file=out,
    )
    print(
        f"\nstates of the inverse model ({len(rep['states'])}): "
        f"{', '.join(rep['states']) or 'none'}",
        file=out,
    )
    print(f"freed inputs (computed): {', '.join(case.free) or 'none'}", file=out)
    rows = []
    for name, d in rep["differentiated"].items():
        supplied = d["supplied"]
        sup = "all" if supplied == math.inf else str(int(supplied))
        degree = "-" if d["relative_degree"] is None else str(d["relative_degree"])
        rows.append([name, str(d["times"]), degree, sup, d["source"]])
    print(
        "\nprescribed signals (relative degree: of a prescribed output, after conversions)",
        file=out,
    )
    header = [["variable", "differentiated", "relative degree", "supplied", "source"]]
    print(table(header, rows, "lrrrl"), file=out)
    for conv in comp.cancellations:
        note(conv.message)  # once, like the build's own notes
    loops = rep["loops"]
    print(f"\nalgebraic loops ({len(loops)})", file=out)
    if loops:
        rows = [
            [str(lp["size"]), ", ".join(lp["tears"]), ", ".join(lp["unknowns"])] for lp in loops
        ]
        print(table([["size", "tear variables", "unknowns"]], rows, "rll"), file=out)
    else:
        print("none: every block is solved explicitly", file=out)
    timings = ", ".join(f"{k} {v:.3f}" for k, v in rep["timings_s"].items())
    print(f"\ncompile time by pass [s]: {timings}", file=out)
    return 0
