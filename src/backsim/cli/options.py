"""The options that several commands share: one word, one meaning, one default.

Every command that writes files takes ``--out DIR``; every command that builds a model
for simulation takes ``--jit/--no-jit``; every command that writes figures takes
``--no-figures``; every command that prints progress takes ``--quiet``; every command
that runs many simulations takes ``--workers N`` and ``--time-limit S``. The help text
of each says its unit and its default.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from backsim.units import UnitError, to_unit

__all__ = [
    "DEFAULT_OUT",
    "add_case_argument",
    "add_figures_option",
    "add_jit_option",
    "add_out_option",
    "add_quiet_option",
    "add_simulation_options",
    "add_time_limit_option",
    "add_variant_option",
    "add_workers_option",
    "folder_argument",
    "seconds_argument",
    "jit_choice",
    "simulation_overrides",
]

#: The folder written when ``--out`` is not given.
DEFAULT_OUT = Path("backsim-out")


def folder_argument(text: str) -> Path:
    """``--out DIR``: a folder name, not empty (``Path("")`` would be the current
    folder, which a user who typed ``--out ""`` did not mean)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty folder name; name a folder")
    return Path(text)


def seconds_argument(text: str) -> float:
    """A duration [s] on the command line: a number of seconds (``90``) or a quantity
    (``"90 s"``, ``"1.5 min"``, ``"500 ms"``), at least 0."""
    try:
        value = float(text)  # a bare number: seconds
    except ValueError:
        value = None
    try:
        value = to_unit(text if value is None else value, "s")
    except UnitError as err:
        raise argparse.ArgumentTypeError(f"{err}; give seconds, e.g. 60 or '1 min'") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is negative; give a time >= 0 s")
    return value


def add_case_argument(p: argparse.ArgumentParser) -> None:
    """The positional ``CASE``: the case file."""
    p.add_argument("case", type=Path, metavar="CASE", help="the case file (TOML)")


def add_variant_option(p: argparse.ArgumentParser, what: str = "the variant to simulate") -> None:
    """``--variant NAME`` (default: the case's baseline)."""
    p.add_argument("--variant", metavar="NAME", help=f"{what} (default: the case's baseline)")


def add_out_option(p: argparse.ArgumentParser) -> None:
    """``--out DIR``: the folder for the output files."""
    p.add_argument(
        "--out",
        type=folder_argument,
        default=DEFAULT_OUT,
        metavar="DIR",
        help=f"folder for the output files (default: ./{DEFAULT_OUT})",
    )


def add_figures_option(p: argparse.ArgumentParser) -> None:
    """``--no-figures``: write no PNG figures."""
    p.add_argument(
        "--no-figures",
        dest="figures",
        action="store_false",
        help="write no PNG figures (default: write them)",
    )


def add_quiet_option(p: argparse.ArgumentParser) -> None:
    """``--quiet``: no progress on stderr."""
    p.add_argument(
        "--quiet",
        action="store_true",
        help="print no progress on stderr (default: a progress line)",
    )


def add_jit_option(p: argparse.ArgumentParser) -> None:
    """``--jit`` / ``--no-jit``: compiled model code, or the interpreter."""
    p.add_argument(
        "--jit",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="compile the model with gcc (cached on disk) or interpret it (default: "
        "compiled when a C compiler is there, unless BACKSIM_JIT=0)",
    )


def jit_choice(args: argparse.Namespace) -> bool | None:
    """The ``--jit/--no-jit`` choice: True, False or None (not given: automatic)."""
    value = getattr(args, "jit", None)
    return None if value is None else bool(value)


def add_workers_option(p: argparse.ArgumentParser) -> argparse.Action:
    """``--workers N``: processes (default: all cores). Returns the action, so that a
    command can put it in a mutually exclusive group."""
    return p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="processes (default: all cores; 1: no pool; the results do not depend on it)",
    )


def add_time_limit_option(p: argparse.ArgumentParser) -> None:
    """``--time-limit S``: a wall-clock guard of one simulation [s] (default 0: none)."""
    p.add_argument(
        "--time-limit",
        type=seconds_argument,
        default=0.0,
        metavar="S",
        help="last-resort guard: a simulation running longer than S seconds (or a time "
        "with a unit: '2 min') of wall-clock "
        "time counts as failed (default 0: none; with a limit the result can depend on "
        "the machine's load, while the step limit already stops hopeless designs the "
        "same way on every machine)",
    )


def add_simulation_options(p: argparse.ArgumentParser) -> None:
    """The options of a command that runs many simulations, after its own:
    ``--time-limit``, ``--jit/--no-jit``, ``--quiet`` and ``--out``."""
    add_time_limit_option(p)
    add_jit_option(p)
    add_quiet_option(p)
    add_out_option(p)


def simulation_overrides(args: argparse.Namespace) -> dict[str, object]:
    """The settings those options and ``--variant``/``--workers`` give a study, by the
    names the study types read: ``variant``, ``workers``, ``jit`` (None: automatic) and
    ``time_limit_s`` [s] (None: no limit; ``--time-limit 0`` means none)."""
    return {
        "variant": args.variant,
        "workers": args.workers,
        "jit": jit_choice(args),
        "time_limit_s": args.time_limit or None,
    }
