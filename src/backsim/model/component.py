"""Components, connectors and connections (Modelica connection semantics).

A :class:`Component` declares variables, parameters, sub-components and equations, and
connects connectors. A :class:`Connector` groups *potential* variables (made equal by a
connection: pressure, position) and *flow* variables (summed to zero: volume flow,
force). Signal connectors are plain variables with ``causality="input"`` or ``"output"``.

A model can also be a flat list of equations: a single component with variables and
equations and no connectors (as the paper writes its eqs. 12-15).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from types import MappingProxyType
from typing import TYPE_CHECKING, Unpack

from backsim.errors import did_you_mean
from backsim.model.errors import ModelError
from backsim.model.expr import Equation
from backsim.model.variables import Parameter, ParameterAttributes, Variable, check_name

if TYPE_CHECKING:
    from backsim.model.signal import Signal

__all__ = ["Component", "Connector", "ModelError"]


class Component:
    """A model element with variables, parameters, equations and sub-components.

    Subclass it and declare everything in ``__init__``::

        class Mass(Component):
            def __init__(self, name, m=1.0):
                super().__init__(name)
                self.m = self.parameter("m", m, unit="kg")
                self.v = self.variable("v", unit="m/s")
                self.f = self.variable("f", unit="N")
                self.equations(self.m * der(self.v) == self.f)
    """

    def __init__(self, name: str, description: str = ""):
        check_name(name)
        self.name = name
        self.description = description
        self.parent: Component | None = None
        self._variables: dict[str, Variable] = {}
        self._parameters: dict[str, Parameter] = {}
        self._children: dict[str, Component] = {}
        self._equations: list[Equation] = []
        self._connections: list[tuple[object, object]] = []
        self._bindings: list[tuple[Variable, Signal]] = []

    # declarations ----------------------------------------------------------------------
    def variable(self, name: str, **attributes: object) -> Variable:
        """Declare a variable (see :class:`~backsim.model.variables.Variable`)."""
        var = Variable(name, **attributes)  # type: ignore[arg-type]
        return self._own(name, var)

    def input(self, name: str, **attributes: object) -> Variable:
        """Declare a signal input (a variable with ``causality="input"``)."""
        return self.variable(name, causality="input", **attributes)

    def output(self, name: str, **attributes: object) -> Variable:
        """Declare a signal output (a variable with ``causality="output"``)."""
        return self.variable(name, causality="output", **attributes)

    def parameter(
        self, name: str, value: float, **attributes: Unpack[ParameterAttributes]
    ) -> Parameter:
        """Declare a parameter with its value in SI units and, where the physics has
        one, its admissible values (``domain=POSITIVE`` for a mass, see
        :class:`~backsim.model.variables.Domain`); a run outside it is refused.
        ``attributes``: ``unit``, ``description``, ``domain`` (see
        :class:`~backsim.model.variables.Parameter`)."""
        try:
            par = Parameter(name, value, **attributes)
        except ValueError as err:
            if attributes.get("domain") is None:
                raise
            # A default outside its own domain is a mistake in the model: name the component.
            raise ModelError(f"{self.path_or_name}: {err}") from None
        self._check_free(name)
        par.owner = self
        self._parameters[name] = par
        return par

    def add(self, child: Component) -> Component:
        """Add a sub-component (its variables are named ``child.name.variable``)."""
        if not isinstance(child, Component):
            raise ModelError(f"{self.path_or_name}: add() takes a Component, got {child!r}")
        if child.parent is not None:
            raise ModelError(
                f"component {child.name!r} already belongs to {child.parent.path_or_name}"
            )
        self._check_free(child.name)
        child.parent = self
        self._children[child.name] = child
        return child

    def equations(self, *equations: Equation) -> None:
        """Add equations ``lhs == rhs`` to this component."""
        for eq in equations:
            if not isinstance(eq, Equation):
                raise ModelError(
                    f"{self.path_or_name}: equations() takes equations written lhs == rhs, "
                    f"got {eq!r}"
                )
            self._equations.append(eq)

    def connect(self, a: object, b: object) -> None:
        """Connect two connectors of the same type, or two signal variables."""
        for end in (a, b):
            if isinstance(end, Connector):
                continue
            if isinstance(end, Variable) and end.causality in ("input", "output"):
                continue
            raise ModelError(
                f"{self.path_or_name}: connect() takes connectors or signal inputs/outputs, "
                f"got {end!r}"
            )
        if type(a) is not type(b):
            raise ModelError(
                f"{self.path_or_name}: cannot connect {_describe(a)} to {_describe(b)}: "
                "the connector types differ"
            )
        if isinstance(a, Variable) and isinstance(b, Variable):
            if a.causality == "output" and b.causality == "output":
                owners = (_owner_path(a), _owner_path(b))
                if owners[0] != self.path_or_name and owners[1] != self.path_or_name:
                    raise ModelError(
                        f"{self.path_or_name}: cannot connect two outputs "
                        f"{_describe(a)} and {_describe(b)}"
                    )
        self._connections.append((a, b))

    def alias(self, name: str, target: Variable, description: str = "") -> Variable:
        """A variable ``name`` of this component equal to ``target``, a variable of a
        sub-component: ``name == target``.

        It takes the target's unit, nominal, start and limits, so that a limit is reported
        under this name whichever of the two the compiler keeps, and costs nothing (the
        compiler eliminates alias equations). Use it to give a composed model the names an
        engineer works with (``x`` for ``slide.s``) and to keep them the same as a flat
        model's. ``description`` defaults to the target's.
        """
        var = self.variable(
            name,
            unit=target.unit,
            nominal=target.nominal,
            start=target.start,
            min=target.min,
            max=target.max,
            description=description or target.description,
        )
        self.equations((var == target).named(f"{name} is {target.name}"))
        return var

    def bind(self, variable: Variable, signal: Signal) -> None:
        """Drive ``variable`` by a known signal (used by source blocks)."""
        self._bindings.append((variable, signal))

    # navigation ------------------------------------------------------------------------
    # what was declared (read-only views, for the compiler) -------------------------------
    @property
    def declared_variables(self) -> Mapping[str, Variable]:
        """The variables declared on this component (not its children's), by name."""
        return MappingProxyType(self._variables)

    @property
    def declared_parameters(self) -> Mapping[str, Parameter]:
        """The parameters declared on this component, by name."""
        return MappingProxyType(self._parameters)

    @property
    def declared_equations(self) -> tuple[Equation, ...]:
        """The equations stated by this component, in the order given."""
        return tuple(self._equations)

    @property
    def declared_connections(self) -> tuple[tuple[object, object], ...]:
        """The connections made by this component: pairs of connectors (or signals)."""
        return tuple(self._connections)

    @property
    def declared_bindings(self) -> tuple[tuple[Variable, Signal], ...]:
        """The signals bound to variables of this component (:meth:`bind`)."""
        return tuple(self._bindings)

    @property
    def path_or_name(self) -> str:
        parts = []
        node: Component | None = self
        while node is not None and node.parent is not None:
            parts.append(node.name)
            node = node.parent
        return ".".join(reversed(parts)) if parts else self.name

    def children(self) -> Iterator[Component]:
        return iter(self._children.values())

    def find(self, path: str) -> Variable | Parameter | Component:
        """The variable, parameter or sub-component at the dotted ``path``."""
        node: Component = self
        parts = path.split(".")
        for i, part in enumerate(parts):
            last = i == len(parts) - 1
            if part in node._children:
                node = node._children[part]
                if last:
                    return node
                continue
            if last and part in node._variables:
                return node._variables[part]
            if last and part in node._parameters:
                return node._parameters[part]
            known = sorted([*node._children, *node._variables, *node._parameters])
            raise ModelError(
                f"no {part!r} in {node.path_or_name or 'the model'} (looking up {path!r})"
                + (did_you_mean(part, known) or f"; it has {', '.join(known)}")
            )
        return node

    # helpers ---------------------------------------------------------------------------
    def _own(self, name: str, var: Variable) -> Variable:
        self._check_free(name)
        var.owner = self
        self._variables[name] = var
        return var

    def _check_free(self, name: str) -> None:
        if name in self._variables or name in self._parameters or name in self._children:
            raise ModelError(f"{self.path_or_name}: the name {name!r} is declared twice")

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


class Connector(Component):
    """A physical connector: potential variables and flow variables.

    Subclass it and declare its variables with :meth:`potential` and :meth:`flow`.
    Connecting connectors makes their potentials equal and their flows sum to zero;
    a flow is positive when it goes *into* the component that owns the connector.
    """

    def potential(self, name: str, **attributes: object) -> Variable:
        """Declare a potential (across) variable, e.g. pressure or position."""
        return self.variable(name, kind="potential", **attributes)

    def flow(self, name: str, **attributes: object) -> Variable:
        """Declare a flow (through) variable, e.g. volume flow or force."""
        return self.variable(name, kind="flow", **attributes)

    def add(self, child: Component) -> Component:
        raise ModelError(f"connector {self.name!r} cannot contain components")


def _describe(end: object) -> str:
    if isinstance(end, Component):
        # The module names the domain: a rotational and a translational Flange differ.
        domain = type(end).__module__.rpartition(".")[2]
        return f"{domain} {type(end).__name__} {end.path_or_name!r}"
    if isinstance(end, Variable):
        return f"signal {_owner_path(end)}.{end.name}"
    return repr(end)


def _owner_path(var: Variable) -> str:
    owner = var.owner
    return owner.path_or_name if isinstance(owner, Component) else "?"
