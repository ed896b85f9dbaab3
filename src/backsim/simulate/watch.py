"""What a run watches between output points: variables whose extremes are located and
limits whose crossings are located, by the integrator's root finding.

Every result name maps to an output of the compiled model and a sign (an eliminated
alias ``a = -b`` is the output of ``b`` negated). The watched variables are the states,
the freed inputs, every variable with a limit and ``options.watch``; the watched limits
are the ``min``/``max`` the model declares and ``options.limits``, each kept once per
output, side and value.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from backsim.compiler.codegen import CompiledModel
from backsim.compiler.errors import BuildError
from backsim.errors import did_you_mean
from backsim.simulate.functions import RootLayout
from backsim.simulate.limits import Aliases, Bound, DeclaredLimit, resolve_limits
from backsim.simulate.options import SimulationOptions

__all__ = ["Watch", "WatchedLimit", "name_index", "resolved_bounds"]

#: A watched limit: (variable, side "lower"/"upper", value [SI] or parameter name).
WatchedLimit = tuple[str, str, float | str]


def name_index(
    output_names: Sequence[str], aliases: Sequence[tuple[str, str, float]]
) -> dict[str, tuple[int, float]]:
    """Every result name -> (output index, sign): the outputs, and the eliminated
    ``aliases`` (alias, target, sign) of outputs."""
    names = {n: (i, 1.0) for i, n in enumerate(output_names)}
    for alias, target, sign in aliases:
        if target in names and alias not in names:
            i, s = names[target]
            names[alias] = (i, s * sign)
    return names


@dataclass(frozen=True, eq=False)
class Watch:
    """The watched variables and limits of a simulator (fixed at build time).

    ``names``: every result name -> (output index, sign); ``watched``: the variables
    whose extremes are located, with their output indices and signs; ``bounds``: the
    watched limits; ``aliases``: names that stand for the same quantity (limits are
    reported on the preferred one)."""

    names: Mapping[str, tuple[int, float]]
    watched: tuple[str, ...]
    watched_index: np.ndarray
    watched_sign: np.ndarray
    bounds: tuple[WatchedLimit, ...]
    aliases: Aliases

    @classmethod
    def of(
        cls, compiled: CompiledModel, info: Mapping[str, Any], options: SimulationOptions
    ) -> Watch:
        """What a simulator of ``compiled`` with ``options`` watches; raises BuildError
        for a watched or limited variable the model does not have, or a limit naming a
        parameter it does not have."""
        names = name_index(compiled.output_names, info.get("aliases", ()))
        watched = _watched_names(compiled, info, options, names)
        return cls(
            names=names,
            watched=tuple(watched),
            watched_index=np.array([names[n][0] for n in watched], dtype=int),
            watched_sign=np.array([names[n][1] for n in watched], dtype=float),
            bounds=_bounds(compiled, options, names),
            aliases=Aliases.of_flat(compiled.sorted.model.flat),
        )

    def layout(self, compiled: CompiledModel) -> RootLayout:
        """The root functions of ``compiled`` (one state set) for these watches."""
        return RootLayout(
            modes=len(compiled.sorted.model.flat.modes),
            bounds=tuple(
                (*self.names[v], 1.0 if side == "lower" else -1.0) for v, side, _ in self.bounds
            ),
            extremes=tuple(zip(self.watched_index.tolist(), self.watched_sign.tolist())),
            singular=len(compiled.singular_watch_labels),
            selection=len(compiled.state_watch_labels),
        )

    def bound_values(self, parameters: Mapping[str, float]) -> np.ndarray:
        """The values of the watched limits [SI] with ``parameters`` (name -> SI)."""
        return np.array(
            [parameters[raw] if isinstance(raw, str) else float(raw) for _, _, raw in self.bounds]
        )


def resolved_bounds(
    compiled: CompiledModel,
    options: SimulationOptions,
    units: Mapping[str, str],
    aliases: Aliases,
    p: np.ndarray,
) -> tuple[Bound, ...]:
    """The limits of a run with parameter vector ``p`` [SI]: every variable's declared
    min/max (source ``"model"``) and ``options.limits`` (``"limits"``), with their
    values, on the preferred name of each quantity."""
    flat = compiled.sorted.model.flat
    declared = []
    for info in (*flat.variables, *(a.info for a in flat.aliases)):
        for side, raw in (("lower", info.min), ("upper", info.max)):
            if raw is not None:
                declared.append(DeclaredLimit(info.name, side, raw, "model", info.description))
    for name, lower, upper in options.limits:
        for side, raw in (("lower", lower), ("upper", upper)):
            if raw is not None:
                declared.append(DeclaredLimit(name, side, raw, "limits"))
    values = dict(zip(compiled.parameter_names, p.tolist()))
    return resolve_limits(declared, units, values, aliases)


def _watched_names(
    c: CompiledModel,
    info: Mapping[str, Any],
    options: SimulationOptions,
    names: Mapping[str, tuple[int, float]],
) -> list[str]:
    """States, freed inputs, variables with limits and ``options.watch``, once each
    (the first name of each output)."""
    flat = c.sorted.model.flat
    wanted = list(c.state_names) + list(info.get("freed_inputs", ()))
    for var in (*flat.variables, *(a.info for a in flat.aliases)):
        if var.min is not None or var.max is not None:
            wanted.append(var.name)
    wanted += [v for v, _, _ in options.limits]
    for name in options.watch:
        if name not in names:
            raise BuildError(_unknown(name, "watch", names))
        wanted.append(name)
    seen: set[int] = set()
    out = []
    for name in wanted:
        if name not in names:
            continue
        i = names[name][0]
        if i not in seen:
            seen.add(i)
            out.append(name)
    return out


def _bounds(
    c: CompiledModel, options: SimulationOptions, names: Mapping[str, tuple[int, float]]
) -> tuple[WatchedLimit, ...]:
    """Every watched limit as (variable, side, number or parameter name)."""
    flat = c.sorted.model.flat
    found: list[tuple[str, str, float | str | None]] = []
    for info in (*flat.variables, *(a.info for a in flat.aliases)):
        if info.name in names:
            found += [(info.name, "lower", info.min), (info.name, "upper", info.max)]
    params = set(c.parameter_names)
    for name, lower, upper in options.limits:
        if name not in names:
            raise BuildError(_unknown(name, "limits", names))
        for side, raw in (("lower", lower), ("upper", upper)):
            if isinstance(raw, str) and raw not in params:
                raise BuildError(
                    f"limits: the {side} limit of {name} names {raw!r}, which is not a "
                    f"parameter; the parameters are {', '.join(sorted(params))}"
                )
            found.append((name, side, raw))
    out: dict[tuple[int, float, str, object], WatchedLimit] = {}
    for name, side, raw in found:
        if raw is None:
            continue
        i, sign = names[name]
        out.setdefault((i, sign, side, raw), (name, side, raw))
    return tuple(out.values())


def _unknown(name: str, key: str, names: Mapping[str, object]) -> str:
    return f"{key}: no variable {name!r} in the model{did_you_mean(name, names)}"
