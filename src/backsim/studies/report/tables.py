"""The page's HTML tables and how numbers are written in them.

Every value from the folder is escaped (:func:`escape`) before it enters the page: a
hand-edited JSON file cannot inject markup. Numbers are written by
:mod:`backsim.formatting`, as on the command line: energies with one decimal
(:func:`fixed`), parameters and limits with five significant digits
(:func:`significant`); a missing or non-finite value is ``-``.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from typing import Any

from backsim import formatting
from backsim.studies.report.presentation import (
    shown_unit,
    sweep_columns,
    unit_factor,
    unit_suffix,
)
from backsim.studies.report.reading import FolderContents

__all__ = [
    "escape",
    "fixed",
    "html_table",
    "optimum_tables",
    "runs_table",
    "significant",
    "sweep_table",
    "violations_table",
]


def escape(value: Any) -> str:
    """``value`` as text safe inside HTML."""
    return html.escape(str(value))


def _is_number(value: Any) -> bool:
    """Whether a value read from the folder is a number (a bool is not)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def fixed(value: Any, digits: int = 1) -> str:
    """A number with ``digits`` decimals (:func:`backsim.formatting.fixed`): ``-`` for
    None or a non-finite number, other values escaped as they are."""
    if value is not None and not _is_number(value):
        return escape(value)
    return formatting.fixed(value, digits)


def significant(value: Any) -> str:
    """A number with five significant digits (:func:`backsim.formatting.significant`);
    ``-`` for anything that is not a finite number."""
    return formatting.significant(value if _is_number(value) else None)


def _scaled(value: Any, factor: float) -> Any:
    """A number times ``factor``; anything else as it is."""
    return value * factor if isinstance(value, (int, float)) else value


def html_table(header: Sequence[str], rows: Sequence[Sequence[str]], cls: str = "") -> str:
    """A table of HTML cells (already escaped) with CSS class ``cls``."""
    head = "".join(f"<th>{h}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{v}</td>" for v in r) + "</tr>" for r in rows)
    return f'<table class="{cls}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def runs_table(c: FolderContents) -> str:
    """The runs side by side: energy in, mechanical out [J], efficiency [%] and the
    number of violations."""
    if not c.runs:
        return ""
    header = ["run", "label", "energy in [J]", "mechanical out [J]", "efficiency [%]"]
    header += ["violations"]
    rows = []
    for name, d in c.runs.items():
        eff = d.get("efficiency")
        nviol = len(d.get("violations", []))
        rows.append(
            [
                f"<b>{escape(name)}</b>" + (" (baseline)" if name == c.baseline else ""),
                escape(d.get("label", "")),
                fixed(d.get("energy_in_J")),
                fixed(d.get("energy_mech_J")),
                fixed(None if eff is None else 100 * eff),
                f'<span class="{"bad" if nviol else "good"}">{nviol}</span>',
            ]
        )
    return html_table(header, rows, "numbers")


def violations_table(c: FolderContents) -> str:
    """Every violation of every run: bound, limit and extreme in display units, when
    [s] and in which phases."""
    rows = []
    for name, d in c.runs.items():
        for v in d.get("violations", []):
            unit, factor = shown_unit(c, v.get("variable", ""), v.get("unit", ""))
            limit = formatting.with_unit(significant(_scaled(v.get("limit"), factor)), escape(unit))
            if v.get("limit_parameter"):
                limit += f" ({escape(v['limit_parameter'])})"
            rows.append(
                [
                    escape(name),
                    escape(v.get("variable", "")),
                    escape(v.get("bound", "")),
                    limit,
                    fixed(v.get("t_start_s"), 4),
                    fixed(v.get("t_end_s"), 4),
                    formatting.with_unit(
                        significant(_scaled(v.get("extreme"), factor)), escape(unit)
                    ),
                    fixed(v.get("t_extreme_s"), 4),
                    escape(", ".join(v.get("phases", [])) or "-"),
                    escape(v.get("label", "")),
                ]
            )
    if not rows:
        return '<p class="good">No violation: every limit holds in every run.</p>'
    header = ["run", "variable", "bound", "limit", "from [s]", "to [s]", "extreme", "at [s]"]
    header += ["phases", "limit label"]
    return html_table(header, rows, "numbers")


# -- the optimum -----------------------------------------------------------------------


def _design_table(o: Mapping[str, Any]) -> str:
    """The design found against every variant: each design parameter (display units)
    with its bounds, then energy in, violations and the change against each variant."""
    comp = o.get("comparison", {})
    names = list(comp)
    rows = []
    display = o.get("design_display", {})
    for name, value in o.get("design", {}).items():
        unit = o.get("design_units", {}).get(name, "")
        shown = display.get(name, {}).get("unit", unit)
        factor = unit_factor(unit, shown)
        lo, hi = o.get("bounds", {}).get(name, [None, None])
        rows.append(
            [
                f"<b>{escape(name)}</b>{escape(unit_suffix(shown))}",
                significant(None if lo is None else lo * factor),
                f"<b>{significant(value * factor)}</b>",
                significant(None if hi is None else hi * factor),
                *(
                    significant(comp[n].get("design", {}).get(name, math.nan) * factor)
                    for n in names
                ),
            ]
        )

    def change(n: str) -> str:
        pct = comp[n].get("optimum_change_pct")
        return "-" if pct is None else f"{pct:+.1f}"

    for label, optimum, per_variant in (
        (
            "energy in [J]",
            f"<b>{fixed(o.get('energy_in_J'))}</b>",
            [fixed(comp[n].get("energy_in_J")) for n in names],
        ),
        (
            "violations",
            str(len(o.get("violations", []))),
            [escape(comp[n].get("violations", "-")) for n in names],
        ),
        ("optimum vs variant [%]", "", [change(n) for n in names]),
    ):
        rows.append([label, "", optimum, "", *per_variant])
    return html_table(["", "lower", "optimum", "upper", *map(escape, names)], rows, "numbers")


def _facts(o: Mapping[str, Any]) -> str:
    """The search in facts: objective, status, method, starts, evaluations, the active
    constraints and the base variant."""
    m = o.get("method", {})
    status = (
        '<span class="good">feasible: every limit holds</span>'
        if o.get("feasible")
        else '<span class="bad">not feasible: no design without violations was found</span>'
    )
    objective = o.get("objective", {})
    coords = ", ".join(f"{k}: {v}" for k, v in m.get("coordinates", {}).items())
    facts = [
        (
            "objective",
            f"minimize {escape(objective.get('figure', ''))} [{escape(objective.get('unit', ''))}]",
        ),
        ("status", status),
        ("method", f"{escape(m.get('name', ''))}: {escape(m.get('description', ''))}"),
        (
            "starts",
            f"{escape(m.get('starts', ''))} Latin-hypercube starts "
            f"(seed {escape(m.get('seed', ''))}), normalized coordinates ({escape(coords)})",
        ),
        (
            "evaluations",
            f"{escape(o.get('evaluations', ''))} simulations "
            f"({escape(o.get('failed_evaluations', 0))} failed), best at evaluation "
            f"{escape(o.get('best_evaluation', ''))}; {fixed(o.get('seconds'))} s in all",
        ),
        ("active constraints", escape(", ".join(o.get("active_constraints", [])) or "none")),
        ("base variant", escape(o.get("base_variant", ""))),
    ]
    rows = "".join(f"<tr><th>{k}</th><td>{v}</td></tr>" for k, v in facts)
    return f'<table class="facts">{rows}</table>'


def optimum_tables(c: FolderContents) -> str:
    """The optimum's section body: the facts of the search, the design against the
    variants and the constraints at the optimum (normalized); empty without one."""
    o = c.optimum
    if o is None:
        return ""
    cons_rows = [
        [
            escape(name),
            significant(v.get("value")),
            '<span class="bad">active</span>' if v.get("active") else "",
        ]
        for name, v in o.get("constraints", {}).items()
    ]
    return (
        f"{_facts(o)}"
        f"<h3>Design against the variants</h3>{_design_table(o)}"
        "<h3>Constraints at the optimum</h3>"
        '<p class="note">Normalized: the worst excess over the cycle divided by the '
        "variable's scale; &le; 0 holds.</p>"
        f"{html_table(['constraint', 'value', ''], cons_rows, 'numbers')}"
    )


# -- the sweep -------------------------------------------------------------------------


def sweep_table(c: FolderContents) -> str:
    """The ten feasible variants of the sweep that draw the least energy; empty for a
    sweep without energy or feasibility column."""
    t = c.sweep
    params, energy = sweep_columns(c)
    if t is None or energy is None or "feasible" not in t.columns:
        return ""
    best = t[t["feasible"].astype(bool)].sort_values(energy).head(10)
    if best.empty:
        return '<p class="bad">No feasible variant in the sweep.</p>'
    header = ["variant", *map(escape, params), "energy in [J]"]
    rows = [
        [escape(r.get("variant_id", i)), *(significant(r[p]) for p in params), fixed(r[energy])]
        for i, r in best.iterrows()
    ]
    return "<h3>Best feasible variants</h3>" + html_table(header, rows, "numbers")
