"""A compiled model with its known signals open: what a linearization is made from.

The code generator (:mod:`backsim.compiler.codegen`) keeps the index-1 DAE as it is
before the known signals are put in, ``compiled.open_dae``::

    x' = f(t, x, z, p, k),    0 = g(t, x, z, p, k),    w = h(t, x, z, p, k)

unscaled, with ``x`` the model's states, ``z`` the tearing variables, ``p`` the
parameters followed by ``t_seg`` and the modes, ``k`` the values of the known signals
and their derivatives (one block per signal) and ``w`` every other node. This module
holds the names and units of all of these and resolves the names a user gives: an input
(a known signal's variable, or an alias of one) and an output (any variable or
derivative the model computes, its known signals and their aliases).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np

from backsim.compiler import Compilation
from backsim.compiler.codegen import CompiledModel
from backsim.compiler.ir import derivative_name
from backsim.errors import did_you_mean
from backsim.model.signal import Signal
from backsim.simulate.errors import LinearizationError
from backsim.simulate.inputs import unknown_name
from backsim.simulate.reference import with_reference
from backsim.simulate.result import per_second_power

__all__ = ["KnownBlock", "OpenModel", "OpenSignal"]


@dataclass(frozen=True, eq=False)
class OpenSignal:
    """A known signal with its reference replaced by the symbol ``reference``: its
    states ``states`` (SX column), their derivatives ``rhs`` and the values it gives the
    model, ``values`` (the variable and its derivatives, an SX column), as functions of
    ``t``, ``t_seg``, the states and the reference; ``leaf`` is the signal replaced."""

    reference: ca.SX
    states: ca.SX
    rhs: ca.SX
    values: ca.SX
    leaf: Signal


@dataclass(frozen=True, eq=False)
class KnownBlock:
    """One known signal: the variable ``name`` [``unit``] it drives, and its values in
    the known vector ``k``, positions ``start`` to ``start + order`` (the variable and
    the derivatives index reduction needs)."""

    name: str
    unit: str
    signal: Signal
    start: int
    order: int

    @property
    def positions(self) -> slice:
        return slice(self.start, self.start + self.order + 1)

    def opened(self, t: ca.SX, t_seg: ca.SX) -> OpenSignal:
        """The signal with its reference as a symbol (:func:`with_reference`).

        Raises :class:`LinearizationError` when its reference cannot be one input, or the
        model needs a derivative of the reference (a response that is not proper)."""
        r = ca.SX.sym(f"reference({self.name})")
        signal, leaf = with_reference(self.signal, r, self.name)
        xs = ca.SX.sym(f"signal({self.name})", signal.n_states)
        rhs = ca.densify(ca.SX(signal.state_rhs(t, t_seg, xs)))
        return OpenSignal(r, xs, rhs, self._derivatives(signal, t, t_seg, xs), leaf)

    def values(self, t: float, t_seg: float, states: np.ndarray) -> np.ndarray:
        """The values the unchanged signal gives at time ``t`` [s] with ``states``."""
        ts, ss = ca.SX.sym("t"), ca.SX.sym("t_seg")
        xs = ca.SX.sym("x", self.signal.n_states)
        known = ca.Function("known", [ts, ss, xs], [self._derivatives(self.signal, ts, ss, xs)])
        return np.asarray(known(t, t_seg, ca.DM(states)), dtype=float).ravel()

    def _derivatives(self, signal: Signal, t: ca.SX, t_seg: ca.SX, xs: ca.SX) -> ca.SX:
        """The values ``signal`` gives the model: the variable and its first ``order``
        derivatives (an SX column)."""
        values = [
            ca.densify(ca.SX(signal.derivative(k, t, t_seg, xs))) for k in range(self.order + 1)
        ]
        return ca.vertcat(*values)


class OpenModel:
    """The open DAE of a compiled model with the names and units of its parts.

    ``state_names``/``state_units``: the model's states ``x``; ``tear_names``: ``z``;
    ``blocks``: the known signals, in the order of ``k``; ``value_names``/
    ``value_units``: ``w`` followed by ``k`` (the order of ``compiled.output_names``).
    """

    def __init__(self, compilation: Compilation) -> None:
        c: CompiledModel = compilation.compiled
        self.compilation = compilation
        self.compiled = c
        model = c.sorted.model
        flat = model.flat
        self.n_states = c.n_model_states
        self.state_names = c.state_names[: self.n_states]
        self.state_units = tuple(
            per_second_power(flat.variables[v].unit, k) for v, k in model.states
        )
        self.tear_names = c.tear_names
        self.tear_units = tuple(
            per_second_power(flat.variables[v].unit, k)
            for v, k in (b for blk in c.sorted.blocks for b in blk.tears)
        )
        self.n_modes = len(flat.modes)
        blocks, start = [], 0
        for ks in flat.known:
            order = model.reduced.known_orders.get(ks.variable, 0)
            var = flat.variables[ks.variable]
            blocks.append(KnownBlock(var.name, var.unit, ks.signal, start, order))
            start += order + 1
        self.blocks = tuple(blocks)
        self.n_known = start
        nodes = sorted(set(model.states) | set(model.unknowns))
        nodes += [(ks.variable, k) for ks, b in zip(flat.known, blocks) for k in range(b.order + 1)]
        assert len(nodes) == len(c.output_names), "open DAE and outputs disagree"
        self.value_names = c.output_names
        self.value_units = tuple(per_second_power(flat.variables[v].unit, k) for v, k in nodes)
        self._value_index = {name: i for i, name in enumerate(self.value_names)}
        #: alias name -> (the name it stands for, sign, unit)
        self.aliases: dict[str, tuple[str, float, str]] = {}
        for al in flat.aliases:
            target = flat.variables[al.variable].name
            for k in range(len(flat.symbols[al.variable])):
                self.aliases[derivative_name(al.name, k)] = (
                    derivative_name(target, k),
                    al.sign,
                    per_second_power(al.info.unit, k),
                )

        #: The symbols of the open DAE: time, states, tears, parameters (with ``t_seg``
        #: and the modes) and known values.
        self.t = ca.SX.sym("t")
        self.x = ca.SX.sym("x", self.n_states)
        self.z = ca.SX.sym("z", len(self.tear_names))
        self.p = ca.SX.sym("p", c.dae["p"].numel())
        self.k = ca.SX.sym("k", self.n_known)
        #: ``t_seg``, the time inside the current segment of the sources.
        self.t_seg = self.p[c.n_parameters]

    def known(self, opened: Mapping[int, OpenSignal]) -> ca.SX:
        """The known vector ``k`` with the values of each block in ``opened`` given by its
        open signal (the others stay the symbols ``self.k``)."""
        parts = [
            opened[i].values if i in opened else self.k[b.positions]
            for i, b in enumerate(self.blocks)
        ]
        return ca.vertcat(*parts) if parts else ca.SX(0, 1)

    def equations(self, known: ca.SX | None = None) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        """``f``, ``g``, ``w`` and the switching functions as expressions of the symbols,
        with ``known`` for ``k`` (default: the symbols ``self.k``)."""
        k = self.k if known is None else known
        f, g, w, s = self.compiled.open_dae(self.t, self.x, self.z, self.p, k)
        return f, g, w, s

    def open(self, block: int) -> OpenSignal:
        """The signal of ``block`` with its reference as a symbol
        (:meth:`KnownBlock.opened`)."""
        return self.blocks[block].opened(self.t, self.t_seg)

    def value(self, name: str) -> tuple[int, float, str]:
        """Position in ``value_names``, sign and unit of the output ``name`` (a variable
        or a derivative of the model, or an alias of one).

        Raises :class:`~backsim.simulate.inputs.UnknownNameError` with the closest
        names."""
        if name in self._value_index:
            i = self._value_index[name]
            return i, 1.0, self.value_units[i]
        if name in self.aliases and self.aliases[name][0] in self._value_index:
            target, sign, unit = self.aliases[name]
            return self._value_index[target], sign, unit
        raise unknown_name("output", name, [*self.value_names, *self.aliases])

    def input(self, name: str) -> tuple[int, float, str]:
        """The known signal block, sign and unit of the input ``name`` (a variable driven
        by a known signal, or an alias of one).

        Raises
        ------
        UnknownNameError
            No variable of the model has this name.
        LinearizationError
            The variable is not driven by a known signal.
        """
        by_name = {b.name: i for i, b in enumerate(self.blocks)}
        target, sign, unit = name, 1.0, ""
        if name in self.aliases:
            target, sign, unit = self.aliases[name]
        if target in by_name:
            block = by_name[target]
            return block, sign, unit or self.blocks[block].unit
        known = [*by_name, *(a for a, (t, _, _) in self.aliases.items() if t in by_name)]
        if name not in self._value_index and name not in self.aliases:
            raise unknown_name("input", name, known)
        raise LinearizationError(
            f"{name} is not an input of the model: no known signal drives it, the model "
            f"computes it{did_you_mean(name, known) or '.'} The inputs are the variables "
            f"given a signal ({', '.join(known) or 'none'}); prescribe {name} "
            "(Model.prescribe) to make it one."
        )
