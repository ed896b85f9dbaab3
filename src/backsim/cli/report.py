"""``backsim report DIR``: one self-contained HTML page for an output folder.

Argparse only: the page is built by :mod:`backsim.studies.report`. A folder or file it
cannot use ends in a :class:`backsim.studies.report.FolderError`, a
:class:`backsim.errors.BacksimError` whose message names the file; the command line
shows it as its one-paragraph error (exit code 2).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``report`` command to the ``backsim`` command line (``subparsers``: what
    ``ArgumentParser.add_subparsers`` returns)."""
    p = subparsers.add_parser(
        "report",
        help="one self-contained HTML page for an output folder",
        description="Build DIR/report.html from what the folder holds (the output of "
        "run, compare, sweep or optimize): interactive plots of the time series with a "
        "selector for any variable, energies per phase, the sweep, the Pareto front and "
        "the violations. The page works offline (plotly's JavaScript is inlined).",
    )
    p.add_argument("folder", type=Path, metavar="DIR", help="an output folder of backsim")
    p.add_argument(
        "--open",
        action="store_true",
        help="open the page in a web browser (default: only write it)",
    )
    p.set_defaults(command=_command)


def _command(args: argparse.Namespace) -> int:
    """Write the page, print its path, open it if asked; returns the exit code 0."""
    from backsim.studies.report import write_report

    path = write_report(args.folder)
    print(path)
    if args.open:
        import webbrowser

        webbrowser.open(path.resolve().as_uri())
    return 0
