"""The base of every error backsim raises, and of every warning it gives.

Every exception the product raises for the user to act on derives from
:class:`BacksimError`, so a notebook or a script catches all of them with one clause::

    try:
        result = bs.simulate(model, "2 s")
    except bs.BacksimError as err:
        print(err)          # one paragraph: where, what, what to do

The classes below it keep a builtin base beside it where callers may expect one
(``BuildError`` is a ``ValueError``, ``SimulationError`` a ``RuntimeError``,
``OutputFolderError`` an ``OSError``), so older ``except ValueError`` code still works.

Two things are deliberately *not* errors: a stop by the user (SIGINT, SIGTERM), which
is :class:`backsim.interrupts.Interrupted`, a ``KeyboardInterrupt`` that ``except
Exception`` lets through; and the private signals a study uses for its own control
flow inside one module.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = ["BacksimError", "BacksimWarning", "did_you_mean"]


class BacksimError(Exception):
    """An error of backsim: the model, the case, an input or a run cannot be used as it
    is. The message names the file, key, component, equation or variable values and
    says what to do."""


class BacksimWarning(UserWarning):
    """A warning of backsim: the run goes on, the message says what to look at."""


def did_you_mean(name: str, choices: Iterable[str]) -> str:
    """The hint a message ends with for a misspelled ``name``.

    Parameters
    ----------
    name:
        The name as the user wrote it (``"A_q"``).
    choices:
        The names that would have been understood.

    Returns
    -------
    str
        ``"; did you mean A_p or A_r?"`` with the up to three ``choices`` closest to
        ``name`` (closest first), or ``""`` when none is close, so a message reads
        ``f"unknown parameter {name!r}{did_you_mean(name, names)}"`` either way.
    """
    close = difflib.get_close_matches(name, [str(c) for c in choices], n=3, cutoff=0.6)
    return f"; did you mean {' or '.join(close)}?" if close else ""
