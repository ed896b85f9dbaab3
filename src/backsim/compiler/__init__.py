"""The compiler: a model in, an index-1 DAE as CasADi functions out.

One module per pass, each a function from one plain data structure to the next
(:mod:`backsim.compiler.ir`)::

    flatten -> eliminate_aliases -> check_structure -> reduce_index
    (checked numerically, with conversions: convert_cancellations)
    -> check_derivative_counts -> select_states -> sort_blocks -> generate
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field

from backsim.compiler.aliases import eliminate_aliases
from backsim.compiler.blt import sort_blocks
from backsim.compiler.codegen import CompiledModel, generate
from backsim.compiler.conversion import Cancellation, convert_cancellations
from backsim.compiler.discontinuities import lock_modes
from backsim.compiler.dummy_derivatives import select_states
from backsim.compiler.errors import (
    BuildError,
    DerivativeError,
    StructuralError,
    internal_error_text,
    raised_outside,
)
from backsim.compiler.flatten import flatten
from backsim.compiler.ir import derivative_name
from backsim.compiler.pantelides import check_derivative_counts, reduce_index
from backsim.compiler.smoothness import Finding, check_smoothness
from backsim.compiler.structure import check_structure
from backsim.model.model import Model

__all__ = [
    "compile_model",
    "Compilation",
    "BuildError",
    "StructuralError",
    "DerivativeError",
    "flatten",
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


@dataclass(frozen=True, eq=False)
class Compilation:
    """A compiled model with what the passes found (for ``backsim check``)."""

    compiled: CompiledModel
    timings: dict[str, float] = field(default_factory=dict)
    findings: tuple[Finding, ...] = ()
    #: Conversions applied because highest derivatives cancelled (pass 4b).
    cancellations: tuple[Cancellation, ...] = ()

    @property
    def build_s(self) -> float:
        return sum(self.timings.values())

    def info(self) -> dict:
        """Names the simulator needs for results: aliases, units, prescribed signals."""
        flat = self.compiled.sorted.model.flat
        aliases = []
        for al in flat.aliases:
            target = flat.variables[al.variable].name
            for k in range(len(flat.symbols[al.variable])):
                aliases.append((derivative_name(al.name, k), derivative_name(target, k), al.sign))
        units = {v.name: v.unit for v in flat.variables}
        units.update({al.name: al.info.unit for al in flat.aliases})
        prescribed = [flat.variables[k.variable].name for k in flat.known]
        known = flat.known_index
        outputs = []
        for ks in flat.known:
            # Every name of the known variable, without the source block's own output.
            names = [flat.variables[ks.variable]] + [
                a.info for a in flat.aliases if a.variable == ks.variable
            ]
            driven = [v for v in names if ks.origin == "prescribed" or v.component != ks.origin]
            if any(v.causality != "input" for v in driven):
                outputs.append(next(v.name for v in driven if v.causality != "input"))
        freed = [
            v.name
            for i, v in enumerate(flat.variables)
            if v.causality == "input" and i not in known
        ]
        freed += [
            a.name for a in flat.aliases if a.info.causality == "input" and a.variable not in known
        ]
        return {
            "aliases": aliases,
            "units": units,
            "prescribed": prescribed,
            "prescribed_outputs": outputs,
            "freed_inputs": freed,
            "backward": bool(outputs),
        }

    def report(self) -> dict:
        """Structure of the compiled model: states, derivative counts, loops."""
        c = self.compiled
        model = c.sorted.model
        flat = model.flat
        outputs = set(self.info()["prescribed_outputs"])
        return {
            "states": list(c.state_names),
            "differentiated": {
                flat.variables[k.variable].name: {
                    "times": model.reduced.known_orders.get(k.variable, 0),
                    # Of a prescribed output: how often it is differentiated before the
                    # freed inputs appear, after the conversions (pass 4b).
                    "relative_degree": (
                        model.reduced.known_orders.get(k.variable, 0)
                        if flat.variables[k.variable].name in outputs
                        else None
                    ),
                    "supplied": k.signal.supplies,
                    "source": k.signal.describe(),
                }
                for k in flat.known
            },
            "equations": len(model.equations),
            "original_equations": len(model.reduced.differentiations),
            "dummy_derivatives": sorted(flat.node_name(n) for n in model.dummies),
            "blocks": len(c.sorted.blocks),
            "loops": [
                {
                    "size": b.size,
                    "tears": [flat.node_name(n) for n in b.tears],
                    "unknowns": [flat.node_name(n) for n in b.unknowns],
                }
                for b in c.sorted.blocks
                if b.tears
            ],
            "warnings": [f.message for f in self.findings]
            + [c.message for c in self.cancellations],
            "cancellations": [
                {"replaced": c.replaced, "by": c.combination, "cancelled": list(c.cancelled)}
                for c in self.cancellations
            ],
            "timings_s": dict(self.timings),
        }


def reselect_states(
    compiled: CompiledModel,
    point: Mapping[str, float],
    generated: Mapping[frozenset, CompiledModel] | None = None,
    preferences: bool = True,
) -> CompiledModel | None:
    """The same model with its dummy derivatives chosen at ``point`` (symbol name ->
    value), generated like the original; None if that choice is the present one.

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


def compile_model(model: Model, *, init: str = "steady", t0: float = 0.0) -> Compilation:
    """Run every pass on ``model``; raises :class:`BuildError` with a clear message."""
    timings: dict[str, float] = {}

    def timed(name, fn, *args, **kw):  # type: ignore[no-untyped-def]
        tic = time.perf_counter()
        try:
            out = fn(*args, **kw)
        except Exception as err:
            if raised_outside(err):  # never a raw numpy/CasADi traceback
                raise BuildError(internal_error_text(err, f"the {name} pass")) from None
            raise
        timings[name] = time.perf_counter() - tic
        return out

    flat = timed("flatten", flatten, model)
    flat = timed("aliases", eliminate_aliases, flat)
    flat = timed("modes", lock_modes, flat)
    flat = timed("structure", check_structure, flat)
    reduced, cancellations = timed("pantelides", convert_cancellations, flat, t0=t0)
    check_derivative_counts(reduced)
    findings = check_smoothness(reduced)
    index1 = timed("dummy_derivatives", select_states, reduced, t0)
    sorted_model = timed("blt", sort_blocks, index1, t0)
    compiled = timed("codegen", generate, sorted_model, init)
    return Compilation(compiled, timings, findings, cancellations)
