"""The compiler's passes, in order, as named steps (walked by
:func:`backsim.compiler.compile_model`).

Each pass reads what the earlier ones made and leaves its own product on the
:class:`Build`; each is timed under its name (what ``backsim check`` shows as "compile
time by pass", in this order), except the quick checks marked untimed. A pass that fails
inside a numerical library ends the build with a :class:`BuildError` naming the pass,
never with the library's traceback.

========================  ==========================================================
``flatten``               components and connections into one flat equation list
``units``                 units read, each equation dimensionally consistent (skipped
                          with ``check_units=False``)
``aliases``               ``a = b`` and ``a = -b`` eliminated
``modes``                 non-smooth functions locked into modes (events)
``structure``             a perfect matching of equations and unknowns, or why not
``pantelides``            index reduction, checked for cancellations (pass 4, 4b)
``derivative_counts``     the known signals have the derivatives asked for (untimed)
``smoothness``            no jump, and kinks warned of, on the differentiation path
                          (untimed)
``dummy_derivatives``     states and dummy derivatives chosen (pass 5)
``blt``                   block-lower-triangular order and tearing (pass 6)
``codegen``               CasADi functions of the index-1 DAE (pass 7)
========================  ==========================================================
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from backsim.compiler.aliases import eliminate_aliases
from backsim.compiler.blt import sort_blocks
from backsim.compiler.codegen import CompiledModel, generate
from backsim.compiler.conversion import Cancellation, convert_cancellations
from backsim.compiler.dimensions import check_dimensions
from backsim.compiler.discontinuities import lock_modes
from backsim.compiler.dummy_derivatives import select_states
from backsim.compiler.errors import BuildError, internal_error_text, raised_outside
from backsim.compiler.flatten import flatten
from backsim.compiler.ir import FlatModel, IndexOneModel, ReducedModel, SortedModel
from backsim.compiler.pantelides import check_derivative_counts
from backsim.compiler.smoothness import Finding, check_smoothness
from backsim.compiler.structure import check_structure
from backsim.model.model import Model

__all__ = ["Build", "Pass", "PASSES", "reselect_states"]

#: Frames between a pass function and the caller of ``compile_model`` (the pass,
#: :meth:`Pass.apply`, ``compile_model``): where the build's warnings point.
_CALLER = 3


@dataclass(eq=False)
class Build:
    """A model on its way through the passes. A product is there once its pass ran."""

    model: Model
    #: How the initial problem is posed (:data:`backsim.compiler.codegen.INIT_MODES`).
    init: str = "steady"
    #: Start time [s]: known signals are evaluated there, pivots proven for t >= t0.
    t0: float = 0.0
    #: Whether units are read and equations checked for dimensional consistency.
    check_units: bool = True
    #: Seconds each timed pass took, by its name, in the order they ran.
    timings: dict[str, float] = field(default_factory=dict)
    #: Conversions applied because highest derivatives cancelled (pass 4b).
    cancellations: tuple[Cancellation, ...] = ()
    #: Kinks on the differentiation path (warned of).
    findings: tuple[Finding, ...] = ()
    flat: FlatModel = field(init=False, repr=False)
    reduced: ReducedModel = field(init=False, repr=False)
    index1: IndexOneModel = field(init=False, repr=False)
    sorted: SortedModel = field(init=False, repr=False)
    compiled: CompiledModel = field(init=False, repr=False)


@dataclass(frozen=True)
class Pass:
    """One step of the compiler: ``run`` takes the build one product further."""

    name: str
    run: Callable[[Build], None]
    #: Whether its time is kept in :attr:`Build.timings` (a quick check is not).
    timed: bool = True

    def apply(self, build: Build) -> None:
        """Run the pass on ``build``, timed; a library's error becomes a BuildError."""
        tic = time.perf_counter()
        try:
            self.run(build)
        except Exception as err:
            if raised_outside(err):  # never a raw numpy/CasADi traceback
                raise BuildError(internal_error_text(err, f"the {self.name} pass")) from None
            raise
        if self.timed:
            build.timings[self.name] = time.perf_counter() - tic


def _flatten(build: Build) -> None:
    build.flat = flatten(build.model)


def _units(build: Build) -> None:
    if build.check_units:
        check_dimensions(build.flat)


def _aliases(build: Build) -> None:
    build.flat = eliminate_aliases(build.flat)


def _modes(build: Build) -> None:
    build.flat = lock_modes(build.flat)


def _structure(build: Build) -> None:
    build.flat = check_structure(build.flat)


def _pantelides(build: Build) -> None:
    build.reduced, build.cancellations = convert_cancellations(build.flat, t0=build.t0)


def _derivative_counts(build: Build) -> None:
    check_derivative_counts(build.reduced)


def _smoothness(build: Build) -> None:
    build.findings = check_smoothness(build.reduced, stacklevel=_CALLER + 1)


def _dummy_derivatives(build: Build) -> None:
    build.index1 = select_states(build.reduced, build.t0)


def _blt(build: Build) -> None:
    build.sorted = sort_blocks(build.index1, build.t0)


def _codegen(build: Build) -> None:
    build.compiled = generate(build.sorted, build.init)


#: The passes in the order :func:`backsim.compiler.compile_model` runs them.
PASSES: tuple[Pass, ...] = (
    Pass("flatten", _flatten),
    Pass("units", _units),
    Pass("aliases", _aliases),
    Pass("modes", _modes),
    Pass("structure", _structure),
    Pass("pantelides", _pantelides),
    Pass("derivative_counts", _derivative_counts, timed=False),
    Pass("smoothness", _smoothness, timed=False),
    Pass("dummy_derivatives", _dummy_derivatives),
    Pass("blt", _blt),
    Pass("codegen", _codegen),
)


def reselect_states(
    compiled: CompiledModel,
    point: Mapping[str, float],
    generated: Mapping[frozenset, CompiledModel] | None = None,
    preferences: bool = True,
) -> CompiledModel | None:
    """The same model with its dummy derivatives chosen at ``point`` (symbol name ->
    value), generated like the original: the last three passes again; None if that
    choice is the present one.

    ``generated``: models already generated, by their dummy derivatives (reused).
    ``preferences``: honour ``state_select`` (where that choice is the present one, the
    choice by conditioning alone is tried); False: by conditioning alone.
    Used during a run when the present choice becomes ill-conditioned (dynamic state
    selection, :mod:`backsim.compiler.dummy_derivatives`).
    """
    model = compiled.sorted.model
    index1 = select_states(model.reduced, point=dict(point), preferences=preferences)
    if index1.dummies == model.dummies and preferences:
        # The preferred choice is the present one, but a watch said another set is far
        # better conditioned here: the preference yields (Mattsson-Soderlind by
        # conditioning alone).
        index1 = select_states(model.reduced, point=dict(point), preferences=False)
    if index1.dummies == model.dummies:
        return None
    if generated is not None and index1.dummies in generated:
        return generated[index1.dummies]
    return generate(sort_blocks(index1, compiled.sorted.t0), compiled.init_mode)
