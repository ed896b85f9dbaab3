"""``backsim track CASE``: run the sized drive forward in closed loop and set it beside
the backward run.

The case's ``[control]`` table says which controller drives the freed input
(:mod:`backsim.studies.track`). The output on stdout: a header (the case, the variant,
the loop, the controller), what ``backsim run`` prints for the closed-loop run (its
energies per phase, peaks, violations), then the tracking of every closed-loop run per
phase (largest and RMS tracking error, saturation time), the comparison with the
backward run (energies, what the controller adds, the limits it breaks that perfect
control keeps, the loop's poles), the robustness table and the files written. Progress
lines on stderr unless ``--quiet``.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, TextIO

from backsim.cli.options import add_case_argument, add_quiet_option, add_variant_option, jit_choice
from backsim.cli.printing import displayed, notes, print_written, progress_lines, table
from backsim.cli.run import add_study_options, energy_rows, print_variant
from backsim.formatting import fixed, scale_of, significant, with_unit
from backsim.studies.case import Case, load_case
from backsim.studies.track import TRACK, StateFeedbackDesign, TrackOutcome
from backsim.studies.track.metrics import TOTAL

__all__ = ["command", "print_robustness", "print_tracking", "register"]


def register(subparsers: Any) -> None:
    """Add the ``track`` command to ``subparsers`` (of the ``backsim`` parser)."""
    p = subparsers.add_parser(
        "track",
        help="run a variant forward in closed loop, its freed input driven by the case's "
        "controller, and compare it with the backward run",
        description="Run the backward simulation of one variant, then the same model "
        "forward with the controller of the case's [control] table driving the freed "
        "input (the duty cycle's reference as its setpoint, the backward run's input fed "
        "forward if asked), with and without the feedforward, and the robustness study "
        "of [control.robustness]. Prints the energies, the tracking error per phase, the "
        "saturation time and what the controller adds to the backward run. Writes the "
        "files of 'run' for each run (DIR/backward, DIR/closed_loop, DIR/feedback_only), "
        "DIR/NAME/tracking.png, DIR/robustness.csv and DIR/summary.json.",
    )
    add_case_argument(p)
    add_variant_option(p, "the variant to track")
    p.add_argument(
        "--no-robustness",
        dest="robustness",
        action="store_false",
        help="skip the robustness study of [control.robustness] (default: run it)",
    )
    add_study_options(p)
    add_quiet_option(p)
    p.set_defaults(command=command)


def command(args: argparse.Namespace) -> int:
    """``backsim track``: returns the exit code (0)."""
    case = load_case(args.case)

    def show(outcome: TrackOutcome) -> None:
        out = sys.stdout
        print_header(outcome, out)
        print_variant(outcome.loops[0].run, case, out)
        print_tracking(outcome, out)
        print_against(outcome, out)
        print_robustness(outcome, out)

    overrides = {"variant": args.variant, "jit": jit_choice(args), "robustness": args.robustness}
    with notes():
        _, written = TRACK.run(
            case,
            args.out,
            figures=args.figures,
            show=show,
            progress=progress_lines(args.quiet),
            **overrides,
        )
    print_written(written, args.out, sys.stdout)
    return 0


def print_header(outcome: TrackOutcome, out: TextIO) -> None:
    """The case, the variant, the loop and the controller."""
    c, control, law = outcome.case, outcome.control, outcome.law
    assert control is not None and law is not None
    variant = c.variant(outcome.variant_name)
    print(f"{c.title}  ({c.path})", file=out)
    print(
        f"model {c.model.name}, variant {variant.name} ({variant.label}); {control.output} "
        f"follows its reference, {control.input} driven by the controller; built in "
        f"{outcome.build_s:.3f} s",
        file=out,
    )
    if isinstance(law, StateFeedbackDesign):
        gains = ", ".join(
            f"{s} {significant(k)}" for s, k in zip(law.states, law.K[0], strict=True)
        )
        slowest = max(p.real for p in law.poles)
        print(
            f"controller: {law.method} state feedback designed at t = {law.time:g} s, "
            f"K = [{gains}] (SI units); slowest pole of the linear loop there "
            f"{significant(slowest)} 1/s",
            file=out,
        )
    else:
        parts = {"k_p": law.k_p, "k_i": law.k_i, "k_d": law.k_d, "T_f": law.T_f, "T_t": law.T_t}
        given = ", ".join(f"{k} {significant(v)}" for k, v in parts.items() if v is not None)
        print(f"controller: PID, {given} (SI units)", file=out)
    limits = (
        f"{control.input} within [{control.lower:g}, {control.upper:g}]"
        if control.lower is not None and control.upper is not None
        else f"{control.input} unlimited"
    )
    measured = (
        f"measured through a {significant(control.filter_time)} s low-pass"
        if control.filter_time is not None
        else "measured as is"
    )
    feedforward = "the backward run fed forward" if control.feedforward else "no feedforward"
    print(f"{feedforward}; {limits}; {measured}; starting on the backward run's state", file=out)


def print_tracking(outcome: TrackOutcome, out: TextIO) -> None:
    """Per closed-loop run and phase: the largest and the RMS tracking error [the
    output's display unit] and the saturation time [s]."""
    case, control = outcome.case, outcome.control
    assert control is not None
    y = control.output
    print(f"\n== tracking of {y} ==", file=out)
    windows = [*(p.name for p in case.phases), TOTAL]
    labels = {p.name: p.label or p.name for p in case.phases}
    header = ["", *(labels.get(w, w) for w in windows)]
    rows = []
    for run in outcome.loops:
        t = run.tracking
        scale = scale_of(t[w].max_error for w in windows)
        unit = case.display_unit(y)
        for what, key in (("max |error|", "max_error"), ("RMS error", "rms_error")):
            values = (displayed(case, y, getattr(t[w], key), scale)[0] for w in windows)
            rows.append([f"{run.name}: {what} [{unit}]", *values])
        if control.lower is not None:
            rows.append(
                [f"{run.name}: saturated [s]", *(fixed(t[w].saturated_s, 4) for w in windows)]
            )
    print(table([header], rows, "l" + "r" * len(windows)), file=out)


def print_against(outcome: TrackOutcome, out: TextIO) -> None:
    """The backward run and each closed-loop run side by side: energies, what the
    controller adds, the limits it breaks that the backward run keeps, the loop's
    poles."""
    case = outcome.case
    print("\n== against the backward run (perfect control) ==", file=out)
    runs = outcome.runs
    rows = energy_rows(case, [r.total for r in runs])
    rows.append(
        ["added energy in [J]", "", *(fixed(r.against.added_energy) for r in outcome.loops)]
    )
    rows.append(
        ["added energy in [%]", "", *(fixed(r.against.added_pct, 3) for r in outcome.loops)]
    )
    rows.append(["violations", *(str(len(r.violations)) for r in runs)])
    rows.append(
        ["  not in the backward run", "", *(str(len(r.against.added)) for r in outcome.loops)]
    )
    loops = outcome.loops
    rows.append(
        [
            "linearized loop: largest pole [1/s]",
            "",
            *(significant(r.stability.worst) for r in loops),
        ]
    )
    rows.append(["  at [s]", "", *(fixed(r.stability.time, 4) for r in loops)])
    rows.append(["  verdict", "", *(r.stability.verdict for r in loops)])
    print(table([["", *(r.name for r in runs)]], rows, "l" + "r" * len(runs)), file=out)
    for run in outcome.loops:
        for v in run.against.added:
            b = v.bound
            lim, unit = displayed(case, b.variable, b.limit)
            ext, _ = displayed(case, b.variable, v.extreme)
            print(
                f"{run.name} breaks {b.variable} {'>=' if b.side == 'lower' else '<='} "
                f"{with_unit(lim, unit)} from {v.t_start:.4f} to {v.t_end:.4f} s "
                f"({with_unit(ext, unit)} at {v.t_extreme:.4f} s)",
                file=out,
            )


def print_robustness(outcome: TrackOutcome, out: TextIO) -> None:
    """One row per change of the plant: its value, the tracking error, the energy
    drawn and its change against the nominal closed loop, the saturation time, the
    violations and the loop's poles; a failed run says why."""
    if not outcome.robustness:
        return
    case, control = outcome.case, outcome.control
    assert control is not None
    y = control.output
    unit = case.display_unit(y)
    print("\n== robustness: the same controller on changed plants ==", file=out)
    nominal = outcome.loops[0]
    rows = [_robust_row(case, y, "nominal", "-", nominal)]
    failures = []
    for row in outcome.robustness:
        value = with_unit(significant(row.value), row.unit)
        if row.run is None:
            rows.append([row.change.label, value, "failed"])
            failures.append(f"{row.change.label}: {row.failure}")
            continue
        rows.append(_robust_row(case, y, row.change.label, value, row.run, row.energy_change_pct))
    header = [
        "change",
        "value",
        f"max |error| [{unit}]",
        f"RMS error [{unit}]",
        "energy in [J]",
        "vs nominal [%]",
        "saturated [s]",
        "violations",
        "loop",
    ]
    print(table([header], rows, "ll" + "r" * 6 + "l"), file=out)
    for line in failures:
        print(line, file=out)


def _robust_row(
    case: Case, y: str, label: str, value: str, run: Any, change: float = 0.0
) -> list[str]:
    whole = run.tracking[TOTAL]
    return [
        label,
        value,
        displayed(case, y, whole.max_error)[0],
        displayed(case, y, whole.rms_error)[0],
        fixed(run.run.total.energy_in),
        fixed(change, 3),
        fixed(whole.saturated_s, 4),
        str(len(run.run.violations)),
        run.stability.verdict,
    ]
