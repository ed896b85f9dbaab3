"""One local search: scipy's COBYQA or COBYLA from one start, within its share of the
simulations.

The search works on normalized design coordinates in ``[0, 1]``
(:meth:`~backsim.studies.optimize.design.DesignVariable.to_value`); the objective is
divided by a reference (that of the base variant) and the constraints are held to
``<= -margin`` so that the search's points land strictly inside. A simulation that
fails (the inverse ceases to exist: the drive cannot follow the duty cycle) is
infeasible: every constraint gets :data:`~backsim.studies.optimize.criteria.PENALTY_CONSTRAINT`,
the objective that of the nearest design of the same search that ran, so that the
models of the search stay smooth while the constraints' models learn the edge.

Each new simulation is appended to the journal; a design found there is not simulated
again.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from backsim.studies.optimize.criteria import PENALTY_CONSTRAINT
from backsim.studies.optimize.evaluation import (
    Evaluation,
    built_model,
    design_variant,
    evaluation_of,
    simulate_design,
)
from backsim.studies.optimize.journal import Journal, Record, design_key
from backsim.studies.optimize.settings import Settings
from backsim.studies.simulators import BuiltSimulator

__all__ = ["FIRST_STEP", "PENALTY_OBJECTIVE", "LocalTask", "local_search"]

#: The normalized objective of a failed simulation when no design of its search ran yet.
PENALTY_OBJECTIVE = 2.0
#: First step of each local search (trust-region radius), in normalized coordinates.
FIRST_STEP = 0.25


class _BudgetSpent(Exception):
    """The local search has used the simulations given to it (control flow only)."""


@dataclass(frozen=True)
class LocalTask:
    """What a local search needs, picklable: the case file, the settings, the base
    parameters [SI], the names of the constraints in order (and those held without the
    margin) and the reference objective (that of the base variant: the objective is
    divided by it); the journal that every new evaluation is appended to (None: none),
    and the records read from it (by :func:`~backsim.studies.optimize.journal.design_key`),
    which are not simulated again."""

    case_path: str
    settings: Settings
    base: Mapping[str, float]
    names: tuple[str, ...]
    unmargined: frozenset[str]
    reference: float
    journal: Journal | None = None
    memo: Mapping[tuple[str, ...], Record] = field(default_factory=dict)


@dataclass
class _Search:
    """One local search's evaluations (a working object)."""

    built: BuiltSimulator
    task: LocalTask
    start: int
    budget: int
    log: list[Evaluation] = field(default_factory=list)
    cache: dict[tuple[float, ...], tuple[float, np.ndarray]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    ran: list[tuple[np.ndarray, float]] = field(default_factory=list)

    def point(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        """Normalized objective and constraint vector (<= 0 holds) at coordinates ``z``."""
        key = tuple(float(v) for v in np.clip(z, 0.0, 1.0))
        if key in self.cache:
            return self.cache[key]
        if len(self.log) >= self.budget:
            raise _BudgetSpent
        s = self.task.settings
        design = {d.name: d.to_value(v) for d, v in zip(s.design, key, strict=True)}
        # A design simulated before (an interrupted run of the same problem) is not
        # simulated again: the search is deterministic, so it replays up to there.
        record = self.task.memo.get(design_key(design, [d.name for d in s.design]))
        if record is None:
            record = self._simulate(design)
        ev = replace(record.evaluation, start=self.start)
        self.notes.extend(n for n in record.notes if n not in self.notes)
        n = len(self.task.names)
        if not record.ran:
            out = (self.nearest(key), np.full(n, PENALTY_CONSTRAINT))
        else:
            margin = [0.0 if k in self.task.unmargined else s.margin for k in self.task.names]
            g = np.array([ev.constraints.get(k, PENALTY_CONSTRAINT) for k in self.task.names])
            out = (ev.objective / self.task.reference, g + np.array(margin))
            self.ran.append((np.array(key), out[0]))
        self.log.append(ev)
        self.cache[key] = out
        return out

    def _simulate(self, design: Mapping[str, float]) -> Record:
        """Simulate ``design`` and append it to the journal."""
        variant = design_variant("design", self.task.base, design)
        run, error, seconds, notes = simulate_design(self.built, variant)
        if run is None:
            ev = Evaluation(-1, self.start, design, math.nan, math.nan, {}, False, error, seconds)
        else:
            ev = evaluation_of(run, self.task.settings, design, self.start, seconds)
        record = Record(ev, run is not None, notes)
        if self.task.journal is not None:
            self.task.journal.append(record)
        return record

    def nearest(self, z: Sequence[float]) -> float:
        """The normalized objective of the design nearest to ``z`` that ran."""
        if not self.ran:
            return PENALTY_OBJECTIVE
        dist = [float(np.sum((p - np.asarray(z)) ** 2)) for p, _ in self.ran]
        return self.ran[int(np.argmin(dist))][1]


def local_search(
    task: LocalTask, start: int, z0: Sequence[float], budget: int
) -> tuple[list[Evaluation], str, list[str]]:
    """One local search from normalized coordinates ``z0`` with at most ``budget``
    simulations, in this process (a worker's or the caller's).

    Returns
    -------
    evaluations, message, notes
        Its evaluations in order (not yet numbered), scipy's message (or why it
        stopped), and the warnings' texts of its simulations.
    """
    from scipy.optimize import Bounds, NonlinearConstraint, minimize

    s = task.settings
    search = _Search(built_model(task.case_path, s), task, start, budget)
    d = len(z0)
    cons = NonlinearConstraint(lambda z: search.point(z)[1], -np.inf, 0.0)
    if s.method == "cobyqa":
        options: dict[str, Any] = {
            "maxfev": budget,
            "initial_tr_radius": FIRST_STEP,
            "final_tr_radius": 1e-4,
        }
    else:
        options = {"maxiter": budget, "rhobeg": FIRST_STEP, "tol": 1e-4}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # scipy's notes on infeasible starts
            res = minimize(
                lambda z: search.point(z)[0],
                np.asarray(z0, dtype=float),
                method=s.method.upper(),
                bounds=Bounds(np.zeros(d), np.ones(d)),
                constraints=[cons],
                options=options,
            )
        message = str(res.message)
    except _BudgetSpent:
        message = f"stopped after {budget} simulations (its share of max_evals)"
    return search.log, message, search.notes
