"""``backsim export CASE --fmu``: the case's model as an FMI 2.0 FMU.

Writes ``DIR/<model>_<variant>_<direction>.fmu``: model exchange and/or co-simulation
(``--kind``), of the forward model (the physical inputs in, the prescribed variables
out) or of the backward model (``--direction backward``: the prescribed trajectory and
its derivatives in, the computed inputs out), with the variant's parameter values as
tunable defaults and the case's ``[simulation]`` as the default experiment. With
``--closed-loop``: ``DIR/<model>_<variant>_closed_loop.fmu``, the closed loop of the
case's ``[control]`` table as ``backsim track`` builds it, the signals it takes from the
backward run and the duty cycle as inputs (:mod:`backsim.studies.track.fmu`). Prints what
the FMU holds: its inputs, outputs, states, parameters and event indicators.
"""

from __future__ import annotations

import argparse
import errno
import re
import sys
from typing import Any

from backsim.cli.options import add_case_argument, add_out_option, add_variant_option
from backsim.cli.printing import notes
from backsim.fmi import DIRECTIONS, Experiment, Fmu, FmuError, export_fmu
from backsim.io import FolderInTheWayError, OutputFolder
from backsim.studies.case import Case, Variant, load_case
from backsim.studies.track import closed_loop_fmu, control_of

__all__ = ["KIND_CHOICES", "fmu_identifier", "register"]

#: ``--kind``: which FMI interfaces the FMU has.
KIND_CHOICES = {"me": ("me",), "cs": ("cs",), "both": ("me", "cs")}


def register(subparsers: Any) -> None:
    """Add the ``export`` command to ``subparsers`` (of the ``backsim`` parser)."""
    p = subparsers.add_parser(
        "export",
        help="export the model as an FMU (FMI 2.0) for other tools",
        description="Export the case's model as an FMI 2.0 FMU compiled for this machine "
        "(gcc): the forward model (its physical inputs in, the prescribed variables out) "
        "or the backward model (the prescribed trajectory and its derivatives in, the "
        "computed inputs out), or with --closed-loop the closed loop of the case's [control] "
        "table (feedforward, references and load in; position, command and tracking error "
        "out). Parameters become tunable FMI parameters with their units. "
        "Writes DIR/<model>_<variant>_<direction>.fmu; see docs/fmu.md.",
    )
    add_case_argument(p)
    p.add_argument(
        "--fmu",
        action="store_true",
        required=True,
        help="write an FMU (FMI 2.0): required, as the one export format so far (no default)",
    )
    p.add_argument(
        "--kind",
        choices=tuple(KIND_CHOICES),
        default="both",
        help="model exchange (me), co-simulation (cs) or both in one FMU (default: both)",
    )
    p.add_argument(
        "--direction",
        choices=DIRECTIONS,
        default="forward",
        help="the forward model (inputs in, prescribed variables out) or the backward "
        "model (prescribed trajectory in, required inputs out); default: forward",
    )
    p.add_argument(
        "--closed-loop",
        action="store_true",
        help="the closed loop of the case's [control] table, as backsim track runs it, for "
        "hardware in the loop: the backward run's input (feedforward), the references and "
        "the load are the FMU's inputs (forward direction only; default: the plant alone)",
    )
    add_variant_option(p, "the variant whose parameter values the FMU holds")
    add_out_option(p)
    p.set_defaults(command=command)


def fmu_identifier(case: Case, variant: str, direction: str) -> str:
    """The FMU's model identifier: ``<model>_<variant>_<direction>``, every character
    that cannot be in a C identifier replaced by ``_``."""
    text = re.sub(r"\W", "_", f"{case.model.name}_{variant}_{direction}", flags=re.ASCII)
    return text if not text[:1].isdigit() else f"_{text}"


def command(args: argparse.Namespace) -> int:
    """``backsim export``: returns the exit code (0)."""
    case = load_case(args.case)
    variant = case.variant(args.variant) if args.variant is not None else case.baseline
    if args.closed_loop and args.direction != "forward":
        raise FmuError(
            "--closed-loop exports the forward closed loop; leave out --direction backward"
        )
    if args.closed_loop:
        control_of(case)  # a case without [control] is refused before anything is written
    what = "closed_loop" if args.closed_loop else args.direction
    identifier = fmu_identifier(case, variant.name, what)
    name = f"{identifier}.fmu"
    with OutputFolder(args.out, marker=name) as out:
        target = out.final(name)
        if target.is_dir() and not target.is_symlink():  # found before the build, not after
            raise FolderInTheWayError(
                errno.EISDIR,
                "a folder is in the way of this file; remove or rename it",
                str(target),
            )
        with notes():
            fmu = _export(case, variant, identifier, args)
        path = out.write(name, lambda p: p.write_bytes(fmu.archive))
        out.commit()
    _print_summary(fmu, path, "closed-loop" if args.closed_loop else fmu.direction, sys.stdout)
    return 0


def _export(case: Case, variant: Variant, identifier: str, args: argparse.Namespace) -> Fmu:
    """The FMU the options ask for: the closed loop, or the model in its direction."""
    kinds = KIND_CHOICES[args.kind]
    if args.closed_loop:
        return closed_loop_fmu(case, identifier, variant.name, kinds=kinds).fmu
    sim = case.simulation
    return export_fmu(
        case.build_model(),
        identifier,
        direction=args.direction,
        kinds=kinds,
        parameters=dict(variant.parameters),
        init=sim.init,
        t0=sim.t_start,
        name=f"{case.title}: {variant.label}, {args.direction} model",
        description=" ".join(case.description.split()),
        experiment=Experiment(sim.t_start, sim.t_end, sim.rtol, sim.output_step),
    )


def _print_summary(fmu: Fmu, path: Any, model: str, stream: Any) -> None:
    itf = fmu.interface
    kinds = " and ".join({"me": "model exchange", "cs": "co-simulation"}[k] for k in fmu.kinds)
    c = itf.compiled
    print(f"FMU (FMI 2.0, {kinds}) of the {model} model: {path}", file=stream)
    print(f"  inputs ({itf.n_inputs}): {', '.join(itf.inputs) or 'none'}", file=stream)
    print(f"  outputs ({len(itf.outputs)}): {', '.join(itf.outputs) or 'none'}", file=stream)
    print(f"  states ({c.n_model_states}): {', '.join(c.state_names) or 'none'}", file=stream)
    print(
        f"  tunable parameters: {itf.n_parameters}; algebraic loop unknowns solved inside: "
        f"{len(c.tear_names)}; event indicators (switches): {len(c.sorted.model.flat.modes)}",
        file=stream,
    )
    print(f"  {len(fmu.archive) / 1024:.0f} KiB, GUID {fmu.guid}", file=stream)
