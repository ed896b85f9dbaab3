"""The error of an FMU export that cannot be made as asked."""

from __future__ import annotations

from backsim.errors import BacksimError

__all__ = ["FmuError"]


class FmuError(BacksimError, RuntimeError):
    """The model cannot be exported as an FMU (sources of its own, too many switches),
    the C compiler is missing or fails, or an option is wrong; the message says what
    to do."""
