"""The errors of writing a model: what the modeling language and the component
library raise when a model element is given something it cannot use.

Both keep a builtin base beside :class:`backsim.errors.BacksimError` (a ``ValueError``,
a ``TypeError``), so code written against the builtin classes still catches them.
"""

from __future__ import annotations

from backsim.errors import BacksimError

__all__ = ["ModelError", "ModelTypeError"]


class ModelError(BacksimError, ValueError):
    """A mistake in how a model is written (names the component and what to do)."""


class ModelTypeError(ModelError, TypeError):
    """A model element given an object of the wrong kind: a number or a bool where an
    equation is needed, something other than a variable to ``der()``, a non-Domain as a
    domain."""
