"""The multi-start search: local searches from the points of a Latin hypercube, the
best design among all their evaluations, and what is active at it.

The simulator gives no sensitivities, so the search is derivative-free: scipy's COBYQA
(Powell's derivative-free trust-region SQP with quadratic models, default) or COBYLA
(linear models), on normalized design coordinates, started from several points of a
Latin hypercube (fixed seed) to avoid poor local optima. The simulations in all
(``max_evals``) are shared equally by the starts; the starts run in worker processes,
and the result does not depend on how many. The optimum is the best feasible
evaluation; it is simulated once more and analysed like a variant of the case
(energies, violations), and compared with every named variant. Constraints within a
tolerance of 0 there, and design bounds reached, are reported active.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from concurrent.futures import as_completed
from dataclasses import replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

from backsim.simulate import SimulationError
from backsim.studies.case import Case
from backsim.studies.evaluate import VariantRun
from backsim.studies.optimize.criteria import PENALTY_CONSTRAINT
from backsim.studies.optimize.design import DesignVariable
from backsim.studies.optimize.evaluation import (
    Evaluation,
    bound_name,
    built_model,
    design_variant,
    evaluation_of,
    measure,
    simulate_design,
)
from backsim.studies.optimize.journal import Journal, Record, problem_identity
from backsim.studies.optimize.local import FIRST_STEP, LocalTask, local_search
from backsim.studies.optimize.optimum import Optimum, StartReport
from backsim.studies.optimize.settings import Settings, base_variant
from backsim.studies.parallel import WorkerPool
from backsim.studies.sampling import unit_samples
from backsim.studies.simulators import BuiltSimulator

__all__ = ["optimize"]

#: What a local search returns: its evaluations, scipy's message, the notes.
_Outcome = tuple[list[Evaluation], str, list[str]]


def optimize(
    case: Case,
    settings: Settings,
    *,
    workers: int = 1,
    progress: Callable[[str], None] | None = None,
    journal: str | Path | None = None,
) -> Optimum:
    """Minimize ``settings.objective`` over ``settings.design`` subject to the case's
    limits and ``settings.constraints`` (see the module docstring).

    Parameters
    ----------
    case
        The case file: the model, the duty cycle, the limits, the variants.
    settings
        The problem and the search.
    workers
        Processes running the local searches (each builds the model once; the result
        does not depend on it; 1: in this process).
    progress
        Gets a line per finished start.
    journal
        A file (JSON lines) that every simulated design is appended to as it finishes;
        designs of the same problem found there (a run that was interrupted or killed)
        are not simulated again, so the same search replays up to where it stopped and
        goes on (see :mod:`backsim.studies.optimize.journal`).

    Raises
    ------
    SimulationError
        Neither the base variant nor the center of the design box simulates, or the
        optimum does not simulate again (past a time limit).
    backsim.interrupts.Interrupted
        Ctrl-C or SIGTERM; the workers are stopped at once.
    """
    tic = time.perf_counter()
    say = progress or (lambda _text: None)
    base = base_variant(case, settings)
    build_tic = time.perf_counter()
    built = built_model(str(case.path), settings, case)
    build_s = time.perf_counter() - build_tic
    notes = [text for _, text in built.notes]

    # The named variants: for the comparison, the constraint names and the reference.
    variants: dict[str, VariantRun | None] = {}
    figures: dict[str, Evaluation] = {}
    errors: dict[str, str] = {}
    for v in case.variants:
        run, error, seconds, more = simulate_design(built, v)
        notes.extend(n for n in more if n not in notes)
        variants[v.name] = run
        if run is None:
            errors[v.name] = error
            continue
        design = {d.name: v.parameters[d.name] for d in settings.design}
        figures[v.name] = evaluation_of(run, settings, design, -1, seconds)
    ran = [r for r in variants.values() if r is not None]
    if base.name in figures:
        reference = abs(figures[base.name].objective) or 1.0
    else:
        center = {d.name: d.to_value(0.5) for d in settings.design}
        run, error, _, _ = simulate_design(built, design_variant("center", base.parameters, center))
        if run is None:
            raise SimulationError(
                f"neither the variant {base.name!r} nor the center of the design box "
                f"simulates: {errors.get(base.name, '')} / {error}"
            )
        ran.append(run)
        reference = abs(measure(run, settings)[0]) or 1.0
    names = [bound_name(b) for b in ran[0].bounds if b.variable in ran[0].result]
    names += [c.text for c in settings.constraints]
    fixed = _fixed_constraints(ran, built, settings.design)
    book: Journal | None = None
    memo: dict[tuple[str, ...], Record] = {}
    if journal is not None:
        Path(journal).parent.mkdir(parents=True, exist_ok=True)
        book = Journal(
            str(Path(journal).resolve()),
            problem_identity(case, settings, base.parameters),
            tuple(d.name for d in settings.design),
        )
        memo = book.read()
        book.end_line()
    task = LocalTask(
        str(case.path), settings, dict(base.parameters), tuple(names), fixed, reference, book, memo
    )

    z_starts = unit_samples(settings.starts, len(settings.design), settings.seed, "lhs")
    share, extra = divmod(settings.max_evals, settings.starts)
    budgets = [share + (1 if i < extra else 0) for i in range(settings.starts)]
    jobs = [(i, z, b) for i, (z, b) in enumerate(zip(z_starts, budgets, strict=True)) if b > 0]
    outcomes: dict[int, _Outcome] = {}

    def finished(i: int, outcome: _Outcome) -> None:
        outcomes[i] = outcome
        ok = [e.objective for e in outcome[0] if e.feasible]
        best_text = f"best {min(ok):.6g} {settings.objective.unit}" if ok else "none feasible"
        say(
            f"start {i + 1}/{settings.starts}: {len(outcome[0])} simulations, {best_text} "
            f"({len(outcomes)}/{len(jobs)} done, {time.perf_counter() - tic:.0f} s)"
        )

    if workers <= 1 or len(jobs) <= 1:
        for i, z, b in jobs:
            finished(i, local_search(task, i, tuple(z), b))
    else:
        # Ctrl-C, SIGTERM, a failed search: the pool stops the other searches at once
        # (what they simulated is in the journal).
        with WorkerPool(min(workers, len(jobs)), _start_worker, (str(case.path), settings)) as pool:
            futures = pool.submit_all(local_search, [(task, i, tuple(z), b) for i, z, b in jobs])
            start_of = {f: i for f, (i, _, _) in zip(futures, jobs, strict=True)}
            for f in as_completed(futures):
                finished(start_of[f], f.result())

    log: list[Evaluation] = []
    reports = []
    for i, z, _ in jobs:
        evs, message, found = outcomes[i]
        notes.extend(n for n in found if n not in notes)
        evs = [replace(e, index=len(log) + k) for k, e in enumerate(evs)]
        log += evs
        ok = [e.objective for e in evs if e.feasible]
        reports.append(
            StartReport(
                i,
                tuple(float(v) for v in z),
                {s.name: s.to_value(v) for s, v in zip(settings.design, z, strict=True)},
                len(evs),
                min(ok) if ok else math.nan,
                message,
            )
        )
    if not log:
        raise SimulationError("the optimization made no simulation (max_evals is 0)")
    best = _select(log)
    run = None
    if not best.error:  # else no design simulated: the files say so, exit code 1
        run, error, _, _ = simulate_design(
            built, design_variant("optimum", base.parameters, best.design)
        )
        if run is None:  # the runs are deterministic: only past a time limit
            raise SimulationError(f"the optimum does not simulate again: {error}")
        run = replace(run, variant=replace(run.variant, label="optimum"))
    else:
        notes.append(f"none of the {len(log)} designs simulated; the first failure: {best.error}")
    return Optimum(
        case=case,
        settings=settings,
        base=base,
        best=best,
        run=run,
        active=_active(settings, best, fixed) if run is not None else (),
        evaluations=tuple(log),
        starts=tuple(reports),
        variants=MappingProxyType(variants),
        variant_figures=MappingProxyType(figures),
        variant_errors=MappingProxyType(errors),
        build_s=build_s,
        seconds=time.perf_counter() - tic,
        method=MappingProxyType(_method_description(settings, workers, built)),
        notes=tuple(notes),
    )


def _start_worker(case_path: str, settings: Settings) -> None:
    """Initializer of a worker process: build the simulator once, right away."""
    built_model(case_path, settings)


def _select(log: Sequence[Evaluation]) -> Evaluation:
    """The best feasible evaluation, else the one that breaks its constraints least."""
    feasible = [e for e in log if e.feasible]
    if feasible:
        return min(feasible, key=lambda e: (e.objective, e.index))
    ran = [e for e in log if not e.error]
    if ran:
        return min(ran, key=lambda e: (e.worst, e.index))
    return log[0]


def _active(settings: Settings, best: Evaluation, fixed: frozenset[str]) -> tuple[str, ...]:
    """Constraints within ``active_tol`` of 0 at ``best`` (not those that hold the same
    for every design, ``fixed``) and design bounds within it in normalized coordinates."""
    out = [
        name
        for name, g in best.constraints.items()
        if abs(g) <= settings.active_tol and name not in fixed
    ]
    for d in settings.design:
        z = d.to_coordinate(best.design[d.name])
        unit = "" if d.display_unit in ("", "1") else f" {d.display_unit}"
        if z <= settings.active_tol:
            out.append(f"{d.name} >= {d.shown(d.lower):g}{unit} (lower bound)")
        elif z >= 1.0 - settings.active_tol:
            out.append(f"{d.name} <= {d.shown(d.upper):g}{unit} (upper bound)")
    return tuple(out)


def _fixed_constraints(
    runs: Sequence[VariantRun], built: BuiltSimulator, design: Sequence[DesignVariable]
) -> frozenset[str]:
    """Bounds on prescribed variables whose limit no design parameter moves: they hold
    (or not) the same for every design, so the search keeps no margin to them and they
    are never reported active."""
    prescribed = built.prescribed()
    names = {d.name for d in design}
    out = set()
    for run in runs:
        for b in run.bounds:
            if b.variable in prescribed and (b.parameter is None or b.parameter not in names):
                out.add(bound_name(b))
    return frozenset(out)


def _method_description(settings: Settings, workers: int, built: BuiltSimulator) -> dict[str, Any]:
    """The method as ``optimum.json`` records it."""
    name = {"cobyqa": "COBYQA", "cobyla": "COBYLA"}[settings.method]
    what = {
        "cobyqa": "derivative-free trust-region SQP with quadratic models (scipy.optimize)",
        "cobyla": "derivative-free, linear approximations of objective and constraints "
        "(scipy.optimize)",
    }[settings.method]
    return {
        "name": name,
        "description": what,
        "derivative_free": True,
        "why_derivative_free": "the simulator exposes no sensitivities of the trajectory "
        "with respect to the parameters",
        "starts": settings.starts,
        "first_step": FIRST_STEP,
        "start_design": "Latin hypercube in normalized coordinates (scipy.stats.qmc)",
        "seed": settings.seed,
        "max_evals": settings.max_evals,
        "coordinates": {d.name: "log" if d.log else "linear" for d in settings.design},
        "constraint_margin": settings.margin,
        "active_tolerance": settings.active_tol,
        "failed_simulation": "infeasible: every normalized constraint "
        f"{PENALTY_CONSTRAINT}, the objective of the nearest design that ran",
        "jit": settings.jit,
        # What ran (the jit falls back to the interpreter without a C compiler); the
        # two agree to the 7th digit, within the tolerances.
        "compiled_code": built.sim.compiled_code,
        "max_steps": settings.max_steps,
        "time_limit_s": settings.time_limit_s,
        "workers": workers,
    }
