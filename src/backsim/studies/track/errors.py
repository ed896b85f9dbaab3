"""The error of a closed-loop forward run that cannot be set up."""

from __future__ import annotations

from backsim.errors import BacksimError

__all__ = ["TrackError"]


class TrackError(BacksimError, ValueError):
    """A closed loop that cannot be built or designed from the case: its model names a
    variable the loop cannot reach, or the linearization gives no controller (an
    uncontrollable state, poles that cannot be placed). The message names the case's
    key to change where there is one."""
