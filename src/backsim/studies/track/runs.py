"""The closed loop built once and run for a parameter set, judged as the case asks.

:class:`LoopSimulator` compiles the closed loop (:mod:`.loop`) with the case's
simulation settings, limits and watched variables, and each :meth:`LoopSimulator.run`
gives a :class:`LoopRun`: the run analysed like a backward one (energies per phase,
peaks, violations: :func:`backsim.studies.evaluate.analyse`), its tracking
(:mod:`.metrics`), what it adds to the backward run's energy and limits, and the poles
of the loop along it (:mod:`.stability`).

Initial state: the drive starts where the backward run has it at ``t_start`` (every
state of the plant at its first value there, :meth:`ClosedLoop.start_values`), with
the simulation's ``init = "start"``: the forward run starts on the trajectory of
perfect control, so that what it does differently is the controller's doing, not a
start transient. The backward run's own start is the case's (``init = "steady"`` for
the servo: at rest), which the forward model could not find by itself, its position
being free (an integrator has no steady position).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

from backsim.interrupts import Interrupted
from backsim.simulate import Result, SimulationError
from backsim.studies.case import Case, ControlSpec, Variant
from backsim.studies.evaluate import VariantRun, analyse, build_simulator, watched
from backsim.studies.track.loop import Law, closed_loop_model
from backsim.studies.track.metrics import Against, Tracking, against, tracking
from backsim.studies.track.stability import LoopStability, loop_stability

__all__ = ["LoopRun", "LoopSimulator"]


@dataclass(frozen=True, eq=False)
class LoopRun:
    """One closed-loop run: ``run`` as a backward run is reported, ``tracking`` per
    phase (and ``"total"``), ``against`` the backward run, ``stability`` of the loop,
    and whether the backward run's input was fed forward."""

    run: VariantRun
    tracking: Mapping[str, Tracking]
    against: Against
    stability: LoopStability
    feedforward: bool

    @property
    def name(self) -> str:
        return self.run.name

    def to_dict(self) -> dict[str, object]:
        return {
            "label": self.run.variant.label,
            "feedforward": self.feedforward,
            "tracking": {name: t.to_dict() for name, t in self.tracking.items()},
            "against_backward": self.against.to_dict(),
            "stability": self.stability.to_dict(),
        }


class LoopSimulator:
    """The closed loop of ``case`` around ``backward``'s variant, controlled by
    ``law``, with or without ``feedforward``; built once (``jit`` as for
    :func:`backsim.build`)."""

    def __init__(
        self,
        case: Case,
        control: ControlSpec,
        law: Law,
        backward: VariantRun,
        *,
        feedforward: bool,
        jit: bool | None = None,
    ):
        self.case, self.control, self.backward = case, control, backward
        self.feedforward = feedforward
        model, self.loop = closed_loop_model(
            case, control, law, backward.result, feedforward=feedforward
        )
        loop = self.loop
        signals = loop.signals
        self.signals = signals
        limits = {
            loop.name_of(lim.variable): tuple(
                loop.parameter_name(b) if isinstance(b, str) else b for b in (lim.lower, lim.upper)
            )
            for lim in case.limits
        }
        watch = (*(loop.name_of(n) for n in watched(case)), signals.demand, signals.output)
        self.sim = build_simulator(
            case,
            model,
            init="start",
            # A forward model has no zero dynamics to check; the loop's own stability
            # is checked along each run (stability.py).
            check_stability=False,
            limits=limits,
            watch=tuple(dict.fromkeys(watch)),
            jit=jit,
        )
        self.build_s = float(self.sim.build_s)
        self.start = loop.start_values(self.sim.compilation.report()["states"])  # type: ignore[arg-type]

    def run(self, name: str, label: str, parameters: Mapping[str, float]) -> LoopRun:
        """Run the loop with the plant's ``parameters`` (by the case's names), as run
        ``name`` (its folder) labelled ``label``.

        Raises
        ------
        SimulationError
            The run fails (its ``variant`` is ``name``, its ``partial`` the results up to
            the failure).
        """
        try:
            result = self.sim.run(self.loop.parameters(parameters), start=self.start)
        except SimulationError as err:
            raise SimulationError(
                f"{label}: {err}", time=err.time, partial=err.partial, variant=name
            ) from err
        except Interrupted as err:  # its partial results are this run's (kept by the study)
            err.variant = name
            raise
        base = self.backward.variant
        changed = tuple(k for k in parameters if parameters[k] != base.parameters.get(k))
        variant = Variant(name, label, dict(parameters), (*base.overrides, *changed))
        run = analyse(self.case, variant, self._case_names(result), self.build_s, self.sim.aliases)
        c = self.control
        return LoopRun(
            run=run,
            tracking=tracking(run.result, self.signals, self.case, c.lower, c.upper),
            against=against(run, self.backward),
            stability=loop_stability(self.sim, result, self.signals),
            feedforward=self.feedforward,
        )

    def _case_names(self, result: Result) -> Result:
        """``result`` with the bounds that a plant's parameter gives named by the case's
        name of the parameter (``p_S``, not ``HSS.p_S``)."""
        prefix = f"{self.loop.plant.name}."
        bounds = tuple(
            dataclasses.replace(b, parameter=b.parameter.removeprefix(prefix)) if b.parameter else b
            for b in result.bounds
        )
        return dataclasses.replace(result, bounds=bounds)
