"""``backsim run CASE``: simulate one variant and print what the drive must do.

The output on stdout: a header (the case, the model, the build time), then for the
variant its energies per phase and in total (in, mechanical out, losses by kind, what
they leave unaccounted, efficiency), the peaks of the watched variables and every limit
violation with its window, extreme and phases. The files (time series, figures,
``summary.json``) are the :mod:`backsim.studies.compare` study's; the closing lines
list them. ``backsim compare`` prints the same for every variant
(:mod:`backsim.cli.compare`), with the pieces defined here.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TextIO

from backsim.cli.options import (
    add_case_argument,
    add_figures_option,
    add_jit_option,
    add_out_option,
    add_variant_option,
    jit_choice,
)
from backsim.cli.printing import displayed, notes, print_written, table
from backsim.formatting import fixed, scale_of, with_unit
from backsim.studies.case import Case, load_case
from backsim.studies.compare import COMPARE
from backsim.studies.evaluate import CompareOutcome, EnergyBalance, VariantRun

__all__ = [
    "add_study_options",
    "energy_rows",
    "overrides",
    "print_header",
    "print_variant",
    "register",
    "run_study",
]


def register(subparsers: Any) -> None:
    """Add the ``run`` command to ``subparsers`` (of the ``backsim`` parser)."""
    p = subparsers.add_parser(
        "run",
        help="simulate one variant of a case",
        description="Build the inverse model, simulate one variant and print energy in, "
        "mechanical out, losses by kind and efficiency per phase and in total, plus every "
        "limit violation. Writes DIR/summary.json, DIR/VARIANT/timeseries.csv and .parquet, "
        "and PNG figures.",
    )
    add_case_argument(p)
    add_variant_option(p)
    add_study_options(p)
    p.set_defaults(command=command)


def add_study_options(p: argparse.ArgumentParser) -> None:
    """The options of ``run`` and ``compare`` beside ``--variant``: ``--jit/--no-jit``,
    ``--no-figures`` and ``--out DIR``."""
    add_jit_option(p)
    add_figures_option(p)
    add_out_option(p)


def overrides(case: Case, args: argparse.Namespace) -> dict[str, Any]:
    """The options of ``backsim run`` as the overrides of the ``compare`` study
    (:class:`backsim.studies.compare.CompareStudy`): the one variant (``--variant``, else
    the case's baseline) and ``--jit``."""
    variant = case.variant(args.variant) if args.variant is not None else case.baseline
    return {"variants": (variant.name,), "jit": jit_choice(args)}


def command(args: argparse.Namespace) -> int:
    """``backsim run``: returns the exit code (0)."""
    case = load_case(args.case)

    def show(study: CompareOutcome) -> None:
        print_header(study, sys.stdout)
        print_variant(study.runs[0], case, sys.stdout)

    return run_study(case, args, show, overrides(case, args))


def run_study(
    case: Case,
    args: argparse.Namespace,
    show: Callable[[CompareOutcome], None],
    overrides: Mapping[str, Any],
) -> int:
    """Run the ``compare`` study of ``case`` into ``--out`` (figures unless
    ``--no-figures``) with the command's ``overrides``: the build's notes on stderr,
    ``show(study)`` once the simulations are done, then the files written. Returns the
    exit code (0); errors and stops propagate to :func:`backsim.cli.main.main`.
    """
    with notes():
        _, written = COMPARE.run(case, args.out, figures=args.figures, show=show, **overrides)
    print_written(written, args.out, sys.stdout)
    return 0


def print_header(study: CompareOutcome, out: TextIO) -> None:
    """The case (title, file), the model, the build time and the free inputs."""
    c = study.case
    print(f"{c.title}  ({c.path})", file=out)
    print(
        f"model {c.model.name}; inverse model built once in {study.build_s:.3f} s; "
        f"free inputs: {', '.join(c.free) or 'none'}",
        file=out,
    )


def energy_rows(case: Case, columns: Sequence[EnergyBalance]) -> list[list[str]]:
    """Table rows of the energies [the unit of the case's energy_in] of the balances
    ``columns``: in, regenerated and net in (a drive that sends energy back), mechanical
    out, each kind of loss, their total, what they leave unaccounted, efficiency [%] (the
    rows the case's ``[report]`` defines)."""
    unit = case.unit(case.report.energy_in)
    rows = [[f"energy in [{unit}]", *(fixed(b.energy_in) for b in columns)]]
    if case.report.regenerated is not None:
        rows.append([f"regenerated [{unit}]", *(fixed(b.regenerated) for b in columns)])
        rows.append([f"net energy in [{unit}]", *(fixed(b.net_energy_in) for b in columns)])
    if case.report.energy_mech is not None:
        rows.append([f"mechanical out [{unit}]", *(fixed(b.energy_out) for b in columns)])
    for kind in case.report.losses:
        rows.append([f"loss: {kind} [{unit}]", *(fixed(b.losses[kind]) for b in columns)])
    if case.report.losses:
        rows.append([f"losses, total [{unit}]", *(fixed(b.losses_total) for b in columns)])
        rows.append([f"unaccounted [{unit}]", *(fixed(b.unaccounted, 3) for b in columns)])
    if case.report.energy_mech is not None:
        rows.append(
            [
                "efficiency [%]",
                *(fixed(None if b.efficiency is None else 100 * b.efficiency) for b in columns),
            ]
        )
    return rows


def print_variant(run: VariantRun, case: Case, out: TextIO) -> None:
    """One variant: its energies per phase and in total, its peaks (but cumulated
    energies, which the energy table shows) and its limit violations."""
    print(
        f"\n== variant {run.name}: {run.variant.label}  (simulated in {run.simulate_s:.3f} s) ==",
        file=out,
    )
    balances = [*run.phases.values(), run.total]
    header = ["", *(p.label or p.name for p in case.phases), "total"]
    spans = ["", *(f"{b.start:g}-{b.end:g} s" for b in balances)]
    rows = energy_rows(case, balances)
    print(table([header, spans], rows, "l" + "r" * len(balances)), file=out)
    _print_peaks(run, case, out)
    _print_violations(run, case, out)


def _print_peaks(run: VariantRun, case: Case, out: TextIO) -> None:
    r = case.report
    # The report's cumulated energies are in the table above. (Not "whatever is in J":
    # a torque in N.m has the dimension of an energy.)
    booked = {r.energy_in, r.energy_mech, r.regenerated, *r.losses.values()}
    rows = []
    for p in run.peaks:
        if p.variable in booked:
            continue
        scale = scale_of([p.max, p.min])
        hi, unit = displayed(case, p.variable, p.max, scale)
        lo, _ = displayed(case, p.variable, p.min, scale)
        rows.append([p.variable, unit, hi, f"{p.t_max:.4f}", lo, f"{p.t_min:.4f}"])
    if rows:
        print("\npeaks", file=out)
        print(
            table([["variable", "unit", "max", "at [s]", "min", "at [s]"]], rows, "llrrrr"),
            file=out,
        )


def _print_violations(run: VariantRun, case: Case, out: TextIO) -> None:
    print(f"\nviolations ({len(run.violations)})", file=out)
    if not run.violations:
        print("none: every limit holds", file=out)
        return
    rows = []
    for v in run.violations:
        b = v.bound
        lim, unit = displayed(case, b.variable, b.limit)
        ext, _ = displayed(case, b.variable, v.extreme)
        limit = with_unit(lim, unit) + (f" ({b.parameter})" if b.parameter else "")
        rows.append(
            [
                b.variable,
                b.side,
                limit,
                f"{v.t_start:.4f}",
                f"{v.t_end:.4f}",
                with_unit(ext, unit),
                f"{v.t_extreme:.4f}",
                ", ".join(v.phases) or "-",
                ", ".join(b.sources),
            ]
        )
    header = [
        "variable",
        "bound",
        "limit",
        "from [s]",
        "to [s]",
        "extreme",
        "at [s]",
        "phases",
        "declared in",
    ]
    print(table([header], rows, "llrrrrrll"), file=out)
