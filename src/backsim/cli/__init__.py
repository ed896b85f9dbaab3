"""The ``backsim`` command: run, compare and check case files.

::

    backsim run CASE [--variant NAME] [--out DIR]   one variant: summary, files
    backsim compare CASE [--out DIR]                all variants side by side
    backsim check CASE                              structure of the inverse model

Mistakes in the case or the model (and failed simulations) end with a one-paragraph
message on stderr and exit code 2. SIGINT (Ctrl-C) and SIGTERM stop any command within
a second, keep what is finished (the results of a simulation up to the interrupt, a
sweep's finished variants, an optimization's evaluations), say so in one line on
stderr and exit with code 130 (SIGINT) or 143 (SIGTERM). Output files are written
atomically: each goes to a temporary file in its folder first and is renamed into place
when complete.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TextIO

from backsim import __version__, interrupts
from backsim.compiler.errors import BuildError
from backsim.io import OutputFolder, OutputFolderError
from backsim.model.component import ModelError
from backsim.simulate.errors import SimulationError
from backsim.studies.case import Case, CaseError, convert, load_case, same_dimension
from backsim.studies.evaluate import Study, VariantRun
from backsim.studies.outputs import json_text, write_csv, write_parquet, write_png

__all__ = ["main"]

#: Errors that are the user's to fix: reported in one paragraph, exit code 2.
USER_ERRORS = (CaseError, BuildError, ModelError, SimulationError, OutputFolderError)
EXIT_USER_ERROR = 2
#: The file whose presence says that a run/compare folder is complete.
SUMMARY = "summary.json"
#: Modules with a ``register(subparsers)`` function that adds their commands.
STUDY_COMMANDS = ("backsim.studies.sweep", "backsim.studies.optimize", "backsim.studies.report")


# -- entry point -----------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default: ``sys.argv[1:]``); returns the exit code.

    SIGINT (Ctrl-C) and SIGTERM stop the command within a second: what is finished is
    kept, one line on stderr says where, and the exit code is 130 or 143 (a second
    signal ends the process at once)."""
    with interrupts.handling():
        try:
            parser = _parser()
            _SHOWN.clear()
            try:
                args = parser.parse_args(argv)
            except SystemExit as exc:  # --help, or a usage error already printed by argparse
                return int(exc.code or 0)
            if not hasattr(args, "command"):
                parser.print_help(sys.stderr)
                return EXIT_USER_ERROR
            try:
                return int(args.command(args))
            except USER_ERRORS as err:
                return _fail(str(err))
            except OSError as err:
                where = f" {err.filename}" if err.filename else ""
                return _fail(f"cannot access{where}: {err.strerror or err}")
        except KeyboardInterrupt as err:  # interrupts.Interrupted (SIGINT, SIGTERM) or Ctrl-C
            # One line: "interrupted by SIGTERM: <what is kept, where>".
            text = str(err) if isinstance(err, interrupts.Interrupted) else "interrupted"
            print(f"backsim: {text}", file=sys.stderr)
            return interrupts.exit_code(err)


def _fail(message: str) -> int:
    text = " ".join(message.split())
    print(f"backsim: error: {text}", file=sys.stderr)
    return EXIT_USER_ERROR


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="backsim",
        description="Backward simulation of mechatronic drives: prescribe the duty cycle, "
        "get what the drive must do. A study is described by a TOML case file "
        "(see docs/case-files.md).",
    )
    p.add_argument("--version", action="version", version=f"backsim {__version__}")
    sub = p.add_subparsers(title="commands", metavar="COMMAND")

    run = sub.add_parser(
        "run",
        help="simulate one variant of a case",
        description="Build the inverse model, simulate one variant and print energy in, "
        "mechanical out, losses by kind and efficiency per phase and in total, plus every "
        "limit violation. Writes DIR/summary.json, DIR/VARIANT/timeseries.csv and .parquet, "
        "and PNG figures.",
    )
    run.add_argument("case", type=Path, metavar="CASE", help="the case file (TOML)")
    run.add_argument("--variant", help="the variant to simulate (default: the baseline)")
    _output_options(run)
    run.set_defaults(command=_run)

    cmp = sub.add_parser(
        "compare",
        help="simulate all variants of a case side by side",
        description="Build the inverse model once, simulate every variant and print them "
        "side by side: energies, reduction against the baseline, violations. Writes the "
        "files of 'run' for each variant plus DIR/comparison.png.",
    )
    cmp.add_argument("case", type=Path, metavar="CASE", help="the case file (TOML)")
    _output_options(cmp)
    cmp.set_defaults(command=_compare)

    chk = sub.add_parser(
        "check",
        help="show the structure of the inverse model (no simulation)",
        description="Compile the case's inverse model and print its states, how often each "
        "prescribed signal is differentiated against what its source supplies, and the "
        "algebraic loops with their tearing variables. Nothing is simulated or written.",
    )
    chk.add_argument("case", type=Path, metavar="CASE", help="the case file (TOML)")
    chk.set_defaults(command=_check)
    for module in STUDY_COMMANDS:  # sweep, optimize, report: each module registers its own
        importlib.import_module(module).register(sub)
    return p


def _folder_argument(text: str) -> Path:
    """``--out DIR``: a folder name, not empty (``Path("")`` would be the current
    folder, which a user who typed ``--out ""`` did not mean)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty folder name; name a folder")
    return Path(text)


def add_out_option(p: argparse.ArgumentParser) -> None:
    """The ``--out DIR`` option every command that writes files shares."""
    p.add_argument(
        "--out",
        type=_folder_argument,
        default=Path("backsim-out"),
        metavar="DIR",
        help="folder for the output files (default: ./backsim-out)",
    )


def _output_options(p: argparse.ArgumentParser) -> None:
    add_out_option(p)
    p.add_argument("--no-figures", action="store_true", help="write no PNG figures")


# -- commands --------------------------------------------------------------------------


def _run(args: argparse.Namespace) -> int:
    from backsim.studies.evaluate import evaluate

    with OutputFolder(args.out, marker=SUMMARY) as folder:
        case = load_case(args.case)
        variant = case.variant(args.variant) if args.variant is not None else case.baseline
        folder.final(variant.name)  # its folder must lie under --out: checked before the run
        done: list[VariantRun] = []
        with _notes(), _keep_partial(folder, done):
            study = evaluate(case, [variant.name])
            done += study.runs
            out = sys.stdout
            _print_header(study, out)
            _print_run(study.runs[0], case, out)
            written = _write_outputs(study, folder, figures=not args.no_figures, comparison=False)
            folder.commit()
    _print_written(written, args.out, out)
    return 0


def _compare(args: argparse.Namespace) -> int:
    from backsim.studies.evaluate import evaluate

    with OutputFolder(args.out, marker=SUMMARY) as folder:
        case = load_case(args.case)
        for v in case.variants:  # their folders must lie under --out: checked before the runs
            folder.final(v.name)
        done: list[VariantRun] = []
        with _notes(), _keep_partial(folder, done):
            study = evaluate(case)
            done += study.runs
            out = sys.stdout
            _print_header(study, out)
            for run in study.runs:
                _print_run(run, case, out)
            _print_comparison(study, out)
            written = _write_outputs(study, folder, figures=not args.no_figures, comparison=True)
            folder.commit()
    _print_written(written, args.out, out)
    return 0


def _check(args: argparse.Namespace) -> int:
    from backsim.compiler import compile_model

    case = load_case(args.case)
    with _notes():
        comp = compile_model(
            case.build_model(), init=case.simulation.init, t0=case.simulation.t_start
        )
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
    print(_table(header, rows, "lrrrl"), file=out)
    for conv in comp.cancellations:
        print(f"backsim: warning: {conv.message}", file=sys.stderr)
    loops = rep["loops"]
    print(f"\nalgebraic loops ({len(loops)})", file=out)
    if loops:
        rows = [
            [str(lp["size"]), ", ".join(lp["tears"]), ", ".join(lp["unknowns"])] for lp in loops
        ]
        print(_table([["size", "tear variables", "unknowns"]], rows, "rll"), file=out)
    else:
        print("none: every block is solved explicitly", file=out)
    timings = ", ".join(f"{k} {v:.3f}" for k, v in rep["timings_s"].items())
    print(f"\ncompile time by pass [s]: {timings}", file=out)
    return 0


#: Notes already shown by this command (each warning is shown once).
_SHOWN: set[str] = set()


@contextmanager
def _notes() -> Iterator[None]:
    """Show each warning of the build once, as a one-line note on stderr."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            for w in caught:
                text = " ".join(str(w.message).split())
                if text not in _SHOWN:
                    _SHOWN.add(text)
                    print(f"backsim: note: {text}", file=sys.stderr)


# -- printing --------------------------------------------------------------------------


def _table(header: Sequence[Sequence[str]], rows: Sequence[Sequence[str]], align: str) -> str:
    """Aligned plain text: ``header`` rows, a rule, then ``rows``; ``align`` has one
    letter per column, ``l`` or ``r``."""
    allrows = [list(r) for r in header] + [list(r) for r in rows]
    n = max(len(r) for r in allrows)
    widths = [max(len(r[i]) if i < len(r) else 0 for r in allrows) for i in range(n)]
    lines = []
    for k, r in enumerate(allrows):
        cells = []
        for i in range(n):
            cell = r[i] if i < len(r) else ""
            a = align[i] if i < len(align) else "l"
            cells.append(cell.rjust(widths[i]) if a == "r" else cell.ljust(widths[i]))
        lines.append("  ".join(cells).rstrip())
        if header and k == len(header) - 1:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _fmt(value: float | None, digits: int = 1) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    text = f"{value:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text


def _num(value: float) -> str:
    """A number for peaks and limits: 5 significant digits, no exponent when moderate."""
    if value == 0.0:
        return "0"
    if 1e-3 <= abs(value) < 1e6:
        return f"{value:.5g}"
    return f"{value:.4e}"


def _shown(case: Case, name: str, value: float) -> tuple[str, str]:
    unit = case.display_unit(name)
    return _num(convert(value, case.unit(name), unit)), unit


def _print_header(study: Study, out: TextIO) -> None:
    c = study.case
    print(f"{c.title}  ({c.path})", file=out)
    print(
        f"model {c.model.name}; inverse model built once in {study.build_s:.3f} s; "
        f"free inputs: {', '.join(c.free) or 'none'}",
        file=out,
    )


def _energy_rows(case: Case, columns: Sequence[Any]) -> list[list[str]]:
    """Rows of energies for balances ``columns`` (EnergyBalance objects)."""
    unit = case.unit(case.report.energy_in)
    rows = [[f"energy in [{unit}]", *(_fmt(b.energy_in) for b in columns)]]
    if case.report.energy_mech is not None:
        rows.append([f"mechanical out [{unit}]", *(_fmt(b.energy_mech) for b in columns)])
    for kind in case.report.losses:
        rows.append([f"loss: {kind} [{unit}]", *(_fmt(b.losses[kind]) for b in columns)])
    if case.report.losses:
        rows.append([f"losses, total [{unit}]", *(_fmt(b.losses_total) for b in columns)])
        rows.append([f"unaccounted [{unit}]", *(_fmt(b.unaccounted, 3) for b in columns)])
    if case.report.energy_mech is not None:
        rows.append(
            [
                "efficiency [%]",
                *(_fmt(None if b.efficiency is None else 100 * b.efficiency) for b in columns),
            ]
        )
    return rows


def _print_run(run: VariantRun, case: Case, out: TextIO) -> None:
    print(
        f"\n== variant {run.name}: {run.variant.label}  (simulated in {run.simulate_s:.3f} s) ==",
        file=out,
    )
    balances = [*run.phases.values(), run.total]
    header = ["", *(p.label or p.name for p in case.phases), "total"]
    spans = ["", *(f"{b.start:g}-{b.end:g} s" for b in balances)]
    rows = _energy_rows(case, balances)
    print(_table([header, spans], rows, "l" + "r" * len(balances)), file=out)

    rows = []
    for p in run.peaks:
        if same_dimension(p.unit, "J"):  # cumulated energies: see the table above
            continue
        hi, unit = _shown(case, p.variable, p.max)
        lo, _ = _shown(case, p.variable, p.min)
        rows.append([p.variable, unit, hi, f"{p.t_max:.4f}", lo, f"{p.t_min:.4f}"])
    if rows:
        print("\npeaks", file=out)
        print(
            _table([["variable", "unit", "max", "at [s]", "min", "at [s]"]], rows, "llrrrr"),
            file=out,
        )

    print(f"\nviolations ({len(run.violations)})", file=out)
    if not run.violations:
        print("none: every limit holds", file=out)
        return
    rows = []
    for v in run.violations:
        b = v.bound
        lim, unit = _shown(case, b.variable, b.limit)
        ext, _ = _shown(case, b.variable, v.extreme)
        limit = f"{lim} {unit}" + (f" ({b.parameter})" if b.parameter else "")
        rows.append(
            [
                b.variable,
                b.side,
                limit,
                f"{v.t_start:.4f}",
                f"{v.t_end:.4f}",
                f"{ext} {unit}",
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
    print(_table([header], rows, "llrrrrrll"), file=out)


def _print_comparison(study: Study, out: TextIO) -> None:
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
                *(_fmt(r.phases[p.name].energy_in) for r in runs),
            ]
        )
    rows += _energy_rows(case, [r.total for r in runs])
    rows.append([f"reduction vs {base.name} [%]", *(_fmt(study.reduction(r.name)) for r in runs)])
    rows.append(["violations", *(str(len(r.violations)) for r in runs)])
    for name in sorted({v.bound.variable for r in runs for v in r.violations}):
        rows.append(
            [f"  of {name}", *(str(sum(v.variable == name for v in r.violations)) for r in runs)]
        )
    print(_table([["", *(r.name for r in runs)]], rows, "l" + "r" * len(runs)), file=out)


def _print_written(written: Sequence[Path], root: Path, out: TextIO) -> None:
    print(f"\nwrote {len(written)} files to {root}:", file=out)
    for p in written:
        print(f"  {p}", file=out)


# -- files -----------------------------------------------------------------------------


@contextmanager
def _keep_partial(folder: OutputFolder, done: Sequence[VariantRun] = ()) -> Iterator[None]:
    """On a failed simulation, write the results up to the failure before reporting it
    (beside the previous complete contents of the folder, which stay as they were).

    On an interrupt, keep what is finished: the time series of the variants simulated
    to the end (``done``, or those the interrupted study had finished) and the results
    of the interrupted one up to the interrupt, moved in as an incomplete folder (the
    previous marker is removed, no new one is written)."""
    try:
        yield
    except interrupts.Interrupted as err:
        finished = list(done) or list(getattr(err, "finished", ()))
        kept: list[str] = []
        for run in finished:
            write_csv(run.result, folder, f"{run.name}/timeseries.csv")
            write_parquet(run, folder, f"{run.name}/timeseries.parquet")
        if finished:
            names = ", ".join(r.name for r in finished)
            kept.append(
                f"the time series of the finished variant(s) {names} "
                f"({folder.root}/NAME/timeseries.csv)"
            )
        partial = err.partial
        if partial is not None and len(partial.time) and not done:  # type: ignore[attr-defined]
            name = err.variant or "run"
            path = write_csv(partial, folder, f"{name}/partial_timeseries.csv")
            t_end = partial.time[-1]  # type: ignore[attr-defined]
            kept.append(f"the results of variant {name!r} up to t = {t_end:.6g} s ({path})")
        if kept:
            folder.commit()
            err.kept = (
                f"kept {' and '.join(kept)}; no {folder.marker}: the folder is incomplete, "
                "run the command again for the whole study"
            )
        else:
            err.kept = f"nothing was finished; {folder.root} is as it was"
        raise
    except SimulationError as err:
        partial = err.partial
        name = getattr(err, "variant", "run")
        if partial is not None and len(partial.time):
            path = write_csv(partial, folder, f"{name}/partial_timeseries.csv", now=True)
            raise SimulationError(
                f"{err} The results up to t = {partial.time[-1]:.6g} s are in {path}.",
                time=err.time,
                partial=partial,
            ) from err
        raise


def _write_outputs(
    study: Study, folder: OutputFolder, *, figures: bool, comparison: bool
) -> list[Path]:
    from backsim.studies import figures as fg

    case = study.case
    written: list[Path] = []
    for run in study.runs:
        sub = run.name  # a checked name (backsim.io.name_problem): a folder of --out
        written.append(write_csv(run.result, folder, f"{sub}/timeseries.csv"))
        written.append(write_parquet(run, folder, f"{sub}/timeseries.parquet"))
        if figures:
            if case.figures.duty_cycle:
                fig = fg.duty_cycle_figure(run, case)
                written.append(write_png(fig, folder, f"{sub}/duty_cycle.png"))
            written.append(write_png(fg.valve_figure(run, case), folder, f"{sub}/valve.png"))
    if figures and case.figures.friction is not None:
        written += _friction(case, folder)
    if figures and comparison and len(study.runs) > 1:
        written.append(write_png(fg.comparison_figure(study), folder, "comparison.png"))
    written.append(folder.write_text(SUMMARY, json_text(study.summary())))
    return written


def _friction(case: Case, folder: OutputFolder) -> list[Path]:
    """The friction figure; a failed sweep is a note, not an error of the study."""
    from backsim.studies.evaluate import friction_curve
    from backsim.studies.figures import friction_figure

    try:
        with _notes():
            curve = friction_curve(case)
    except USER_ERRORS as err:
        text = " ".join(str(err).split())
        print(
            f"backsim: note: no friction figure, the velocity sweep failed: {text}", file=sys.stderr
        )
        return []
    return [write_png(friction_figure(curve, case), folder, "friction.png")]


def entry() -> None:
    """The ``backsim`` console command: :func:`main` on ``sys.argv``, then exit.

    After an interrupt (exit code 130 or 143) the process ends at once, once its output
    is flushed: everything worth keeping is written by then, and the interpreter's
    shutdown (unloading numerical libraries) would take most of the second that a stop
    is promised in.
    """
    code = main()
    if code in (EXIT_SIGINT, EXIT_SIGTERM):
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a closed pipe: nothing more to say
                pass
        os._exit(code)
    sys.exit(code)


#: Exit codes after SIGINT and SIGTERM (128 + the signal's number, as shells report).
EXIT_SIGINT = 130
EXIT_SIGTERM = 143


if __name__ == "__main__":  # python -m backsim.cli
    entry()
