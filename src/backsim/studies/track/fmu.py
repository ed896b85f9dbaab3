"""The FMU of the closed loop: the loop ``backsim track`` runs, for hardware in the loop
(``backsim export CASE --fmu --closed-loop``).

The loop is built as :mod:`.loop` builds it for the case's ``[control]`` table, the
controller designed on the same backward run, but the signals it takes from that run
and from the duty cycle are FMU inputs instead of splines inside it
(``known_inputs``): the feedforward ``u_ff`` (the backward run's freed input), the
setpoint ``x_p_ref`` (the prescribed trajectory), a state feedback's references
``v_p_ref``, ... (the backward run's states) and the plant's other inputs (the load
``F_ext``). None needs a time derivative: the law is static in them. The outputs are
the tracked variable ``x_p``, the actuator command ``u`` (after the limit) and the
tracking error ``x_p_error = x_p - x_p_ref``; the controller's gains
(``controller.K_1_j``, or the PID's ``controller.k_p``, ...) are tunable parameters
beside the plant's (``HSS.A_p``).

The plant's states start where the backward run has them at ``t_start``
(``initial="exact"`` start values, :meth:`ClosedLoop.start_values`), as in
``backsim track``: driven by the backward run's signals, the FMU follows the
trajectory ``backsim track`` computes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from backsim.compiler import compile_model
from backsim.fmi import KINDS, Experiment, Fmu, export_fmu
from backsim.studies.case import Case
from backsim.studies.evaluate import VariantRun, evaluate
from backsim.studies.track.loop import Law, LoopSignals, closed_loop_model
from backsim.studies.track.study import control_of, controller_law

__all__ = ["ClosedLoopFmu", "closed_loop_fmu"]


@dataclass(frozen=True, eq=False)
class ClosedLoopFmu:
    """The closed loop's ``fmu``, the controller ``law`` in it, the ``backward`` run it
    was designed on (whose signals drive it as the case's loop), and where its
    variables are (``signals``: setpoint, output, demand, command, error)."""

    fmu: Fmu
    law: Law
    backward: VariantRun
    signals: LoopSignals

    @property
    def inputs(self) -> tuple[str, ...]:
        """The FMU's inputs, in the order of their value references."""
        return self.fmu.interface.inputs

    @property
    def outputs(self) -> tuple[str, ...]:
        """The tracked variable, the actuator command and the tracking error."""
        return self.fmu.interface.outputs


def closed_loop_fmu(
    case: Case,
    identifier: str,
    variant: str | None = None,
    *,
    kinds: Sequence[str] = KINDS,
    jit: bool | None = None,
) -> ClosedLoopFmu:
    """The FMU ``identifier`` (its C identifier) of the closed loop of ``case``'s
    ``[control]`` table for ``variant`` (default: the baseline), see the module
    docstring; ``kinds``: ``"me"`` and/or ``"cs"``; ``jit``: for the backward run.

    Raises
    ------
    CaseError
        The case has no ``[control]`` table, or its controller cannot be designed.
    FmuError
        A wrong option, or no (working) C compiler.
    BuildError, SimulationError
        The loop cannot be compiled, or the backward run fails.
    """
    control = control_of(case)
    chosen = case.variant(variant) if variant is not None else case.baseline
    backward = evaluate(case, [chosen.name], jit=jit).runs[0]
    law = controller_law(case, control, backward.result)
    model, loop = closed_loop_model(
        case, control, law, backward.result, feedforward=control.feedforward, known_inputs=True
    )
    s = case.simulation
    # The names of the states as the loop is compiled (the compiler keeps one name of an
    # alias), to give each plant state its start on the backward run.
    states = compile_model(model, init="start", t0=s.t_start).compiled.state_names
    signals = loop.signals
    prescribed = tuple(model.name_of(v) for v, _ in model.prescriptions)
    fmu = export_fmu(
        model,
        identifier,
        kinds=kinds,
        parameters=loop.parameters(chosen.parameters),
        init="start",
        t0=s.t_start,
        inputs=prescribed,
        outputs=(signals.output, signals.command, signals.error),
        states=loop.start_values(states),
        name=f"{case.title}: {chosen.label}, closed loop",
        description=" ".join(case.description.split()),
        experiment=Experiment(s.t_start, s.t_end, s.rtol, s.output_step),
    )
    return ClosedLoopFmu(fmu, law, backward, signals)
