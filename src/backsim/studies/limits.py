"""The limits of a case as its outputs name them.

The simulator resolves every limit once (:mod:`backsim.simulate.limits`): the
``min``/``max`` the model declares (source ``"model"``) and the case file's ``[limits]``,
which :func:`backsim.studies.evaluate.build_simulator` hands to ``build(limits=...)``
(source ``"limits"``), on the preferred name of each quantity, for each run's
parameters (``result.bounds``). A study's outputs call the latter ``"case"`` and give
them the case file's label; :func:`case_bounds` does that renaming and nothing else.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace

from backsim.simulate.limits import Aliases, Bound
from backsim.studies.case import Limit

__all__ = ["case_bounds"]


def case_bounds(
    bounds: Iterable[Bound], limits: Iterable[Limit], aliases: Aliases
) -> tuple[Bound, ...]:
    """``bounds`` (a run's ``result.bounds``) with the source ``"limits"`` named
    ``"case"`` (first, before ``"model"``) and the label of the case's limit (else the
    model's description), the case's bounds first in the order of its ``[limits]``.

    ``limits`` are the case's ``[limits]`` that were passed to ``build(limits=...)``;
    ``aliases`` the simulator's (``sim.aliases``), to find a limit declared on an alias.
    """
    order: dict[tuple[str, str], tuple[int, str]] = {}
    for lim in limits:
        shown, sign = aliases.preferred(lim.variable)  # variable = sign * shown
        for side, raw in (("lower", lim.lower), ("upper", lim.upper)):
            if raw is not None:
                if sign < 0:
                    side = "upper" if side == "lower" else "lower"
                order.setdefault((shown, side), (len(order), lim.label))
    out = []
    for b in bounds:
        if "limits" in b.sources:
            _, label = order.get((b.variable, b.side), (0, ""))
            sources = ("case", *(s for s in b.sources if s != "limits"))
            b = replace(b, sources=sources, label=label or b.label)
        out.append(b)

    def rank(b: Bound) -> tuple[int, int]:
        if "case" in b.sources:
            return (0, order.get((b.variable, b.side), (len(order), ""))[0])
        return (1, 0)

    return tuple(sorted(out, key=rank))
