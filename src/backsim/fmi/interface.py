"""What an exported FMU shows: its model, compiled, and its scalar variables.

A backsim model is exported in one of two directions (the paper's Fig. 1: the same
model, only the inputs differ):

- ``forward``: the drive as it is built. Its physical inputs (the inputs its system
  component declares: those the backward run frees, such as the servo's valve command
  ``u``, and those the duty cycle prescribes, such as the load ``F_ext``) are FMU
  inputs; the other variables the duty cycle prescribes (the position ``x_p``) are
  computed, and are the FMU's outputs.
- ``backward``: the inverse model. Each prescribed variable is an FMU input together
  with the time derivatives the inverse needs (``x_p``, ``der(x_p)``, ...,
  ``der(x_p,5)``: FMI 2.0 has no derivatives of inputs in model exchange, so they come
  as inputs of their own); the system's inputs it frees (``u``) are the FMU's outputs.

Each FMU input is compiled as an :class:`~backsim.fmi.inputs.FmuInput` signal. The
values of all variables at the start of the backward model (its consistent
initialization, with the given parameters) give the start values of the inputs and the
iteration start values of the FMU's own initialization, so that it finds the start of
the duty cycle.

The value references are the positions of the variables in one array of reals:
parameters (``causality="parameter"``, ``variability="tunable"``, in the model's units),
inputs, then the computed variables (states, their derivatives and every other node of
the model, then the eliminated aliases).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from backsim.compiler import Compilation, compile_model
from backsim.compiler.codegen import CompiledModel
from backsim.compiler.ir import derivative_name
from backsim.fmi.errors import FmuError
from backsim.fmi.inputs import FmuInput
from backsim.model.model import Model
from backsim.model.signal import segment_time
from backsim.model.variables import Domain
from backsim.simulate.initialize import consistent_start
from backsim.simulate.parameters import ParameterChecks, parameter_vector, start_vector

__all__ = ["DIRECTIONS", "MAX_SWITCHES", "FmuVariable", "Interface", "interface"]

#: The models an FMU can hold: the drive as built, or its inverse.
DIRECTIONS = ("forward", "backward")
#: The most locked switches (``max``, ``abs``, relations) an FMU handles: their modes
#: are the bits of one 64-bit word in the generated code.
MAX_SWITCHES = 63


@dataclass(frozen=True)
class FmuVariable:
    """One ScalarVariable of the FMU (a Real).

    ``unit`` is the unit the model declares for the quantity and ``order`` the order
    of the time derivative this variable is (its unit: ``unit/s^order``, see
    :func:`~backsim.fmi.unit_definitions.unit_label`). ``start`` is None where FMI
    forbids one (``initial="calculated"``); ``derivative_of`` is the position in
    :attr:`Interface.variables` of the state whose time derivative this is;
    ``minimum``/``maximum`` are the closed ends of a parameter's domain.
    """

    name: str
    value_reference: int
    causality: str
    variability: str
    initial: str | None
    start: float | None
    unit: str
    order: int = 0
    description: str = ""
    derivative_of: int | None = None
    minimum: float | None = None
    maximum: float | None = None


@dataclass(frozen=True, eq=False)
class Interface:
    """The compiled model of one direction and the variables its FMU shows.

    The computed variables (value references from ``n_parameters + n_inputs`` on) are
    the model's nodes in the order of ``compiled.output_names`` (its first
    ``n_nodes``), then the aliases: ``aliases[i] = (node position, sign)``.
    """

    direction: str
    compiled: CompiledModel
    variables: tuple[FmuVariable, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    n_nodes: int
    aliases: tuple[tuple[int, float], ...]
    #: Position among the computed variables of each state (its derivative is the
    #: variable whose ``derivative_of`` names it).
    state_nodes: tuple[int, ...]
    #: Iteration start values of every node of the initialization problem.
    init_guess: np.ndarray

    @property
    def n_parameters(self) -> int:
        return len(self.compiled.parameter_names)

    @property
    def n_inputs(self) -> int:
        return len(self.inputs)

    @property
    def n_computed(self) -> int:
        return self.n_nodes + len(self.aliases)

    def values(self, causality: str) -> np.ndarray:
        """The start values of the variables of ``causality`` (parameter, input), in
        the order of their value references."""
        return np.array([v.start for v in self.variables if v.causality == causality], float)

    def state_start(self) -> np.ndarray:
        """The start value of each state (an initial condition, or an iteration start
        value where the state starts at steady state)."""
        offset = self.n_parameters + self.n_inputs
        return np.array([self.variables[offset + i].start for i in self.state_nodes], float)


def interface(
    model: Model,
    direction: str,
    parameters: Mapping[str, float] | None = None,
    *,
    init: str = "steady",
    t0: float = 0.0,
    inputs: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
    states: Mapping[str, float] | None = None,
) -> Interface:
    """The FMU's view of ``model`` (the backward model: the system with the duty
    cycle prescribed and the inputs it computes freed) in ``direction`` (forward or
    backward), with ``parameters`` (name -> value in its declared unit) as defaults.

    Parameters
    ----------
    inputs, outputs:
        Forward only: the variables the importer gives (default: the inputs the system
        declares), each prescribed in ``model``, and those the FMU reports as outputs
        (default: the other prescribed variables). A closed loop names every signal it
        takes from outside: the feedforward, the references, the load.
    states:
        Start values of states (name -> value in the state's unit) overriding the
        model's, for the states that start at their start value (``init="start"`` or
        ``fixed=True``), as :meth:`backsim.Simulator.run`'s ``start``.

    Raises
    ------
    FmuError
        The direction is unknown, ``inputs`` or ``outputs`` with the backward direction,
        an output the model does not compute, or the model has what an FMU cannot hold
        (sources of its own, more than :data:`MAX_SWITCHES` switches).
    BuildError, SimulationError
        The model cannot be compiled, or its backward model cannot start.
    """
    if direction not in DIRECTIONS:
        raise FmuError(f"the direction must be forward or backward, not {direction!r}")
    if direction == "backward" and (inputs is not None or outputs is not None):
        raise FmuError(
            "inputs and outputs are chosen for the forward direction only: the backward "
            "model's inputs are the prescribed variables, its outputs the inputs it computes"
        )
    backward = compile_model(model, init=init, t0=t0)
    _refuse_own_sources(backward)
    p = parameter_vector(backward.compiled, parameters or {})
    start = start_values(backward, p, t0, states)
    # The system's own inputs are the physical ones; a component's inputs inside it are
    # connected there.
    declared = model.system.declared_variables
    physical = [n for n, v in declared.items() if v.causality == "input"]
    prescribed = [model.name_of(v) for v, _ in model.prescriptions]
    if direction == "forward":
        given = list(physical if inputs is None else inputs)
        driven = _forward(model, given, start)
        shown = tuple(n for n in prescribed if n not in given) if outputs is None else outputs
    else:
        driven = _backward(model, backward, start)
        shown = tuple(n for n in physical if n not in prescribed)
    comp = compile_model(driven, init=init, t0=t0)
    p = parameter_vector(comp.compiled, parameters or {})
    checks = ParameterChecks(comp, t0)
    checks.domains(comp.compiled, p)
    checks.divisors(comp.compiled, p)
    x_start = start_vector(comp.compiled, states or {}, {})
    return _assemble(direction, comp, p, x_start, start, tuple(shown))


def start_values(
    compilation: Compilation,
    p: np.ndarray,
    t0: float,
    states: Mapping[str, float] | None = None,
) -> dict[str, float]:
    """The value of every variable (and derivative) of a compiled model at its
    consistent start at ``t0`` [s] with the parameter vector ``p`` [SI] and the start
    values ``states`` (name -> value in its unit) overriding the model's, by name.

    Raises :class:`~backsim.simulate.errors.InitializationError` if it cannot start,
    :class:`~backsim.simulate.parameters.StartValueError` for a start value of a state
    that starts at steady state.
    """
    c = compilation.compiled
    flat = c.sorted.model.flat
    parts = [np.asarray(k.signal.initial_state(t0), dtype=float) for k in flat.known]
    xs0 = np.concatenate(parts) if parts else np.zeros(0)
    t_seg = segment_time(t0, c.breakpoints)
    x_start = start_vector(c, states or {}, {})
    w, modes = consistent_start(c, p, t0, t_seg, xs0, x_start)
    x = np.concatenate([w[list(c.init_state_pos)], xs0])
    if x.size == 0:  # a purely algebraic model integrates one dummy state
        x = np.zeros(1)
    z = w[list(c.init_tear_pos)]
    p_all = np.concatenate([p, [t_seg], modes])
    values = np.asarray(c.outputs(t0, x, z, p_all), dtype=float).ravel()
    found = dict(zip(c.output_names, values.tolist()))
    for name, target, sign in compilation.info()["aliases"]:
        if target in found:
            found.setdefault(name, sign * found[target])
    return found


def _refuse_own_sources(compilation: Compilation) -> None:
    """An FMU is driven through its inputs only: a source block inside the system (a
    step, a table) would need time events and states the export does not generate."""
    own = [k for k in compilation.compiled.sorted.model.flat.known if k.origin != "prescribed"]
    if own:
        listed = ", ".join(f"{k.origin} ({k.signal.describe()})" for k in own)
        raise FmuError(
            f"the model has sources of its own: {listed}. An FMU is driven through its "
            "inputs only: replace each source by an input of the system and let the "
            "importer drive it."
        )


def _forward(model: Model, inputs: Sequence[str], start: Mapping[str, float]) -> Model:
    """The system with each of ``inputs`` given from outside (no derivatives)."""
    forward = Model(model.system)
    for name in inputs:
        forward = forward.prescribe(name, FmuInput(name, 0, (start.get(name, 0.0),)))
    return forward


def _backward(model: Model, compiled: Compilation, start: Mapping[str, float]) -> Model:
    """The system with each prescribed variable given from outside, with as many time
    derivatives as the inverse needs (those of ``compiled``, the backward model)."""
    reduced = compiled.compiled.sorted.model.reduced
    orders = {id(k.signal): reduced.known_orders.get(k.variable, 0) for k in reduced.flat.known}
    driven = Model(model.system)
    for var, signal in model.prescriptions:
        name = model.name_of(var)
        order = orders.get(id(signal), 0)
        values = tuple(start.get(derivative_name(name, k), 0.0) for k in range(order + 1))
        driven = driven.prescribe(var, FmuInput(name, order, values))
    return driven


def _assemble(
    direction: str,
    comp: Compilation,
    p: np.ndarray,
    x_start: np.ndarray,
    start: Mapping[str, float],
    outputs: tuple[str, ...],
) -> Interface:
    """The variables of the FMU of ``comp`` (compiled with FmuInput signals only):
    parameters (values ``p``), inputs, the model's nodes (the states' start values
    ``x_start``), the aliases; ``outputs`` must be among the computed ones."""
    c = comp.compiled
    model = c.sorted.model
    if len(model.flat.modes) > MAX_SWITCHES:
        raise FmuError(
            f"the model has {len(model.flat.modes)} switches (max, min, abs, sign, "
            f"relations); an FMU of backsim handles up to {MAX_SWITCHES}"
        )
    found = _Variables(start, outputs)
    for info, value in zip(c.parameters, p.tolist()):
        lo, hi = _closed_ends(info.domain)
        text = info.description
        found.add(
            info.name, "parameter", "exact", value, info.unit, 0, text, minimum=lo, maximum=hi
        )
    inputs = _inputs(comp, found)
    nodes = sorted(set(model.states) | set(model.unknowns))  # codegen's output order
    names = [model.flat.node_name(n) for n in nodes]
    assert names == list(c.output_names[: len(names)])
    assert len(names) + len(inputs) == len(c.output_names)
    offset = len(found.variables)
    position = {n: i for i, n in enumerate(nodes)}
    derivative_of = {(v, k + 1): offset + position[(v, k)] for v, k in model.states}
    for node, name in zip(nodes, names):
        declared = model.flat.variables[node[0]]
        initial, first = "calculated", None
        if node in model.states:
            s = model.states.index(node)
            first = float(x_start[s])
            # A state starting at steady state gets an iteration start value: the
            # backward model's start, so that the FMU finds the start of the cycle.
            initial = "exact" if c.state_uses_start[s] else "approx"
            first = first if c.state_uses_start[s] else start.get(name, first)
        text = _derivative_text(declared.description, node[1])
        of = derivative_of.get(node)
        found.add(name, "", initial, first, declared.unit, node[1], text, derivative_of=of)
    aliases = []
    index = {name: i for i, name in enumerate(names)}
    for name, target, sign in comp.info()["aliases"]:
        j = index.get(target)
        if j is None or found.has(name):
            continue  # an alias of an input is not computed
        aliases.append((j, float(sign)))
        node_var = found.variables[offset + j]
        text = f"= {'-' if sign < 0 else ''}{target}"
        found.add(name, "", "calculated", None, node_var.unit, node_var.order, text)
    missing = [n for n in outputs if not found.has(n) or n in inputs]
    if missing:
        raise FmuError(
            f"the FMU cannot output {', '.join(missing)}: not a variable the model computes "
            "(an input, or a name it does not have)"
        )
    guess = [start.get(n, float(g)) for n, g in zip(c.init_nodes, c.init_guess)]
    return Interface(
        direction=direction,
        compiled=c,
        variables=tuple(found.variables),
        inputs=tuple(inputs),
        outputs=outputs,
        n_nodes=len(names),
        aliases=tuple(aliases),
        state_nodes=tuple(position[n] for n in model.states),
        init_guess=np.array(guess, dtype=float),
    )


class _Variables:
    """The FMU's variables as they are listed (the value reference is the position);
    a computed variable named among ``outputs`` is an output, the others local."""

    def __init__(self, start: Mapping[str, float], outputs: Sequence[str]) -> None:
        self.start = start
        self.outputs = set(outputs)
        self.variables: list[FmuVariable] = []
        self._names: set[str] = set()

    def has(self, name: str) -> bool:
        return name in self._names

    def add(
        self,
        name: str,
        causality: str,
        initial: str | None,
        start: float | None,
        unit: str,
        order: int,
        description: str,
        **more: float | int | None,
    ) -> None:
        """Append a variable; ``causality`` "" is output or local by the name."""
        if not causality:
            causality = "output" if name in self.outputs else "local"
        variability = "tunable" if causality == "parameter" else "continuous"
        self._names.add(name)
        vr = len(self.variables)
        variable = FmuVariable(
            name,
            vr,
            causality,
            variability,
            initial,
            start,
            unit,
            order,
            description,
            **more,  # type: ignore[arg-type]
        )
        self.variables.append(variable)


def _inputs(comp: Compilation, found: _Variables) -> list[str]:
    """Add the FMU's inputs to ``found``: each FmuInput and its derivatives, in the
    order of the compiled known vector (their signal states are that vector)."""
    flat = comp.compiled.sorted.model.flat
    orders = comp.compiled.sorted.model.reduced.known_orders
    names: list[str] = []
    for ks in flat.known:
        signal = ks.signal
        assert isinstance(signal, FmuInput)  # _refuse_own_sources let no other through
        assert signal.order == orders.get(ks.variable, 0)
        declared = flat.variables[ks.variable]
        for k in range(signal.order + 1):
            name = derivative_name(signal.name, k)
            names.append(name)
            text = _derivative_text(declared.description or signal.name, k)
            found.add(name, "input", None, found.start.get(name, 0.0), declared.unit, k, text)
    return names


def _closed_ends(domain: Domain | None) -> tuple[float | None, float | None]:
    """The ends of a parameter's domain that FMI's min/max can state (closed ones)."""
    if domain is None:
        return None, None
    lo = None if domain.min_open else domain.min
    hi = None if domain.max_open else domain.max
    return lo, hi


def _derivative_text(text: str, order: int) -> str:
    """What the ``order``-th time derivative of a quantity described by ``text`` is."""
    if order == 0 or not text:
        return text
    return f"d/dt of {text}" if order == 1 else f"d^{order}/dt^{order} of {text}"
