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

The plant's top-level variables are aliased on the wrapper under the same names (the
compiler eliminates aliases, so they cost nothing): the closed loop's results name the
drive's variables as the backward run does (``x_p``, ``E_in``), and the case's energies,
limits, peaks and figures read them unchanged. The plant's parameters are its own,
``HSS.A_p``: :meth:`ClosedLoop.parameter_name` gives the name.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from backsim.library.blocks import Source
from backsim.library.control import PID, Feedforward, FirstOrderLowPass, Saturation, StateFeedback
from backsim.library.signals import Constant
from backsim.model.component import Component
from backsim.model.errors import ModelError
from backsim.model.model import Model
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
    ``demand`` (the command before the actuator's limit) and ``command`` (after it, the
    plant's input)."""

    setpoint: str
    output: str
    demand: str
    command: str


class ClosedLoop(Component):
    """The plant ``plant`` driven by the controller ``law`` as ``control`` says (see the
    module docstring); ``backward``: the run whose input is fed forward, whose states
    are a state feedback's references (with ``feedforward``) and whose first values
    start the measurement filters.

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
        self.feedforward: Feedforward | None = None
        if feedforward:
            self.feedforward = Feedforward("feedforward", backward, control.input)
            self.add(self.feedforward)
        if isinstance(law, PIDSpec):
            self.signals = self._pid(law)
        else:
            self.signals = self._state_feedback(law, feedforward)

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
            feedforward=self.feedforward is not None,
            error_nominal=y.nominal,
            output_nominal=u.nominal,
        )
        self.add(pid)
        self.equations((pid.u_m == self._measured(1, y)).named(f"{c.output} measured"))
        if self.feedforward is not None:
            self.connect(self.feedforward.y, pid.u_ff)
        self.connect(pid.y, u)
        return LoopSignals("controller.u_s", self.name_of(c.output), "controller.v", c.input)

    def _state_feedback(self, law: StateFeedbackDesign, feedforward: bool) -> LoopSignals:
        c, u = self.control, self.u
        fb = StateFeedback(
            "controller",
            law.K,
            N=law.K,  # u = K (x_ref - x)
            state_units=[s or "1" for s in law.units],
            output_units=u.unit,
            reference_units=[s or "1" for s in law.units],
            nominal=u.nominal,
        )
        self.add(fb)
        setpoint = f"controller.r{law.output_index + 1}"
        for j, state in enumerate(law.states):
            var = self._plant_variable(state)
            self.equations((fb.x[j] == self._measured(j + 1, var)).named(f"{state} measured"))
            if j == law.output_index:
                continue  # its reference is the setpoint
            ref: Source = (
                Feedforward(f"reference{j + 1}", self.backward, state)
                if feedforward
                else Source(f"reference{j + 1}", Constant(self._first(state)), unit=var.unit)
            )
            self.add(ref)
            self.connect(ref.y, fb.r[j])
        demand = fb.u[0] + (self.feedforward.y if self.feedforward is not None else 0.0)
        if c.upper is None or c.lower is None:
            self.equations((u == demand).named(f"{c.input} commanded"))
            return LoopSignals(setpoint, self.name_of(c.output), c.input, c.input)
        limit = Saturation("limit", c.upper, c.lower, unit=u.unit, nominal=u.nominal)
        self.add(limit)
        self.equations((limit.u == demand).named(f"{c.input} demanded"))
        self.connect(limit.y, u)
        return LoopSignals(setpoint, self.name_of(c.output), "limit.u", c.input)


def closed_loop_model(
    case: Case, control: ControlSpec, law: Law, backward: Result, *, feedforward: bool
) -> tuple[Model, ClosedLoop]:
    """The closed loop of ``case`` as a model: the setpoint given by the duty cycle's
    reference of the tracked output, the plant's other prescribed inputs by theirs."""
    loop = ClosedLoop(case.model.factory(), control, law, backward, feedforward=feedforward)
    model = Model(loop)
    for signal in case.duty_cycle:
        target = signal.variable
        name = loop.signals.setpoint if target == control.output else loop.name_of(target)
        model = model.prescribe(name, signal.signal())
    return model, loop
