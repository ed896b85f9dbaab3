"""What the commands print: plain-text tables, numbers, notes and the files written.

Tables are aligned plain text (a header, a rule of dashes, the rows), so that they read
in a terminal and diff well in a log. Numbers have a fixed count of decimals for
energies (:func:`fixed`) and five significant digits for peaks and limits
(:func:`significant`), shown in the case's display units (:func:`displayed`). Warnings
of the model, the build or the study are shown once each, as ``backsim: note:`` lines on
stderr (:func:`notes`).
"""

from __future__ import annotations

import math
import sys
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

from backsim.studies.case import Case, convert

__all__ = [
    "displayed",
    "fixed",
    "note",
    "notes",
    "print_written",
    "reset_notes",
    "significant",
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


def fixed(value: float | None, digits: int = 1) -> str:
    """``value`` with ``digits`` decimals (``"-"`` for None, NaN or an infinity); a
    value that rounds to zero is ``0.0``, never ``-0.0``."""
    if value is None or not math.isfinite(value):
        return "-"
    text = f"{value:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text


def significant(value: float) -> str:
    """A number for peaks and limits: 5 significant digits, an exponent only below
    1e-3 or from 1e6 on in magnitude."""
    if value == 0.0:
        return "0"
    if 1e-3 <= abs(value) < 1e6:
        return f"{value:.5g}"
    return f"{value:.4e}"


def displayed(case: Case, name: str, value: float) -> tuple[str, str]:
    """``value`` of variable ``name`` (in the model's unit) in the case's display unit
    for it: the number as :func:`significant` writes it, and the unit."""
    unit = case.display_unit(name)
    return significant(convert(value, case.unit(name), unit)), unit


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


def print_written(written: Sequence[Path], root: Path, out: TextIO) -> None:
    """The closing lines of a command that wrote files: how many, where, and each path."""
    print(f"\nwrote {len(written)} files to {root}:", file=out)
    for p in written:
        print(f"  {p}", file=out)
