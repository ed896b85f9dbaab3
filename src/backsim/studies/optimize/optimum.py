"""The outcome of an optimization: the optimum, the local searches, the comparison with
the case's variants, and its plain data for ``optimum.json``."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from backsim import __version__
from backsim.studies.case import Case, Variant
from backsim.studies.evaluate import VariantRun
from backsim.studies.optimize.evaluation import Evaluation
from backsim.studies.optimize.settings import Settings

__all__ = ["Optimum", "StartReport"]


@dataclass(frozen=True)
class StartReport:
    """One local search: its start point (normalized and in model units), the number
    of simulations it used, the best feasible objective it reached (nan if none), and
    scipy's message."""

    index: int
    start: tuple[float, ...]
    design: Mapping[str, float]
    evaluations: int
    best_objective: float
    message: str


@dataclass(frozen=True, eq=False)
class Optimum:
    """The outcome of :func:`~backsim.studies.optimize.search.optimize`.

    ``best``: the best feasible evaluation (else the least infeasible one; then
    ``feasible`` is False); ``run``: its simulation analysed like a variant (None when
    no design of the search simulated: then ``best.error`` says why);
    ``active``: the constraints and design bounds active at it; ``variants``: the
    case's variants simulated for comparison (name -> run, None if the run failed, see
    ``variant_errors``) with their figures (``variant_figures``); ``evaluations``: every
    simulation of the search, in the order of the starts; ``seconds``: wall time of the
    whole optimization, builds included [s].
    """

    case: Case
    settings: Settings
    base: Variant
    best: Evaluation
    run: VariantRun | None
    active: tuple[str, ...]
    evaluations: tuple[Evaluation, ...]
    starts: tuple[StartReport, ...]
    variants: Mapping[str, VariantRun | None]
    variant_figures: Mapping[str, Evaluation]
    variant_errors: Mapping[str, str]
    build_s: float
    seconds: float
    method: Mapping[str, Any]
    notes: tuple[str, ...] = ()

    @property
    def feasible(self) -> bool:
        """Whether the best design holds every limit and extra constraint."""
        return self.best.feasible

    @property
    def design(self) -> Mapping[str, float]:
        """The best design: name -> value [model unit]."""
        return self.best.design

    @property
    def failed(self) -> int:
        """Evaluations whose simulation failed."""
        return sum(bool(e.error) for e in self.evaluations)

    def comparison(self) -> dict[str, dict[str, Any]]:
        """Every named variant against the optimum."""
        s = self.settings
        out = {}
        for name, vrun in self.variants.items():
            v = self.case.variant(name)
            entry: dict[str, Any] = {
                "label": v.label,
                "design": {d.name: v.parameters[d.name] for d in s.design},
                "within_bounds": all(d.lower <= v.parameters[d.name] <= d.upper for d in s.design),
            }
            if vrun is None:
                entry.update(error=self.variant_errors.get(name, ""), energy_in_J=None)
            else:
                ev = self.variant_figures[name]
                change = None
                if ev.objective and math.isfinite(ev.objective):
                    change = 100.0 * (self.best.objective - ev.objective) / abs(ev.objective)
                entry.update(
                    energy_in_J=vrun.total.energy_in,
                    objective=ev.objective,
                    feasible=ev.feasible,
                    violations=len(vrun.violations),
                    optimum_change_pct=change,
                )
            out[name] = entry
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``optimum.json`` (SI units; names carry the unit)."""
        s = self.settings
        run = self.run
        parameters = (
            dict(run.variant.parameters) if run else {**self.base.parameters, **self.design}
        )
        return {
            "backsim_version": __version__,
            "case": str(self.case.path),
            "title": self.case.title,
            **self.case.presentation(),
            "base_variant": self.base.name,
            "objective": {"figure": s.objective.text, "unit": s.objective.unit},
            "objective_value": self.best.objective,
            "design": dict(self.design),
            "design_units": {d.name: d.unit for d in s.design},
            "design_display": {
                d.name: {"value": d.shown(self.design[d.name]), "unit": d.display_unit}
                for d in s.design
            },
            "bounds": {d.name: [d.lower, d.upper] for d in s.design},
            "feasible": self.feasible,
            "energy_in_J": run.total.energy_in if run else None,
            "phases": {name: b.to_dict() for name, b in run.phases.items()} if run else {},
            "violations": [v.to_dict() for v in run.violations] if run else [],
            "error": "" if run else self.best.error,
            "constraints": {
                name: {"value": g, "active": name in self.active}
                for name, g in self.best.constraints.items()
            },
            "extra_constraints": [c.text for c in s.constraints],
            "active_constraints": list(self.active),
            "method": dict(self.method),
            "evaluations": len(self.evaluations),
            "failed_evaluations": self.failed,
            "best_evaluation": self.best.index,
            "starts": [
                {
                    "start": st.index,
                    "design": dict(st.design),
                    "evaluations": st.evaluations,
                    "best_objective": st.best_objective,
                    "message": st.message,
                }
                for st in self.starts
            ],
            "comparison": self.comparison(),
            "variant_summaries": {
                name: r.summary() for name, r in self.variants.items() if r is not None
            },
            "parameters": parameters,
            "summary": run.summary() if run else None,
            "build_s": self.build_s,
            "seconds": self.seconds,
            "notes": list(self.notes),
        }
