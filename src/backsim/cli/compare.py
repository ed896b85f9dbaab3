"""``backsim compare CASE [CASE ...]``: simulate every variant of a case and set them
side by side; with several cases, compare their architectures on one duty cycle.

One case: prints what ``backsim run`` prints (:mod:`backsim.cli.run`) for each variant,
then the comparison: the energy drawn per phase, the energies in total, the reduction
of the energy drawn against the baseline [%] and the count of limit violations, by
variable. The files are those of ``run`` for each variant plus ``comparison.png``.

Several cases (:mod:`backsim.studies.architecture`): they must share a duty cycle.
Prints one line per case, then the architecture table, a column per architecture (a
variant of a case): energy drawn in total and per phase, work delivered, losses by
kind, energy regenerated, peak power drawn and limits broken; ``-`` where a case does
not book a quantity. Writes ``architecture.csv``, ``architecture.json``,
``architecture.png`` and each case's ``compare`` files in a subfolder per case.
Progress lines on stderr unless ``--quiet``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, TextIO

from backsim.cli.options import add_quiet_option, jit_choice
from backsim.cli.printing import notes, print_written, progress_lines, table
from backsim.cli.run import add_study_options, energy_rows, print_header, print_variant, run_study
from backsim.formatting import fixed, significant
from backsim.studies.architecture import (
    ArchitectureError,
    ArchitectureOutcome,
    loss_column,
    phase_column,
    run_architectures,
)
from backsim.studies.case import load_case
from backsim.studies.evaluate import CompareOutcome

__all__ = ["command", "overrides", "print_architectures", "print_comparison", "register"]


def register(subparsers: Any) -> None:
    """Add the ``compare`` command to ``subparsers`` (of the ``backsim`` parser)."""
    p = subparsers.add_parser(
        "compare",
        help="simulate all variants of a case side by side, or compare the architectures "
        "of several cases on one duty cycle",
        description="Build the inverse model once, simulate every variant and print them "
        "side by side: energies, reduction against the baseline, violations. Writes the "
        "files of 'run' for each variant plus DIR/comparison.png. With several cases "
        "that share a duty cycle: one table of every variant of every case (energy drawn, "
        "losses by kind, energy regenerated, peak power drawn, limits broken), written to "
        "DIR/architecture.csv and .json with DIR/architecture.png, and each case's files "
        "in a subfolder.",
    )
    p.add_argument(
        "cases",
        type=Path,
        nargs="+",
        metavar="CASE",
        help="the case file (TOML); two or more: an architecture comparison on their "
        "shared duty cycle",
    )
    p.add_argument(
        "--baseline",
        metavar="NAME",
        help="the variant the others are compared against (default: the case's "
        "[report] baseline, else its first variant; one case only)",
    )
    add_study_options(p)
    add_quiet_option(p)
    p.set_defaults(command=command)


def command(args: argparse.Namespace) -> int:
    """``backsim compare``: returns the exit code (0)."""
    if len(args.cases) > 1:
        return _architectures(args)
    case = load_case(args.cases[0])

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


def _architectures(args: argparse.Namespace) -> int:
    """``backsim compare A B ...``: the architecture comparison into ``--out``."""
    if args.baseline is not None:
        raise ArchitectureError(
            args.cases[0],
            f"--baseline {args.baseline} names a variant of one case; with several cases "
            "every variant of every case is a column of one table: leave --baseline out",
        )

    def show(outcome: ArchitectureOutcome) -> None:
        print_architectures(outcome, sys.stdout)

    with notes():
        _, written = run_architectures(
            args.cases,
            args.out,
            figures=args.figures,
            jit=jit_choice(args),
            show=show,
            progress=progress_lines(args.quiet),
        )
    print_written(written, args.out, sys.stdout)
    return 0


def print_architectures(outcome: ArchitectureOutcome, out: TextIO) -> None:
    """One line per case (file, model, build time, its subfolder), then the table: a
    column per architecture, a row per quantity [J, W]; ``-`` where a case does not
    book it, with a note saying why."""
    print("architectures on one duty cycle", file=out)
    for folder, study in zip(outcome.folders, outcome.studies, strict=True):
        c = study.case
        print(
            f"  {folder}: {c.title}  ({c.path}); model {c.model.name}, built in "
            f"{study.build_s:.3f} s; free inputs: {', '.join(c.free) or 'none'}",
            file=out,
        )
    rows = outcome.rows
    header = [["", *(a.folder for a in outcome.architectures)]]
    header.append(["", *(a.run.variant.label for a in outcome.architectures)])

    def line(label: str, key: str, digits: int = 1) -> list[str]:
        return [label, *(fixed(r[key], digits) for r in rows)]

    body = [line("energy in [J]", "energy_in_J")]
    body += [line(f"  {p.label or p.name} [J]", phase_column(p)) for p in outcome.phases]
    body.append(line("mechanical out [J]", "energy_mech_J"))
    body += [line(f"loss: {kind} [J]", loss_column(kind)) for kind in outcome.loss_kinds]
    body.append(line("losses, total [J]", "losses_total_J"))
    body.append(line("regenerated [J]", "regenerated_J"))
    body.append(line("net energy in [J]", "net_energy_in_J"))
    body.append(["peak power in [W]", *(significant(r["peak_power_in_W"]) for r in rows)])
    body.append(line("  at [s]", "t_peak_power_in_s", 4))
    body.append(["limits broken", *(str(r["limits_broken"]) for r in rows)])
    body.append(["  of", *(r["limits_broken_names"] or "-" for r in rows)])
    print("", file=out)
    print(table(header, body, "l" + "r" * len(rows)), file=out)
    print(f"\n{_notes(outcome)}", file=out)


def _notes(outcome: ArchitectureOutcome) -> str:
    """What the rows mean where a reader could wonder: "-", the supply each case draws
    from, the net energy and the peak power (lines of at most 90 characters)."""
    notes = [
        "-: not booked by the case (a loss kind it does not name; no [report] regenerated:",
        "   a drive that cannot send energy back, such as a valve fed by a pump; no [report]",
        "   power_in and an energy_in that is not a state).",
        "energy in: what each case's [report] energy_in meters, at its own supply (a pump's",
        "   outlet, p_S*Q_S, is not an electric supply: no pump or motor losses in it).",
        "net energy in: energy in less regenerated.",
        "peak power in: the largest power drawn ([report] power_in, else the derivative of",
        "   energy_in), located between output points; on a plateau, one time of it.",
    ]
    return "\n".join(notes)
