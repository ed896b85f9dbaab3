"""The ``backsim`` parser, its entry point and what each way of ending exits with.

Each command lives in a module of this package with a ``register(subparsers)``
function (:data:`COMMANDS`). Exit codes: 0 done; 2 a mistake for the user to fix (any
:class:`backsim.errors.BacksimError`: the case, the model, a failed simulation, the
output folder; or a usage error) or a file that cannot be read or written, in one
paragraph on stderr; 130 and 143 a stop by SIGINT (Ctrl-C) or SIGTERM, with one line on
stderr that says what was kept.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from backsim import __version__, interrupts
from backsim.cli.printing import reset_notes
from backsim.errors import BacksimError

__all__ = ["COMMANDS", "EXIT_SIGINT", "EXIT_SIGTERM", "EXIT_USER_ERROR", "entry", "main", "parser"]

#: The exit code of a mistake for the user to fix (and of a usage error).
EXIT_USER_ERROR = 2
#: Exit codes after SIGINT and SIGTERM (128 + the signal's number, as shells report).
EXIT_SIGINT = 130
EXIT_SIGTERM = 143
#: The modules of the commands, in the order ``backsim --help`` lists them; each has a
#: ``register(subparsers)`` function that adds its command.
COMMANDS = (
    "backsim.cli.run",
    "backsim.cli.compare",
    "backsim.cli.check",
    "backsim.cli.sweep",
    "backsim.cli.optimize",
    "backsim.cli.track",
    "backsim.cli.report",
    "backsim.cli.export",
)


def parser() -> argparse.ArgumentParser:
    """The ``backsim`` parser with every command of :data:`COMMANDS`; a parsed command
    line has ``command``, the function that runs it (it returns the exit code)."""
    p = argparse.ArgumentParser(
        prog="backsim",
        description="Backward simulation of mechatronic drives: prescribe the duty cycle, "
        "get what the drive must do. A study is described by a TOML case file "
        "(see docs/case-files.md).",
    )
    p.add_argument("--version", action="version", version=f"backsim {__version__}")
    sub = p.add_subparsers(title="commands", metavar="COMMAND")
    for module in COMMANDS:
        importlib.import_module(module).register(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default: ``sys.argv[1:]``); returns the exit code.

    SIGINT (Ctrl-C) and SIGTERM stop the command within a second: what is finished is
    kept, one line on stderr says where, and the exit code is 130 or 143 (a second
    signal ends the process at once)."""
    with interrupts.handling():
        try:
            p = parser()
            reset_notes()
            try:
                args = p.parse_args(argv)
            except SystemExit as exc:  # --help, or a usage error already printed by argparse
                return int(exc.code or 0)
            if not hasattr(args, "command"):
                p.print_help(sys.stderr)
                return EXIT_USER_ERROR
            try:
                return int(args.command(args))
            except BacksimError as err:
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
    """Say ``message`` as ``backsim: error: ...``, the user's exit code. A message of
    one sentence is one line; a list (the equations whose units clash, the unmatched
    variables) keeps its lines and their indent, each line's spacing tidied."""
    lines = [line for line in message.splitlines() if line.strip()] or [""]
    tidy = [line[: len(line) - len(line.lstrip())] + " ".join(line.split()) for line in lines]
    text = "\n".join([tidy[0].strip(), *tidy[1:]])
    print(f"backsim: error: {text}", file=sys.stderr)
    return EXIT_USER_ERROR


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
