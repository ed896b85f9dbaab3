"""The settings of an optimization: the problem (design, objective, constraints) and
the search (starts, budget, method), from the case's ``[study.optimize]`` table and the
caller's options.

::

    [study.optimize]
    objective = "energy_in"                     # default
    constraints = ["max(p_A) <= 180 bar"]       # extra constraints (default none)
    variant = "table2"                          # gives the other parameters
    starts = 6
    max_evals = 300
    seed = 0
    method = "cobyqa"
    design = { A_p = ["3 cm^2", "10 cm^2"], alpha = [0.3, 1] }

Options (the command line's, or keyword arguments) replace the table's entries one by
one; a design given as options replaces the table's design as a whole.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from backsim.simulate.jit import jit_default
from backsim.studies.case import Case, Reader, Variant
from backsim.studies.optimize.criteria import (
    Constraint,
    Figure,
    parse_constraint,
    parse_figure,
)
from backsim.studies.optimize.design import DesignVariable, parse_design, parse_design_option

__all__ = [
    "MAX_EVALS",
    "MAX_STARTS",
    "METHODS",
    "STUDY_KEYS",
    "Settings",
    "base_variant",
    "settings_from_case",
    "settings_from_options",
    "settings_from_table",
]

#: Bounds on the search's size (a guard against a typo: each evaluation is a simulation).
MAX_STARTS = 10_000
MAX_EVALS = 1_000_000
#: Derivative-free local methods of scipy.optimize.minimize that are offered.
METHODS = ("cobyqa", "cobyla")
#: The keys of a ``[study.optimize]`` table.
STUDY_KEYS = (
    "design",
    "objective",
    "constraints",
    "variant",
    "starts",
    "max_evals",
    "seed",
    "method",
)


@dataclass(frozen=True)
class Settings:
    """What to optimize and how.

    ``design``: the parameters varied; ``objective``: the figure minimized;
    ``constraints``: extra constraints (the case's limits always apply); ``variant``:
    the variant giving every other parameter (default: the baseline); ``starts``:
    Latin-hypercube starting points (``seed``); ``max_evals``: simulations in all
    (shared by the starts); ``method``: one of :data:`METHODS`; ``margin``: the
    normalized constraints are held to ``<= -margin`` in the search so that its points
    land strictly inside; ``active_tol``: a constraint whose normalized value is within
    this of 0 (a design bound within it in normalized coordinates) is reported active;
    ``jit``: compile the model with gcc (default: when a C compiler is there, unless
    ``BACKSIM_JIT=0``); ``max_steps``: the steps of one integrator call
    (``SimulationOptions.max_num_steps``): a design whose inverse ceases to exist makes
    the integrator grind with tiny steps; a call that gets nowhere is a crawl and the
    run stops (its total work is bounded by ``max_work`` as well), after a fixed amount
    of work, the same on every machine, so the same command gives the same optimum
    anywhere; ``time_limit_s`` [s]: a last-resort wall-clock guard on one simulation
    (``SimulationOptions.max_wall_s``; None, the default: none; a run stopped by it
    makes the result depend on the machine's load).
    """

    design: tuple[DesignVariable, ...]
    objective: Figure
    constraints: tuple[Constraint, ...] = ()
    variant: str = ""
    starts: int = 6
    max_evals: int = 300
    seed: int = 0
    method: str = "cobyqa"
    margin: float = 1e-4
    active_tol: float = 5e-3
    jit: bool = field(default_factory=jit_default)
    max_steps: int = 500
    time_limit_s: float | None = None


def base_variant(case: Case, settings: Settings) -> Variant:
    """The variant that gives every parameter outside the design (default: the
    baseline)."""
    return case.variant(settings.variant) if settings.variant else case.baseline


def settings_from_case(case: Case, **overrides: Any) -> Settings:
    """Settings from the case's ``[study.optimize]`` table (see the module docstring);
    ``overrides`` (:class:`Settings` fields, already parsed; None: not given) replace
    its entries."""
    return settings_from_table(case, case.studies.get("optimize", {}), **overrides)


def settings_from_table(case: Case, table: Mapping[str, Any], **overrides: Any) -> Settings:
    """Settings from ``table`` (a ``[study.optimize]`` table as TOML values), entries
    replaced by ``overrides`` (:class:`Settings` fields, already parsed; None: not
    given; a ``design`` replaces the table's design as a whole).

    Raises
    ------
    CaseError
        An unknown key, a value of the wrong type, no design at all, or a search size
        out of range (the message names ``study.optimize.KEY``, or ``--KEY`` where the
        override gave it).
    """
    r = Reader(case.path)
    t = r.table(dict(table), "study.optimize", STUDY_KEYS)
    values: dict[str, Any] = {}
    if "design" in t:
        d = r.table(t["design"], "study.optimize.design", None)
        design = []
        for name, pair in d.items():
            key = f"study.optimize.design.{name}"
            if not isinstance(pair, list) or len(pair) != 2:
                raise r.error(key, f"got {pair!r}", "[LOW, HIGH] (numbers or strings with units)")
            design.append(parse_design(case, name, pair[0], pair[1], key))
        values["design"] = tuple(design)
    if "objective" in t:
        values["objective"] = parse_figure(
            case, r.text(t["objective"], "study.optimize.objective"), "study.optimize.objective"
        )
    if "constraints" in t:
        items = t["constraints"]
        if not isinstance(items, list):
            raise r.error("study.optimize.constraints", "not an array", "an array of strings")
        values["constraints"] = tuple(
            parse_constraint(
                case,
                r.text(c, f"study.optimize.constraints[{i}]"),
                f"study.optimize.constraints[{i}]",
            )
            for i, c in enumerate(items)
        )
    if "variant" in t:
        name = r.text(t["variant"], "study.optimize.variant")
        case.variant(name)
        values["variant"] = name
    for k in ("starts", "max_evals", "seed"):
        if k in t:
            values[k] = r.integer(t[k], f"study.optimize.{k}", 0 if k == "seed" else 1)
    if "method" in t:
        values["method"] = _method(r, t["method"], "study.optimize.method")
    values.update({k: v for k, v in overrides.items() if v is not None})
    if not values.get("design"):
        raise r.error(
            "--design",
            "no design parameter is given",
            "at least one --design NAME=LOW:HIGH or a [study.optimize] design table",
        )
    values.setdefault("objective", parse_figure(case, "energy_in"))
    settings = Settings(**values)
    for name, value, top in (
        ("starts", settings.starts, MAX_STARTS),
        ("max_evals", settings.max_evals, MAX_EVALS),
    ):
        given = overrides.get(name) is not None
        key = f"--{name.replace('_', '-')}" if given else f"study.optimize.{name}"
        if not 1 <= value <= top:
            raise r.error(key, f"got {value:,}", f"an integer from 1 to {top:,}")
    if settings.starts > settings.max_evals:
        # Each start needs at least one simulation of the budget max_evals.
        raise r.error(
            "--starts" if overrides.get("starts") is not None else "study.optimize.starts",
            f"{settings.starts:,} starts for {settings.max_evals:,} simulations in all",
            "no more starts than --max-evals (each start simulates at least once)",
        )
    return settings


def settings_from_options(
    case: Case,
    table: Mapping[str, Any],
    *,
    design: Sequence[str] = (),
    objective: str | None = None,
    constraints: Sequence[str] = (),
    variant: str | None = None,
    starts: int | None = None,
    max_evals: int | None = None,
    seed: int | None = None,
    method: str | None = None,
    time_limit_s: float | None = None,
    jit: bool | None = None,
) -> Settings:
    """Settings from ``table`` (see :func:`settings_from_table`) with entries replaced
    by options as the command line writes them: ``design`` as ``NAME=LOW:HIGH`` texts,
    ``objective`` and ``constraints`` as texts (:func:`parse_figure`,
    :func:`parse_constraint`), ``time_limit_s`` [s] (None: none; the command line's
    ``--time-limit 0`` is None), ``jit`` (None: automatic).
    None (or an empty sequence) leaves the table's entry, or the default.

    Raises
    ------
    CaseError
        An option that cannot be read (the message names ``--KEY``), or see
        :func:`settings_from_table`.
    """
    r = Reader(case.path)
    for key, value, low in (
        ("--starts", starts, 1),
        ("--max-evals", max_evals, 1),
        ("--seed", seed, 0),
    ):
        if value is not None:
            r.integer(value, key, low)
    if time_limit_s is not None and not time_limit_s > 0:  # (not >: NaN too)
        raise r.error("--time-limit", f"got {time_limit_s}", "seconds > 0 (0: no limit)")
    parsed = tuple(parse_design_option(case, text) for text in design)
    names = [d.name for d in parsed]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise r.error("--design", f"{', '.join(twice)} given twice", "each parameter once")
    return settings_from_table(
        case,
        table,
        design=parsed or None,
        objective=parse_figure(case, objective) if objective else None,
        constraints=tuple(parse_constraint(case, text) for text in constraints) or None,
        variant=case.variant(variant).name if variant else None,
        starts=starts,
        max_evals=max_evals,
        seed=seed,
        method=None if method is None else _method(r, method, "--method"),
        time_limit_s=time_limit_s,
        jit=jit,
    )


def _method(r: Reader, value: object, key: str) -> str:
    text = str(value).strip().lower()
    if text not in METHODS:
        raise r.error(key, f"got {value!r}", f"one of {', '.join(METHODS)}")
    return text
