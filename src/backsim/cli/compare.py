"""``backsim compare CASE``: simulate every variant of a case and set them side by side.

Prints what ``backsim run`` prints (:mod:`backsim.cli.run`) for each variant, then the
comparison: the energy drawn per phase, the energies in total, the reduction of the
energy drawn against the baseline [%] and the count of limit violations, by variable.
The files are those of ``run`` for each variant plus ``comparison.png``.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, TextIO

from backsim.cli.options import add_case_argument, jit_choice
from backsim.cli.printing import table
from backsim.cli.run import add_study_options, energy_rows, print_header, print_variant, run_study
from backsim.formatting import fixed
from backsim.studies.case import load_case
from backsim.studies.evaluate import CompareOutcome

__all__ = ["command", "overrides", "print_comparison", "register"]


def register(subparsers: Any) -> None:
    """Add the ``compare`` command to ``subparsers`` (of the ``backsim`` parser)."""
    p = subparsers.add_parser(
        "compare",
        help="simulate all variants of a case side by side",
        description="Build the inverse model once, simulate every variant and print them "
        "side by side: energies, reduction against the baseline, violations. Writes the "
        "files of 'run' for each variant plus DIR/comparison.png.",
    )
    add_case_argument(p)
    p.add_argument(
        "--baseline",
        metavar="NAME",
        help="the variant the others are compared against (default: the case's "
        "[report] baseline, else its first variant)",
    )
    add_study_options(p)
    p.set_defaults(command=command)


def command(args: argparse.Namespace) -> int:
    """``backsim compare``: returns the exit code (0)."""
    case = load_case(args.case)

    def show(study: CompareOutcome) -> None:
        print_header(study, sys.stdout)
        for run in study.runs:
            print_variant(run, study.case, sys.stdout)
        print_comparison(study, sys.stdout)

    return run_study(case, args, show, overrides(args))


def overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The options of ``backsim compare`` as the overrides of the ``compare`` study
    (:class:`backsim.studies.compare.CompareStudy`): every variant, against
    ``--baseline`` (None: the case's), and ``--jit``."""
    return {"variants": None, "baseline": args.baseline, "jit": jit_choice(args)}


def print_comparison(study: CompareOutcome, out: TextIO) -> None:
    """The variants side by side: energy drawn per phase, the energies in total, the
    reduction against the baseline [%], the violations in all and by variable."""
    case = study.case
    base = study.baseline
    print(f"\n== comparison (baseline: {base.name}) ==", file=out)
    runs = study.runs
    unit = case.unit(case.report.energy_in)
    rows = []
    for p in case.phases:
        rows.append(
            [
                f"energy in, {p.label or p.name} [{unit}]",
                *(fixed(r.phases[p.name].energy_in) for r in runs),
            ]
        )
    rows += energy_rows(case, [r.total for r in runs])
    rows.append([f"reduction vs {base.name} [%]", *(fixed(study.reduction(r.name)) for r in runs)])
    rows.append(["violations", *(str(len(r.violations)) for r in runs)])
    for name in sorted({v.bound.variable for r in runs for v in r.violations}):
        rows.append(
            [f"  of {name}", *(str(sum(v.variable == name for v in r.violations)) for r in runs)]
        )
    print(table([["", *(r.name for r in runs)]], rows, "l" + "r" * len(runs)), file=out)
