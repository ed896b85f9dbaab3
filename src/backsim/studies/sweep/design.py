"""The design of a sweep: which parameters vary over which ranges, and the variants it gives.

A :class:`Design` holds the :class:`Range` of each varied parameter [the model's unit],
the method (``grid``: full factorial; ``lhs``, ``sobol``: space-filling samples with a
fixed seed, :mod:`backsim.studies.sampling`) and the base variant whose other parameters
every variant keeps. :meth:`Design.variants` lists the parameter sets, each a
:class:`SweepVariant` with a stable id (:func:`variant_id`): the same design gives the
same variants, which is what lets an interrupted sweep resume.

A design comes from the case's ``[study.sweep]`` table (:func:`design_from_case`), from
options that replace its entries (:func:`read_design`, ``NAME=LOW:HIGH[:N]`` ranges
through :func:`parse_range`), and is checked against the case before anything runs
(:func:`check_design`). Errors are :class:`~backsim.studies.case.CaseError` naming the
file and the key (``study.sweep.KEY``) or option (``--param``).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from backsim.errors import did_you_mean
from backsim.model.variables import Domain
from backsim.studies.case import Case, CaseError, Reader, parameter_value, text_number
from backsim.studies.sampling import SAMPLE_METHODS, full_factorial, unit_samples

__all__ = [
    "KEY_COLUMNS",
    "MAX_VARIANTS",
    "METHODS",
    "STATUS_COLUMNS",
    "Design",
    "Range",
    "SweepVariant",
    "check_design",
    "design_from_case",
    "parse_range",
    "read_design",
    "variant_id",
]

#: ``grid``: full factorial; ``lhs``: Latin hypercube; ``sobol``: scrambled Sobol points.
METHODS = ("grid", *SAMPLE_METHODS)
#: Largest design accepted (a typo in a grid's levels should not start a week of runs).
MAX_VARIANTS = 1_000_000
#: Columns every row of the table has, in this order, before the varied parameters.
KEY_COLUMNS = ("variant_id", "index")
#: Columns of every row after the varied parameters. ``refused``: not run, a parameter
#: is outside its domain (not a failure; ``ok`` is False).
STATUS_COLUMNS = ("ok", "refused", "feasible", "violations", "error")
#: The entries of a ``[study.sweep]`` table.
TABLE_KEYS = ("parameters", "method", "samples", "seed", "variant")
#: How a range is written on the command line.
RANGE_SHAPE = "NAME=LOW:HIGH:N (N levels of a grid) or NAME=LOW:HIGH (lhs, sobol)"


@dataclass(frozen=True)
class Range:
    """Parameter ``name`` varied over ``[low, high]`` [``unit``, the model's unit];
    ``levels``: the number of values in a grid (None: only for lhs and sobol)."""

    name: str
    low: float
    high: float
    levels: int | None = None
    unit: str = "1"

    def grid(self) -> np.ndarray:
        """The ``levels`` values of a grid, equally spaced from low to high [unit].
        A range without levels is a mistake of the caller: :func:`check_design`
        refuses such a grid first."""
        if self.levels is None:
            raise AssertionError(f"{self.name}: a grid needs the number of levels")
        if self.levels == 1:
            return np.array([self.low])
        return np.linspace(self.low, self.high, self.levels)

    def scale(self, u: np.ndarray) -> np.ndarray:
        """Points ``u`` of the unit interval mapped onto ``[low, high]`` [unit]."""
        return self.low + np.asarray(u, dtype=float) * (self.high - self.low)

    def to_dict(self) -> dict[str, object]:
        """The range as the manifest records it."""
        return {
            "name": self.name,
            "low": self.low,
            "high": self.high,
            "levels": self.levels,
            "unit": self.unit,
        }


@dataclass(frozen=True)
class SweepVariant:
    """One parameter set of a sweep: position ``index`` in the design, stable ``id``
    (index and a hash of the values) and the varied ``values`` [model units] (a plain
    dict, to be pickled to workers: do not change it)."""

    index: int
    id: str
    values: Mapping[str, float]


@dataclass(frozen=True)
class Design:
    """What a sweep varies and how: ``ranges``, ``method`` (grid, lhs, sobol),
    ``samples`` (lhs, sobol), ``seed`` (lhs, sobol) and the ``base`` variant whose
    parameters the others keep (empty: the case's baseline)."""

    ranges: tuple[Range, ...]
    method: str = "grid"
    samples: int | None = None
    seed: int = 0
    base: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        """The varied parameters, in the order of the ranges."""
        return tuple(r.name for r in self.ranges)

    @property
    def size(self) -> int:
        """The number of variants."""
        if self.method == "grid":
            return math.prod(r.levels or 0 for r in self.ranges)
        return int(self.samples or 0)

    def points(self) -> np.ndarray:
        """The parameter values [model units], one row per variant, one column per
        range; a grid's first parameter varies slowest."""
        if self.method == "grid":
            return full_factorial([r.grid() for r in self.ranges])
        u = unit_samples(int(self.samples or 0), len(self.ranges), self.seed, self.method)
        return np.column_stack([r.scale(u[:, j]) for j, r in enumerate(self.ranges)])

    def variants(self) -> tuple[SweepVariant, ...]:
        """Every parameter set of the design, in order, with its id."""
        names = self.names
        out = []
        for i, row in enumerate(self.points()):
            values = {n: float(v) for n, v in zip(names, row, strict=True)}
            out.append(SweepVariant(i, variant_id(i, values), values))
        return tuple(out)

    def to_dict(self) -> dict[str, object]:
        """The design as the manifest records it."""
        return {
            "method": self.method,
            "samples": self.samples,
            "seed": self.seed,
            "base_variant": self.base,
            "parameters": [r.to_dict() for r in self.ranges],
        }


def variant_id(index: int, values: Mapping[str, float]) -> str:
    """``"IIIIII-HHHHHHHHHH"``: the index and a hash of the exact values."""
    text = ";".join(f"{n}={float(v).hex()}" for n, v in sorted(values.items()))
    return f"{index:06d}-{hashlib.sha256(text.encode()).hexdigest()[:10]}"


# -- reading a design ----------------------------------------------------------------------


def parse_range(text: str, case: Case, key: str = "--param") -> Range:
    """``NAME=LOW:HIGH[:N]`` as a :class:`Range`; LOW and HIGH are numbers in the
    model's unit or quantities with their own unit (``A_p=3cm^2:10cm^2:5``). Raises a
    CaseError naming ``key`` and the text."""
    name, eq, spec = text.partition("=")
    name = name.strip()
    parts = [p.strip() for p in spec.split(":")]
    if not eq or not name or len(parts) not in (2, 3) or not all(parts):
        raise CaseError(case.path, key, f"{text!r} is not a parameter range", RANGE_SHAPE)
    levels: object = None
    if len(parts) == 3:
        try:
            levels = int(parts[2])
        except ValueError:
            raise CaseError(
                case.path, key, f"{text!r}: the levels {parts[2]!r} are not an integer", RANGE_SHAPE
            ) from None
    low, high = text_number(parts[0]), text_number(parts[1])
    return _range(case, name, low, high, levels, key, text)


def _range(
    case: Case, name: str, low: object, high: object, levels: object, key: str, text: str
) -> Range:
    """The range of parameter ``name`` from ``low`` to ``high`` (quantities as a case
    file writes them) in ``levels`` steps; ``text``: the option as given ("" for a
    table's entry), quoted in messages."""
    reader = Reader(case.path)
    where = f"{text!r}: " if text else ""
    params = case.model.parameters
    if name not in params:
        hint = did_you_mean(name, params)
        raise CaseError(
            case.path,
            key,
            f"{where}the model {case.model.name!r} has no parameter {name!r}{hint}",
            f"one of {', '.join(params)}",
        )
    par = params[name]
    lo = parameter_value(reader, low, key, par, what=f"{where}the low end of {name}")
    hi = parameter_value(reader, high, key, par, what=f"{where}the high end of {name}")
    if lo > hi:
        raise CaseError(case.path, key, f"{where}low {lo:g} > high {hi:g}", "LOW <= HIGH")
    n: int | None = None
    if levels is not None:
        if isinstance(levels, bool) or not isinstance(levels, int) or levels < 1:
            raise CaseError(
                case.path, key, f"{where}got {levels!r} levels", "an integer number >= 1"
            )
        n = levels
        if n == 1 and lo != hi:
            raise CaseError(case.path, key, f"{where}one level between {lo:g} and {hi:g}", "N >= 2")
    return Range(name, lo, hi, n, par.unit)


def design_from_case(case: Case) -> Design | None:
    """The design of the case's ``[study.sweep]`` table, or None if it has none."""
    table = case.studies.get("sweep")
    return None if table is None else _table_design(case, table)


def _table_design(case: Case, table: Mapping[str, Any]) -> Design:
    """The design a ``[study.sweep]`` table describes (not yet checked against the case:
    :func:`check_design`)."""
    key = "study.sweep"
    r = Reader(case.path)
    t = r.table(dict(table), key, TABLE_KEYS)
    params = r.table(t.get("parameters", {}), f"{key}.parameters", None, what="NAME = [low, high]")
    ranges = []
    for name, body in params.items():
        pkey = f"{key}.parameters.{name}"
        shape = "[low, high], [low, high, levels] or {low = ..., high = ..., levels = ...}"
        if isinstance(body, list) and len(body) in (2, 3):
            low, high, levels = body[0], body[1], body[2] if len(body) == 3 else None
        elif isinstance(body, dict) and {"low", "high"} <= set(body) <= {"low", "high", "levels"}:
            low, high, levels = body["low"], body["high"], body.get("levels")
        else:
            raise CaseError(case.path, pkey, f"got {body!r}", shape)
        ranges.append(_range(case, name, low, high, levels, pkey, ""))
    method = t.get("method", "grid" if "samples" not in t else "lhs")
    if method not in METHODS:
        raise CaseError(case.path, f"{key}.method", f"got {method!r}", f"one of {METHODS}")
    samples = t.get("samples")
    if samples is not None:
        samples = r.integer(samples, f"{key}.samples", 0)
    seed = r.integer(t.get("seed", 0), f"{key}.seed", 0)
    base = t.get("variant", "")
    if not isinstance(base, str):
        raise CaseError(case.path, f"{key}.variant", f"got {base!r}", "a variant name")
    return Design(tuple(ranges), method, samples, seed, base)


def read_design(case: Case, table: Mapping[str, Any], overrides: Mapping[str, Any]) -> Design:
    """The design of a ``[study.sweep]`` ``table``, entries replaced by ``overrides``.

    Parameters
    ----------
    case
        The case file, read and checked.
    table
        The case's ``[study.sweep]`` table (empty: no table).
    overrides
        The options, by name, None for "not given": ``params`` (ranges as
        ``NAME=LOW:HIGH[:N]`` texts; they replace the table's ranges as a whole),
        ``method``, ``samples`` (with it the method defaults to lhs), ``seed`` and
        ``variant`` (the base variant).

    Raises
    ------
    CaseError
        An entry or option cannot be read; the message names the key (``--samples``).
    """
    for option, minimum in (("samples", 1), ("seed", 0)):
        value = overrides.get(option)
        if value is not None and value < minimum:
            raise CaseError(case.path, f"--{option}", f"got {value}", "a positive integer")
    base = _table_design(case, table) if table else Design(())
    texts: Sequence[str] = overrides.get("params") or ()
    ranges = tuple(parse_range(t, case) for t in texts) or base.ranges
    method = overrides.get("method")
    samples = overrides.get("samples")
    seed = overrides.get("seed")
    if method is None:
        method = "lhs" if samples is not None and base.method == "grid" else base.method
    if samples is None:
        samples = None if method == "grid" else base.samples
    return Design(
        ranges,
        method,
        samples,
        base.seed if seed is None else seed,
        overrides.get("variant") or base.base,
    )


def check_design(case: Case, design: Design, key: str = "--param") -> Design:
    """``design`` with its base variant resolved (the baseline's name where it names
    none), or a CaseError saying what is wrong: no range, a parameter twice or with a
    range outside its domain, a grid without levels, a sample without its size, more
    than :data:`MAX_VARIANTS` variants, an unknown base variant."""
    if not design.ranges:
        raise CaseError(
            case.path, key, "no parameter is varied", "--param NAME=LOW:HIGH:N or [study.sweep]"
        )
    seen: set[str] = set()
    for r in design.ranges:
        if r.name in seen:
            raise CaseError(case.path, key, f"{r.name} is varied twice", "each parameter once")
        seen.add(r.name)
        if r.name in KEY_COLUMNS or r.name in STATUS_COLUMNS:
            raise CaseError(case.path, key, f"{r.name!r} would clash with a column", "")
        _check_domain(case, r, key)
    if design.method not in METHODS:
        raise CaseError(case.path, "--method", f"got {design.method!r}", f"one of {METHODS}")
    if design.method == "grid":
        if design.samples is not None:
            raise CaseError(
                case.path,
                "--samples",
                "a grid has the product of its levels as samples",
                "--samples only with --method lhs or sobol",
            )
        missing = [r.name for r in design.ranges if r.levels is None]
        if missing:
            raise CaseError(
                case.path,
                key,
                f"no number of levels for {', '.join(missing)} in a grid",
                "NAME=LOW:HIGH:N, or --samples N with --method lhs or sobol",
            )
    elif not design.samples:
        raise CaseError(
            case.path, "--samples", f"{design.method} needs a number of samples", "--samples N"
        )
    if design.size > MAX_VARIANTS:
        raise CaseError(
            case.path, key, f"the design has {design.size} variants", f"at most {MAX_VARIANTS}"
        )
    base = case.variant(design.base) if design.base else case.baseline
    ranges = design.ranges
    if design.method != "grid":  # levels mean nothing to a sample: not part of its identity
        ranges = tuple(replace(r, levels=None) for r in ranges)
    return replace(design, ranges=ranges, base=base.name)


def _check_domain(case: Case, r: Range, key: str) -> None:
    """Refuse a range none of whose values the parameter's domain admits (every variant
    would be refused)."""
    par = case.model.parameters[r.name]
    if par.domain is None:
        return
    try:
        par.domain.intersect(Domain(r.low, r.high))
    except ValueError:  # no value of the range is admissible: nothing would run
        where = f"the parameter {r.name} of {par.component or 'the model'}"
        raise CaseError(
            case.path,
            key,
            f"every value of {where} in [{r.low:g}, {r.high:g}] {par.unit} lies "
            f"outside its domain {par.domain.describe(par.unit)}: every variant "
            "would be refused",
            f"a range that meets {par.domain.describe(par.unit)}",
        ) from None
