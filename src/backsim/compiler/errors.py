"""Errors raised when a model cannot be built; every message is in the user's names."""

from __future__ import annotations

import traceback
from pathlib import Path

from backsim.errors import BacksimError

_PACKAGE = Path(__file__).resolve().parents[1]

__all__ = [
    "BuildError",
    "StructuralError",
    "DerivativeError",
    "StateSelectionError",
    "DimensionError",
    "UnitDeclarationError",
    "GraphError",
    "NonFiniteMatrixError",
    "raised_outside",
    "internal_error_text",
]


class BuildError(BacksimError, ValueError):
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


class GraphError(BacksimError, ValueError):
    """A graph algorithm of the compiler was given a graph it cannot work on (no perfect
    matching where one is needed, a column out of range); the pass that called it
    decides what that means for the model."""


class NonFiniteMatrixError(BacksimError, FloatingPointError):
    """A numeric check of the compiler met a matrix with non-finite entries (the model
    evaluates to inf or nan at the sampled point)."""


class StructuralError(BuildError):
    """Structurally singular: some equations over- or under-determine some variables."""


class DerivativeError(BuildError):
    """A known signal must be differentiated more often than its source supplies."""


class StateSelectionError(BuildError):
    """No valid dummy-derivative selection at the initial point."""


class DimensionError(BuildError):
    """Equations whose terms have different physical dimensions (``k*v`` where ``k*x``
    was meant); the message names each equation, both dimensions and the units declared."""


class UnitDeclarationError(BuildError):
    """A variable or parameter declares a unit backsim cannot read (``unit="banana"``);
    the message names each, its component, the unit and the closest spelling."""


def raised_outside(err: BaseException) -> bool:
    """Whether ``err`` was raised inside a library backsim calls (numpy, scipy, CasADi)
    rather than by backsim itself: the innermost frame of its traceback is not ours.

    Those must never reach the user as they are; backsim's own exceptions (also plain
    ``KeyError``/``ValueError`` with a message for the user) pass unchanged.
    """
    if isinstance(err, (KeyboardInterrupt, SystemExit, GeneratorExit)):
        return False
    if isinstance(err, (RecursionError, MemoryError)):
        return True  # a model too large for a recursive algorithm: never a raw traceback
    frames = traceback.extract_tb(err.__traceback__)
    if not frames:
        return False
    return not Path(frames[-1].filename).resolve().is_relative_to(_PACKAGE)


def internal_error_text(err: BaseException, stage: str) -> str:
    """The message for a library error that escaped ``stage``: what, where, what to do."""
    frames = traceback.extract_tb(err.__traceback__)
    ours = [f for f in frames if Path(f.filename).resolve().is_relative_to(_PACKAGE)]
    where = f" (in backsim/{Path(ours[-1].filename).name}:{ours[-1].lineno})" if ours else ""
    text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    if len(text) > 300:
        text = text[:297] + "..."
    return (
        f"{stage} failed in a numerical library{where}: {text}. This is a gap in backsim's "
        "checks, not in your model's notation: please report it with the model; meanwhile "
        "check the equations and start values named in earlier messages."
    )
