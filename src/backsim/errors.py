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

__all__ = ["BacksimError", "BacksimWarning"]


class BacksimError(Exception):
    """An error of backsim: the model, the case, an input or a run cannot be used as it
    is. The message names the file, key, component, equation or variable values and
    says what to do."""


class BacksimWarning(UserWarning):
    """A warning of backsim: the run goes on, the message says what to look at."""
