"""Errors raised when a model cannot be built; every message is in the user's names."""

from __future__ import annotations

__all__ = ["BuildError", "StructuralError", "DerivativeError", "StateSelectionError"]


class BuildError(ValueError):
    """The model cannot be compiled; the message says where and what to do."""

    def __init__(
        self,
        message: str,
        *,
        equations: tuple[str, ...] = (),
        variables: tuple[str, ...] = (),
    ):
        super().__init__(message)
        #: Descriptions of the offending equations.
        self.equations = equations
        #: Names of the offending variables.
        self.variables = variables


class StructuralError(BuildError):
    """Structurally singular: some equations over- or under-determine some variables."""


class DerivativeError(BuildError):
    """A known signal must be differentiated more often than its source supplies."""


class StateSelectionError(BuildError):
    """No valid dummy-derivative selection at the initial point."""
