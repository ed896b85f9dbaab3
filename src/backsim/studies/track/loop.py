"""The closed loop: the case's model, unchanged, with a controller driving its freed input.

:class:`ClosedLoop` is a wrapper component. Its children are the case's model component
(a fresh instance from the case's factory, under its own name, ``HSS`` for the servo)
and the control blocks of :mod:`backsim.library.control`::

    setpoint r --> controller --(+ feedforward u_ff)--> limit --> plant input u
                      ^                                               |
                      +---- filter (optional) <---- measured states --+

- ``controller``: a :class:`~backsim.library.control.PID` on ``r - y`` (its output
  limits are the actuator's range, with anti-windup), or a
  :class:`~backsim.library.control.StateFeedback` ``u = K (x_ref - x)`` over the states
  of a design (:mod:`.design`), ``x_ref`` from ``reference1``, ``reference2``, ... (the
  backward run's states with feedforward, else their values where it starts: the drive
  at rest) and the setpoint for the tracked output;
- ``feedforward``: the backward run's input as an exact spline
  (:class:`~backsim.library.control.Feedforward`), added before the limit;
- ``limit``: a :class:`~backsim.library.control.Saturation` (a state feedback; a PID
  limits its own output);
- ``filter1``, ...: a :class:`~backsim.library.control.FirstOrderLowPass` per measured
  signal, starting at the signal's start value.

With ``known_inputs`` (the loop of an FMU, :mod:`.fmu`) the known signals are inputs
of the wrapper instead of source blocks, for the importer to give: the feedforward
``u_ff`` (``<input>_ff``), the setpoint ``x_p_ref`` (``<output>_ref``) and a state
feedback's references ``v_p_ref``, ... (``<state>_ref``); :attr:`ClosedLoop.known` holds
the signal each stands for. The state feedback then acts on the errors,
``u = u_ff - K (x - x_ref)``, the same law with one set of gains (``controller.K_1_j``,
tunable), and the loop computes the tracking error ``x_p_error = x_p - x_p_ref``.

The plant's top-level variables are aliased on the wrapper under the same names (the
compiler eliminates aliases, so they cost nothing): the closed loop's results name the
drive's variables as the backward run does (``x_p``, ``E_in``), and the case's energies,
limits, peaks and figures read them unchanged. The plant's parameters are its own,
``HSS.A_p``: :meth:`ClosedLoop.parameter_name` gives the name.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from backsim.library.blocks import Source
from backsim.library.control import PID, Feedforward, FirstOrderLowPass, Saturation, StateFeedback
from backsim.library.signals import Constant, Spline
from backsim.model.component import Component
from backsim.model.errors import ModelError
from backsim.model.model import Model
from backsim.model.signal import Signal
from backsim.model.variables import Variable
from backsim.simulate.result import Result
from backsim.studies.case import Case, ControlSpec, PIDSpec
from backsim.studies.track.design import StateFeedbackDesign
from backsim.studies.track.errors import TrackError

__all__ = ["ClosedLoop", "LoopSignals", "closed_loop_model"]

#: ``der(x)`` or ``der(x,k)``: a derivative's name, as results write it.
_DERIVATIVE = re.compile(r"^der\((?P<name>.+?)(?:,(?P<k>\d+))?\)$")
#: A controller as the loop realizes it: the case's PID, or a designed state feedback.
Law = PIDSpec | StateFeedbackDesign


@dataclass(frozen=True)
class LoopSignals:
    """Where a closed-loop result holds what the tracking is judged by: ``setpoint``
    (the reference of the tracked output), ``output`` (the tracked output itself),
    ``demand`` (the command before the actuator's limit), ``command`` (after it, the
    plant's input) and ``error`` (the tracking error ``output - setpoint``, where the
    loop computes it: with known inputs; else "")."""

    setpoint: str
    output: str
    demand: str
    command: str
    error: str = ""


class ClosedLoop(Component):
    """The plant ``plant`` driven by the controller ``law`` as ``control`` says (see the
    module docstring); ``backward``: the run whose input is fed forward, whose states
    are a state feedback's references (with ``feedforward``) and whose first values
    start the measurement filters; ``known_inputs``: the known signals as inputs of the
    loop (an FMU's), not sources.

    Raises
    ------
    TrackError
        The loop names a variable the plant does not have.
    ModelError
        A control block refuses its parameters (a PID's defaults that cannot be formed).
    """

    def __init__(
        self,
        plant: Component,
        control: ControlSpec,
        law: Law,
        backward: Result,
        *,
        feedforward: bool,
        known_inputs: bool = False,
    ):
        super().__init__("closed_loop", f"{plant.name} in closed loop")
        self.plant = plant
        self.add(plant)
        for name, var in list(plant.declared_variables.items()):
            self.alias(name, var)
        self.control = control
        self.backward = backward
        self.u = self._plant_variable(control.input)
        self.y = self._plant_variable(control.output)
        self.known_inputs = known_inputs
        #: With known inputs: the signal each input of the loop stands for, by its name.
        self.known: dict[str, Signal] = {}
        self.u_ff: Variable | None = None
        if feedforward:
            self.u_ff = self._replayed("feedforward", control.input, "ff")
        self.setpoint: Variable | None = None
        if known_inputs:
            self.setpoint = self._input(control.output, "ref", f"reference of {control.output}")
        if isinstance(law, PIDSpec):
            signals = self._pid(law)
        else:
            signals = self._state_feedback(law, feedforward)
        if self.setpoint is not None:
            error = self.variable(
                f"{_flat(control.output)}_error",
                unit=self.y.unit,
                nominal=self.y.nominal,
                description=f"tracking error {control.output} - {self.setpoint.name}",
            )
            self.equations((error == self.y - self.setpoint).named("tracking error"))
            signals = dataclasses.replace(signals, error=error.name)
        self.signals = signals

    # -- names ---------------------------------------------------------------------------
    def name_of(self, variable: str) -> str:
        """The loop's name of a variable of the case's model: the alias for a top-level
        one (``x_p``), the plant's own below it (``HSS.cylinder.x_p``); a derivative
        ``der(x)`` or ``der(x,k)`` is that of the loop's ``x``."""
        derivative = _DERIVATIVE.match(variable)
        if derivative is not None:
            order = derivative.group("k")
            inner = self.name_of(derivative.group("name"))
            return f"der({inner},{order})" if order else f"der({inner})"
        return variable if "." not in variable else f"{self.plant.name}.{variable}"

    def parameter_name(self, parameter: str) -> str:
        """The loop's name of a parameter of the case's model (``HSS.A_p``)."""
        return f"{self.plant.name}.{parameter}"

    def parameters(self, values: Mapping[str, float]) -> dict[str, float]:
        """The plant's parameter values (by the case's names) by the loop's names."""
        return {self.parameter_name(k): v for k, v in values.items()}

    def start_values(self, states: Iterable[str]) -> dict[str, float]:
        """Start values of the loop's ``states`` (as the compiled loop names them): every
        state of the plant at the backward run's first value (the drive starts where
        perfect control has it at ``t_start``). The controller's states keep their own
        start: the integral part at 0 and the derivative filter at the error 0 (the
        measured output starts on its reference), each measurement filter at its
        signal's first value."""
        prefix = f"{self.plant.name}."
        values = {}
        for state in states:
            own = state.removeprefix(prefix)
            if not (state.startswith(prefix) or own in self.plant.declared_variables):
                continue  # a control block's state
            if own not in self.backward:
                raise TrackError(
                    f"the state {own} of the closed loop is not in the backward run, so it "
                    "has no start value"
                )
            values[state] = float(self.backward[own][0])
        return values

    # -- the blocks ----------------------------------------------------------------------
    def _input(self, variable: str, suffix: str, description: str) -> Variable:
        """The loop's input ``<variable>_<suffix>`` (a known signal given from outside),
        in the unit of the plant's ``variable``."""
        var = self._plant_variable(variable)
        return self.input(
            f"{_flat(variable)}_{suffix}",
            unit=var.unit,
            nominal=var.nominal,
            description=description,
        )

    def _replayed(self, block: str, variable: str, suffix: str) -> Variable:
        """The backward run's ``variable`` as an exact spline: the output of the
        :class:`Feedforward` source ``block``, or with known inputs the loop's input
        ``<variable>_<suffix>`` it drives."""
        if not self.known_inputs:
            source = Feedforward(block, self.backward, variable)
            self.add(source)
            return source.y
        var = self._input(variable, suffix, f"{variable} of the backward run")
        self.known[var.name] = Spline.from_result(self.backward, variable)
        return var

    def _held(self, block: str, variable: str) -> Variable:
        """The plant's ``variable`` held at its first value in the backward run: a
        constant source ``block``, or with known inputs the loop's ``<variable>_ref``."""
        value = self._first(variable)
        if not self.known_inputs:
            unit = self._plant_variable(variable).unit
            source = Source(block, Constant(value), unit=unit)
            self.add(source)
            return source.y
        var = self._input(variable, "ref", f"{variable} where the backward run starts")
        self.known[var.name] = Constant(value)
        return var

    def _plant_variable(self, name: str) -> Variable:
        try:
            found: object = self.plant.find(name)
        except ModelError:  # said below, with what the loop needs it for
            found = None
        if not isinstance(found, Variable):
            raise TrackError(
                f"the closed loop needs the variable {name} of {self.plant.name}, which it "
                "does not have; a state of the design that is a derivative (der(x)) needs "
                "a variable of its own in the model"
            )
        return found

    def _measured(self, k: int, var: Variable) -> Variable:
        """``var`` as the controller reads it: through the case's measurement filter
        (``filterK``, starting at its first value in the backward run) or as is."""
        T = self.control.filter_time
        if T is None:
            return var
        start = self._first(self._relative(var))
        f = FirstOrderLowPass(f"filter{k}", T, unit=var.unit, nominal=var.nominal, y_start=start)
        self.add(f)
        self.equations((f.u == var).named(f"{self._relative(var)} measured"))
        return f.y

    def _first(self, name: str) -> float:
        """The value of the plant's variable ``name`` where the backward run starts."""
        return float(self.backward[name][0])

    def _relative(self, var: Variable) -> str:
        """The name of a plant variable inside the plant (``x_p``, ``cylinder.x_p``)."""
        owner = var.owner
        path = []
        while isinstance(owner, Component) and owner is not self.plant:
            path.append(owner.name)
            owner = owner.parent
        return ".".join([*reversed(path), var.name])

    def _pid(self, law: PIDSpec) -> LoopSignals:
        c, u, y = self.control, self.u, self.y
        pid = PID(
            "controller",
            law.k_p,
            law.k_i,
            law.k_d,
            T_f=law.T_f,
            u_max=c.upper,
            u_min=c.lower,
            T_t=law.T_t,
            error_unit=y.unit,
            output_unit=u.unit,
            feedforward=self.u_ff is not None,
            error_nominal=y.nominal,
            output_nominal=u.nominal,
        )
        self.add(pid)
        self.equations((pid.u_m == self._measured(1, y)).named(f"{c.output} measured"))
        if self.u_ff is not None:
            self.connect(self.u_ff, pid.u_ff)
        self.connect(pid.y, u)
        setpoint = "controller.u_s"
        if self.setpoint is not None:
            self.connect(self.setpoint, pid.u_s)
            setpoint = self.setpoint.name
        return LoopSignals(setpoint, self.name_of(c.output), "controller.v", c.input)

    def _reference(self, j: int, state: str, feedforward: bool) -> Variable:
        """The reference of the design's state ``state`` (its ``j``-th, from 0): the
        backward run's trajectory with feedforward, else its first value."""
        block = f"reference{j + 1}"
        return self._replayed(block, state, "ref") if feedforward else self._held(block, state)

    def _state_feedback(self, law: StateFeedbackDesign, feedforward: bool) -> LoopSignals:
        c, u = self.control, self.u
        units = [s or "1" for s in law.units]
        # A track run gives the references to the block (u = K x_ref - K x); with known
        # inputs the block reads the errors x - x_ref, so that K is the one set of gains.
        refs = {} if self.known_inputs else {"N": law.K, "reference_units": units}
        fb = StateFeedback(
            "controller",
            law.K,
            state_units=units,
            output_units=u.unit,
            nominal=u.nominal,
            **refs,  # type: ignore[arg-type]
        )
        self.add(fb)
        setpoint = f"controller.r{law.output_index + 1}"
        for j, state in enumerate(law.states):
            var = self._plant_variable(state)
            measured = self._measured(j + 1, var)
            if self.setpoint is None:
                self.equations((fb.x[j] == measured).named(f"{state} measured"))
                if j != law.output_index:  # the output's reference is the setpoint
                    self.connect(self._reference(j, state, feedforward), fb.r[j])
                continue
            ref = self.setpoint if j == law.output_index else self._reference(j, state, feedforward)
            self.equations((fb.x[j] == measured - ref).named(f"{state} error"))
        if self.setpoint is not None:
            setpoint = self.setpoint.name
        demand = fb.u[0] + (self.u_ff if self.u_ff is not None else 0.0)
        if c.upper is None or c.lower is None:
            self.equations((u == demand).named(f"{c.input} commanded"))
            return LoopSignals(setpoint, self.name_of(c.output), c.input, c.input)
        limit = Saturation("limit", c.upper, c.lower, unit=u.unit, nominal=u.nominal)
        self.add(limit)
        self.equations((limit.u == demand).named(f"{c.input} demanded"))
        self.connect(limit.y, u)
        return LoopSignals(setpoint, self.name_of(c.output), "limit.u", c.input)


def _flat(name: str) -> str:
    """A plant variable's name as part of a name of the loop (``cylinder.x_p`` ->
    ``cylinder_x_p``)."""
    return name.replace(".", "_")


def closed_loop_model(
    case: Case,
    control: ControlSpec,
    law: Law,
    backward: Result,
    *,
    feedforward: bool,
    known_inputs: bool = False,
) -> tuple[Model, ClosedLoop]:
    """The closed loop of ``case`` as a model: the setpoint given by the duty cycle's
    reference of the tracked output, the plant's other prescribed inputs by theirs, and
    with ``known_inputs`` the loop's other inputs by the backward run's signals
    (:attr:`ClosedLoop.known`)."""
    loop = ClosedLoop(
        case.model.factory(),
        control,
        law,
        backward,
        feedforward=feedforward,
        known_inputs=known_inputs,
    )
    model = Model(loop)
    for signal in case.duty_cycle:
        target = signal.variable
        name = loop.signals.setpoint if target == control.output else loop.name_of(target)
        model = model.prescribe(name, signal.signal())
    for name, known in loop.known.items():
        model = model.prescribe(name, known)
    return model, loop
