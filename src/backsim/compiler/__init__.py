"""The compiler: a model in, an index-1 DAE as CasADi functions out.

One module per pass, each a function from one plain data structure to the next
(:mod:`backsim.compiler.ir`); :mod:`backsim.compiler.pipeline` lists them in order and
:func:`compile_model` walks them::

    flatten -> check_dimensions -> eliminate_aliases -> lock_modes -> check_structure
    -> reduce_index (checked numerically, with conversions: convert_cancellations)
    -> check_derivative_counts -> check_smoothness -> select_states -> sort_blocks
    -> generate

The matching of equations to unknowns that several passes need is one module,
:mod:`backsim.compiler.matching`; the result of a build is a :class:`Compilation`.
"""

from __future__ import annotations

from backsim.compiler.aliases import eliminate_aliases
from backsim.compiler.blt import sort_blocks
from backsim.compiler.codegen import generate
from backsim.compiler.compilation import Compilation
from backsim.compiler.conversion import Cancellation, convert_cancellations
from backsim.compiler.dimensions import check_dimensions
from backsim.compiler.discontinuities import lock_modes
from backsim.compiler.dummy_derivatives import select_states
from backsim.compiler.errors import (
    BuildError,
    DerivativeError,
    DimensionError,
    StructuralError,
    UnitDeclarationError,
)
from backsim.compiler.flatten import flatten
from backsim.compiler.pantelides import check_derivative_counts, reduce_index
from backsim.compiler.pipeline import PASSES, Build, reselect_states
from backsim.compiler.structure import check_structure
from backsim.model.component import Component
from backsim.model.model import Model

__all__ = [
    "compile_model",
    "Compilation",
    "BuildError",
    "StructuralError",
    "DerivativeError",
    "DimensionError",
    "UnitDeclarationError",
    "flatten",
    "check_dimensions",
    "eliminate_aliases",
    "lock_modes",
    "check_structure",
    "reduce_index",
    "convert_cancellations",
    "Cancellation",
    "check_derivative_counts",
    "select_states",
    "reselect_states",
    "sort_blocks",
    "generate",
]


def compile_model(
    model: Model, *, init: str = "steady", t0: float = 0.0, check_units: bool = True
) -> Compilation:
    """Run every pass on ``model`` (:data:`backsim.compiler.pipeline.PASSES`, in order).

    Parameters
    ----------
    model:
        The model to compile.
    init:
        How the initial problem is posed: ``"steady"`` (state derivatives zero, except
        for variables declared ``fixed=True``) or ``"start"`` (states at their start
        values).
    t0:
        Start time [s].
    check_units:
        Read every unit and check each equation for dimensional consistency
        (:mod:`backsim.compiler.dimensions`); False skips that for a legacy model whose
        units are wrong or unreadable.

    Returns
    -------
    The compiled model, the seconds each pass took, and what the passes found.

    Raises
    ------
    BuildError
        The model cannot be compiled; the message says where and what to do (its
        subclasses :class:`StructuralError`, :class:`DerivativeError` and others say
        which kind of problem: :class:`DimensionError` and
        :class:`UnitDeclarationError` for the units).
    """
    if not isinstance(model, Model):
        what = "a Component" if isinstance(model, Component) else type(model).__name__
        raise BuildError(
            f"the model to build is {what}, not a Model: wrap the system component as "
            "backsim.Model(component), then prescribe and free its variables on it"
        )
    build = Build(model, init, t0, check_units=check_units)
    for step in PASSES:
        step.apply(build)
    return Compilation(build.compiled, build.timings, build.findings, build.cancellations)
