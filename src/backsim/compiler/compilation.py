"""The result of a build: the compiled model with what the passes found on the way.

:class:`Compilation` is what :func:`backsim.compiler.compile_model` returns: the
simulator takes the compiled model and the names it needs for results (:meth:`info`),
``backsim check`` shows the structure (:meth:`report`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from backsim.compiler.codegen import CompiledModel
from backsim.compiler.conversion import Cancellation
from backsim.compiler.ir import derivative_name
from backsim.compiler.smoothness import Finding

__all__ = ["Compilation"]


@dataclass(frozen=True, eq=False)
class Compilation:
    """A compiled model with what the passes found (for ``backsim check``)."""

    compiled: CompiledModel
    #: Seconds each timed pass took, by its name, in the order of
    #: :data:`backsim.compiler.pipeline.PASSES`.
    timings: dict[str, float] = field(default_factory=dict)
    #: Kinks on the differentiation path (each warned of during the build).
    findings: tuple[Finding, ...] = ()
    #: Conversions applied because highest derivatives cancelled (pass 4b).
    cancellations: tuple[Cancellation, ...] = ()

    @property
    def build_s(self) -> float:
        """Seconds the timed passes took together."""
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
