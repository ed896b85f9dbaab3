"""Lookup between CasADi symbols and nodes ``(variable, derivative order)``."""

from __future__ import annotations

import casadi as ca

from backsim.compiler.ir import FlatModel, Node, derivative_name

__all__ = ["SymbolTable"]


class SymbolTable:
    """Maps symbol names to nodes and creates higher-derivative symbols on demand.

    A working structure inside one pass; the passes hand on frozen IR.
    """

    def __init__(self, flat: FlatModel):
        self.names = [v.name for v in flat.variables]
        self.symbols: list[list[ca.SX]] = [list(s) for s in flat.symbols]
        self._node: dict[str, Node] = {}
        for v, syms in enumerate(self.symbols):
            for k, s in enumerate(syms):
                self._node[s.name()] = (v, k)
        self.parameters = {s.name() for s in flat.parameter_symbols}
        self.time_name = flat.time.name()
        self.modes = {m.symbol.name() for m in flat.modes}

    def risky_names(self) -> frozenset[str]:
        """Symbols that may vanish during a run: derivatives and modes."""
        ders = {name for name, (_, k) in self._node.items() if k >= 1}
        return frozenset(ders | self.modes)

    def node(self, sym: ca.SX) -> Node | None:
        """The node of a variable symbol, or None for parameters and time."""
        return self._node.get(sym.name())

    def node_by_name(self, name: str) -> Node | None:
        """The node of the symbol called ``name`` (``der(x,2)``), or None."""
        return self._node.get(name)

    def symbol(self, node: Node) -> ca.SX:
        v, k = node
        return self.extend(v, k)[k]

    def extend(self, v: int, order: int) -> tuple[ca.SX, ...]:
        """Symbols of variable ``v`` for orders ``0..order`` (creating missing ones)."""
        syms = self.symbols[v]
        while len(syms) <= order:
            k = len(syms)
            s = ca.SX.sym(derivative_name(self.names[v], k))
            syms.append(s)
            self._node[s.name()] = (v, k)
        return tuple(syms[: order + 1])

    def frozen(self) -> tuple[tuple[ca.SX, ...], ...]:
        return tuple(tuple(s) for s in self.symbols)

    def nodes_in(self, expr: ca.SX) -> set[Node]:
        """All variable nodes that ``expr`` depends on."""
        out = set()
        for s in ca.symvar(expr):
            node = self._node.get(s.name())
            if node is not None:
                out.add(node)
        return out

    def time_derivative(self, expr: ca.SX, time: ca.SX) -> ca.SX:
        """d/dt of ``expr``: sum of d expr/d w * der(w) over its nodes, plus d expr/dt."""
        syms = ca.symvar(expr)
        xs, dxs = [], []
        for s in syms:
            node = self._node.get(s.name())
            if node is not None:
                xs.append(s)
                dxs.append(self.symbol((node[0], node[1] + 1)))
            elif s.name() == self.time_name:
                xs.append(s)
                dxs.append(ca.SX(1))
        if not xs:
            return ca.SX(0)
        return ca.jtimes(expr, ca.vertcat(*xs), ca.vertcat(*dxs))
