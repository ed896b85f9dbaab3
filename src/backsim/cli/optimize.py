"""``backsim optimize CASE``: the design that draws the least energy while every limit
holds.

The options become the overrides of the :class:`~backsim.studies.optimize.OptimizeStudy`
(entries of the case's ``[study.optimize]`` table replaced one by one); this module
parses them, prints the progress of the local searches on stderr (``--quiet``: none)
and the optimum on stdout: the search, the design against every variant, energies,
violations and active constraints, then the files written. Exit code 1 if no feasible
design was found (the files are written all the same).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from typing import Any, TextIO

from backsim.cli.options import (
    add_case_argument,
    add_figures_option,
    add_simulation_options,
    add_variant_option,
    add_workers_option,
    simulation_overrides,
)
from backsim.cli.printing import notes, print_written, progress_lines, table
from backsim.formatting import fixed, significant, with_unit
from backsim.studies.case import load_case
from backsim.studies.optimize import (
    FIGURE_HELP,
    METHODS,
    OPTIMIZE,
    OptimizeOutcome,
    Optimum,
    Settings,
    bound_name,
)

__all__ = ["command", "overrides", "print_optimum", "register"]

#: The defaults of the search (the fields of Settings), as ``--help`` shows them.
_DEFAULTS = {f.name: f.default for f in dataclasses.fields(Settings)}


def register(subparsers: Any) -> None:
    """Add the ``optimize`` command to ``subparsers`` (of the ``backsim`` parser)."""
    p = subparsers.add_parser(
        "optimize",
        help="find the design that draws the least energy while every limit holds",
        description="Minimize a figure of the duty cycle (default: the energy drawn) over "
        "design parameters within bounds, subject to every limit of the case over the "
        "whole cycle and to extra constraints. Derivative-free (scipy COBYQA by default, "
        "or COBYLA) on normalized coordinates, from several Latin-hypercube starts with a "
        "fixed seed; the model is built once per process. Writes DIR/optimum.json, "
        "DIR/evaluations.csv, the time series of the optimum and of every variant "
        "(DIR/NAME/timeseries.parquet) and, with --pareto, DIR/pareto.json and "
        "DIR/pareto.png. The design may also come from a [study.optimize] table of the "
        "case file; options given here replace its entries. Exit code 1 if no feasible "
        "design was found (the files are written all the same). Every simulated design "
        "is appended to DIR/evaluations.jsonl as soon as it is done; Ctrl-C or SIGTERM "
        "stops the optimization at once (exit code 130 or 143) and keeps that file, and "
        "the same command run again into DIR reuses the designs found there (none is "
        "simulated twice): the search replays to where it stopped and goes on.",
    )
    add_case_argument(p)
    p.add_argument(
        "--design",
        action="append",
        default=[],
        metavar="NAME=LOW:HIGH",
        help="a design parameter and its bounds, repeatable; values in the model's unit "
        "or with a unit: A_p=3cm^2:10cm^2, p_S=100bar:300bar (default: the design table "
        "of [study.optimize])",
    )
    p.add_argument(
        "--objective",
        metavar="FIGURE",
        help="the figure to minimize, in its unit (default: energy_in [J]): " + FIGURE_HELP,
    )
    p.add_argument(
        "--constraint",
        action="append",
        default=[],
        metavar="'FIGURE <= VALUE'",
        help="an extra constraint, repeatable; VALUE in the figure's unit or with a unit: "
        "'max(p_A) <= 180 bar', 'max(abs(x_V)) <= 0.9', 'energy_in(return) <= 1.2 kJ' "
        "(default: none; the case's limits always apply)",
    )
    add_variant_option(p, "the variant giving the other parameters")
    p.add_argument(
        "--starts",
        type=int,
        metavar="N",
        help=f"Latin-hypercube starts (default {_DEFAULTS['starts']})",
    )
    p.add_argument(
        "--max-evals",
        type=int,
        metavar="N",
        help=f"simulations in all, shared equally by the starts (default {_DEFAULTS['max_evals']})",
    )
    p.add_argument(
        "--seed", type=int, metavar="N", help=f"seed of the starts (default {_DEFAULTS['seed']})"
    )
    p.add_argument(
        "--method", choices=METHODS, help=f"local method (default {_DEFAULTS['method']})"
    )
    p.add_argument(
        "--pareto",
        metavar="NAME[:max]",
        help="also compute the Pareto front of the objective against design parameter NAME "
        "over the feasible evaluations (NAME minimized, NAME:max maximized; default: none)",
    )
    add_workers_option(p)
    add_figures_option(p)
    add_simulation_options(p)
    p.set_defaults(command=command)


def overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The options of ``backsim optimize`` as the overrides of the optimize study
    (:class:`backsim.studies.optimize.OptimizeStudy`); None where an option is not given."""
    return {
        **simulation_overrides(args),
        "design": args.design,
        "objective": args.objective,
        "constraints": args.constraint,
        "starts": args.starts,
        "max_evals": args.max_evals,
        "seed": args.seed,
        "method": args.method,
        "pareto": args.pareto,
    }


def command(args: argparse.Namespace) -> int:
    """``backsim optimize``: returns the exit code (0; 1 if no design is feasible)."""
    case = load_case(args.case)

    def show(outcome: OptimizeOutcome) -> None:
        print_optimum(outcome.optimum, sys.stdout)

    with notes():  # the study's notes, each once, on stderr
        outcome, written = OPTIMIZE.run(
            case,
            args.out,
            figures=args.figures,
            show=show,
            progress=progress_lines(args.quiet),
            **overrides(args),
        )
    print_written(written, args.out, sys.stdout)
    if not outcome.optimum.feasible:
        print("backsim: no feasible design was found", file=sys.stderr)
        return 1
    return 0


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def _percent(value: float | None) -> str:
    """A signed change [%] with one decimal; ``-`` for none."""
    return "-" if value is None or not math.isfinite(value) else f"{value:+.1f}"


def print_optimum(opt: Optimum, out: TextIO) -> None:
    """The optimum as text: the search, the design against every variant, figures,
    violations and active constraints."""
    s, case, m = opt.settings, opt.case, opt.method
    print(f"{case.title}  ({case.path})", file=out)
    names = ", ".join(d.name for d in s.design)
    print(
        f"minimize {s.objective.text} [{s.objective.unit}] over {names}"
        f" (other parameters: variant {opt.base.name}), subject to the case's limits"
        + (f" and {len(s.constraints)} extra constraint(s)" if s.constraints else ""),
        file=out,
    )
    logs = [d.name for d in s.design if d.log]
    print(
        f"method: {m['name']} ({m['description']}), {s.starts} Latin-hypercube starts "
        f"(seed {s.seed}), normalized coordinates"
        + (f" (log for {', '.join(logs)})" if logs else ""),
        file=out,
    )
    print(
        f"evaluations: {len(opt.evaluations)} simulations ({opt.failed} failed), "
        f"best at evaluation {opt.best.index}; {opt.seconds:.1f} s in all "
        f"(model built in {opt.build_s:.2f} s)",
        file=out,
    )
    print("\n" + _comparison_table(opt), file=out)
    status = "feasible: every limit holds" if opt.feasible else "NOT feasible"
    if opt.run is None:
        status = "none: no design within the bounds simulates"
    print(f"\noptimum: {status}", file=out)
    if opt.run is not None and opt.run.violations:
        for v in opt.run.violations:
            print(
                f"  violation: {bound_name(v.bound)} from {v.t_start:.4f} s to "
                f"{v.t_end:.4f} s, extreme {with_unit(significant(v.extreme), v.bound.unit)}",
                file=out,
            )
    print(
        f"active constraints (within {s.active_tol:g}, normalized): "
        + (", ".join(opt.active) if opt.active else "none"),
        file=out,
    )


def _comparison_table(opt: Optimum) -> str:
    """The design's bounds and values against every variant, with their figures."""
    s, case = opt.settings, opt.case
    names = list(opt.variants)
    rows = []
    for d in s.design:
        unit = "" if d.display_unit in ("", "1") else f" [{d.display_unit}]"
        values = [significant(d.shown(case.variant(n).parameters[d.name])) for n in names]
        rows.append(
            [
                f"{d.name}{unit}",
                significant(d.shown(d.lower)),
                significant(d.shown(opt.design[d.name])),
                significant(d.shown(d.upper)),
                *values,
            ]
        )
    comp = opt.comparison()

    def ran(n: str, text: str) -> str:
        """``text`` for a variant that simulated, ``-`` for one that did not."""
        return "-" if comp[n]["energy_in_J"] is None else text

    unit = case.unit(case.report.energy_in)
    rows.append(
        [
            f"energy in [{unit}]",
            "",
            fixed(opt.run.total.energy_in) if opt.run else "-",
            "",
            *(fixed(comp[n]["energy_in_J"]) for n in names),
        ]
    )
    if s.objective.kind != "energy_in" or s.objective.phase:
        rows.append(
            [
                f"{s.objective.text} [{s.objective.unit}]",
                "",
                significant(opt.best.objective),
                "",
                *(significant(comp[n].get("objective")) for n in names),
            ]
        )
    rows.append(
        [
            "violations",
            "",
            str(len(opt.run.violations)) if opt.run else "-",
            "",
            *(ran(n, str(comp[n].get("violations"))) for n in names),
        ]
    )
    if s.constraints:
        rows.append(
            [
                "feasible (limits and extra constraints)",
                "",
                _yes(opt.feasible),
                "",
                *(ran(n, _yes(bool(comp[n].get("feasible")))) for n in names),
            ]
        )
    rows.append(
        [
            "optimum vs variant [%]",
            "",
            "",
            "",
            *(_percent(comp[n].get("optimum_change_pct")) for n in names),
        ]
    )
    header = ["", "lower", "optimum", "upper", *names]
    return table([header], rows, "lrrr" + "r" * len(names))
