"""Plain data structures passed between the compiler passes.

Each pass is a function from one of these to the next::

    flatten       Model            -> FlatModel
    aliases       FlatModel        -> FlatModel   (fewer variables and equations)
    structure     FlatModel        -> FlatModel   (checked, or StructuralError)
    pantelides    FlatModel        -> ReducedModel
    dummy_derivatives ReducedModel -> IndexOneModel
    blt           IndexOneModel    -> SortedModel (blocks, torn)
    codegen       SortedModel      -> CompiledModel

A *node* ``(v, k)`` is the k-th time derivative of variable ``v``; its symbol is
``flat.symbols[v][k]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from backsim.model.signal import Signal
from backsim.model.variables import Domain, domain_problem

__all__ = [
    "Node",
    "VariableInfo",
    "ParameterInfo",
    "EquationInfo",
    "KnownSignal",
    "Alias",
    "FlatModel",
    "ReducedModel",
    "SelectionLevel",
    "IndexOneModel",
    "Block",
    "SortedModel",
    "derivative_name",
]

Node = tuple[int, int]


def derivative_name(name: str, order: int) -> str:
    """``x``, ``der(x)``, ``der(x,2)``, ... the name of a derivative in tables."""
    if order == 0:
        return name
    if order == 1:
        return f"der({name})"
    return f"der({name},{order})"


@dataclass(frozen=True)
class VariableInfo:
    """What the user declared about a variable, under its hierarchical name."""

    name: str
    unit: str = ""
    start: float = 0.0
    nominal: float = 1.0
    #: Limits: a number, or the hierarchical name of the parameter that gives it.
    min: float | str | None = None
    max: float | str | None = None
    fixed: bool = False
    state_select: str = "default"
    causality: str = "internal"
    description: str = ""
    component: str = ""


@dataclass(frozen=True)
class ParameterInfo:
    """What the user declared about a parameter, under its hierarchical name: its
    default ``value`` [``unit``, SI], the path of the ``component`` that declares it
    (empty: the system) and its admissible values (``domain``, None: any)."""

    name: str
    value: float
    unit: str = ""
    description: str = ""
    component: str = ""
    domain: Domain | None = None

    def domain_problem(self, value: float) -> str:
        """Empty if ``value`` [unit] is admissible, else a sentence naming the parameter,
        its component, the value and the domain (see
        :func:`backsim.model.variables.domain_problem`)."""
        return domain_problem(
            self.name,
            value,
            self.domain,
            unit=self.unit,
            component=self.component,
            description=self.description,
        )


@dataclass(frozen=True, eq=False)
class EquationInfo:
    """A residual equation ``residual == 0``.

    ``base`` is the index of the original equation it was differentiated from and
    ``order`` how many times (0 for an original equation, whose base is itself).
    """

    residual: ca.SX
    label: str
    component: str = ""
    base: int = -1
    order: int = 0

    @property
    def description(self) -> str:
        where = f"{self.component}: " if self.component else ""
        text = self.label if len(self.label) <= 160 else self.label[:157] + "..."
        if self.order == 0:
            return f"{where}{text}"
        return f"d^{self.order}/dt^{self.order} of [{where}{text}]"


@dataclass(frozen=True)
class KnownSignal:
    """A variable driven by a known signal (a prescribed output or a given input)."""

    variable: int
    signal: Signal
    origin: str  # "prescribed" or the path of the source block


@dataclass(frozen=True)
class Alias:
    """A variable eliminated as ``name = sign * variables[variable]``."""

    name: str
    variable: int
    sign: float
    info: VariableInfo


@dataclass(frozen=True, eq=False)
class FlatModel:
    """A flat equation system with hierarchical names."""

    variables: tuple[VariableInfo, ...]
    symbols: tuple[tuple[ca.SX, ...], ...]
    parameters: tuple[ParameterInfo, ...]
    parameter_symbols: tuple[ca.SX, ...]
    equations: tuple[EquationInfo, ...]
    known: tuple[KnownSignal, ...]
    time: ca.SX
    aliases: tuple[Alias, ...] = ()
    #: Locked non-smooth switches (:mod:`backsim.compiler.discontinuities`).
    modes: tuple = ()

    @property
    def mode_symbols(self) -> tuple[ca.SX, ...]:
        return tuple(m.symbol for m in self.modes)

    @property
    def known_index(self) -> dict[int, KnownSignal]:
        return {k.variable: k for k in self.known}

    def unknown_variables(self) -> list[int]:
        known = self.known_index
        return [v for v in range(len(self.variables)) if v not in known]

    def node_name(self, node: Node) -> str:
        v, k = node
        return derivative_name(self.variables[v].name, k)


@dataclass(frozen=True, eq=False)
class ReducedModel:
    """The system after Pantelides index reduction.

    ``equations`` holds the original equations followed by every differentiated form;
    ``differentiations[i]`` says how often original equation ``i`` was differentiated and
    ``derivative_of[j]`` gives the index of equation ``j``'s derivative (or -1).
    ``highest[v]`` is the highest derivative order of variable ``v`` that appears, and
    ``known_orders[v]`` how often a known signal must be differentiated.
    """

    flat: FlatModel
    equations: tuple[EquationInfo, ...]
    differentiations: tuple[int, ...]
    derivative_of: tuple[int, ...]
    highest: dict[int, int]
    known_orders: dict[int, int]
    assignment: dict[Node, int]


@dataclass(frozen=True)
class SelectionLevel:
    """One level of the dummy-derivative selection (Mattsson and Söderlind 1993)."""

    equations: tuple[int, ...]
    candidates: tuple[Node, ...]
    dummies: tuple[Node, ...]


@dataclass(frozen=True, eq=False)
class IndexOneModel:
    """Index reduction plus state selection: an index-1 DAE in the nodes.

    ``states`` are the nodes integrated by the solver; each state ``(v, k)`` has the
    derivative node ``(v, k + 1)`` among ``unknowns``. ``unknowns`` are all other nodes.
    """

    reduced: ReducedModel
    states: tuple[Node, ...]
    unknowns: tuple[Node, ...]
    dummies: frozenset[Node]
    levels: tuple[SelectionLevel, ...] = ()

    @property
    def flat(self) -> FlatModel:
        return self.reduced.flat

    @property
    def equations(self) -> tuple[EquationInfo, ...]:
        return self.reduced.equations


@dataclass(frozen=True, eq=False)
class Block:
    """A block of the block-lower-triangular (BLT) form.

    ``solved`` lists ``(equation, node, expression)`` assignments computed in order;
    ``tears`` are the iteration variables of the block and ``residuals`` the equations
    that close it (as many as tears). A block without tears is solved explicitly.
    """

    equations: tuple[int, ...]
    unknowns: tuple[Node, ...]
    solved: tuple[tuple[int, Node, ca.SX], ...] = ()
    tears: tuple[Node, ...] = ()
    residuals: tuple[int, ...] = ()

    @property
    def size(self) -> int:
        return len(self.unknowns)


@dataclass(frozen=True, eq=False)
class SortedModel:
    """An index-1 model in BLT order with torn blocks."""

    model: IndexOneModel
    blocks: tuple[Block, ...] = field(default=())
    #: Start time [s]: the interval arithmetic of the tearing pivots assumes t >= t0.
    t0: float = 0.0
