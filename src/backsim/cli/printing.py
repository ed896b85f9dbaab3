"""What the commands print: plain-text tables, numbers, notes and the files written.

Tables are aligned plain text (a header, a rule of dashes, the rows), so that they read
in a terminal and diff well in a log. Numbers are written by :mod:`backsim.formatting`
(a fixed count of decimals for energies, five significant digits for peaks and
limits), in the case's display units (:func:`displayed`). Warnings
of the model, the build or the study are shown once each, as ``backsim: note:`` lines on
stderr (:func:`notes`).
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

from backsim.formatting import is_noise, significant
from backsim.studies.case import Case, convert

__all__ = [
    "displayed",
    "note",
    "notes",
    "print_written",
    "progress_lines",
    "reset_notes",
    "table",
]


def table(header: Sequence[Sequence[str]], rows: Sequence[Sequence[str]], align: str) -> str:
    """Aligned plain text: the ``header`` rows, a rule, then ``rows``.

    Parameters
    ----------
    header
        The header rows (one or more; the rule follows the last); may be empty.
    rows
        The body rows; a row shorter than the widest has empty cells at its end.
    align
        One letter per column, ``l`` (left) or ``r`` (right); columns beyond it are
        left-aligned.

    Returns
    -------
    str
        The lines joined by newlines, without trailing blanks or a final newline.
    """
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


def displayed(case: Case, name: str, value: float, scale: float | None = None) -> tuple[str, str]:
    """``value`` of variable ``name`` (in the model's unit) in the case's display unit
    for it: the number as :func:`backsim.formatting.significant` writes it (noise
    against ``scale``, in the model's unit, is 0), and the unit."""
    unit = case.display_unit(name)
    shown = convert(value, case.unit(name), unit)
    return significant(0.0 if is_noise(value, scale) else shown), unit


#: Notes shown by the command running now (each is shown once; see :func:`reset_notes`).
_SHOWN: set[str] = set()


def reset_notes() -> None:
    """Forget the notes shown: the next command shows each of its notes again."""
    _SHOWN.clear()


def note(text: str) -> None:
    """Show ``text`` (on one line) as ``backsim: note: ...`` on stderr, unless this
    command has shown it already."""
    line = " ".join(text.split())
    if line not in _SHOWN:
        _SHOWN.add(line)
        print(f"backsim: note: {line}", file=sys.stderr)


@contextmanager
def notes() -> Iterator[None]:
    """Collect the warnings given inside the block and show each as a :func:`note` when
    the block ends (also when it ends with an error: the notes come before the error's
    message)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            for w in caught:
                note(str(w.message))


def progress_lines(quiet: bool) -> Callable[[str], None] | None:
    """The ``progress`` of a study that reports a line of text at a time: each line as
    ``backsim: ...`` on stderr, at once; None (no progress) if ``quiet``."""

    def progress(line: str) -> None:
        print(f"backsim: {line}", file=sys.stderr, flush=True)

    return None if quiet else progress


def print_written(written: Sequence[Path], root: Path, out: TextIO) -> None:
    """The closing lines of a command that wrote files: how many, where, and each path."""
    print(f"\nwrote {len(written)} files to {root}:", file=out)
    for p in written:
        print(f"  {p}", file=out)
