"""The page's section of a ``backsim track`` folder: the tracking and the robustness study.

``summary.json`` of a ``track`` study has a ``tracking`` entry (see
:mod:`backsim.studies.track.study`); :func:`tracking_tables` makes three tables of it:
the tracking error and saturation time of each closed-loop run per phase, each run
against the backward run (energy drawn, what the controller adds, the limits it breaks
that perfect control keeps, the loop's poles), and the robustness study, a row per
change of the plant. Errors are shown in the folder's display unit of the tracked
output (mm for the servo's position), as the command line shows them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from backsim.studies.report.presentation import shown_unit
from backsim.studies.report.reading import FolderContents
from backsim.studies.report.tables import escape, fixed, html_table, significant

__all__ = ["tracking_tables"]


def _error_unit(c: FolderContents, t: Mapping[str, Any]) -> tuple[str, float]:
    return shown_unit(c, str(t.get("output", "")), str(t.get("output_unit", "")))


def _runs_table(c: FolderContents, t: Mapping[str, Any]) -> str:
    unit, factor = _error_unit(c, t)
    header = ["run", "window", f"max |error| [{escape(unit)}]", f"RMS error [{escape(unit)}]"]
    header += ["saturated [s]"]
    rows = []
    for name, run in t.get("runs", {}).items():
        for window, w in run.get("tracking", {}).items():
            label = c.phases.get(window, {}).get("label", window)
            rows.append(
                [
                    escape(name),
                    escape(label),
                    significant(_times(w.get("max_error"), factor)),
                    significant(_times(w.get("rms_error"), factor)),
                    fixed(w.get("saturated_s"), 4),
                ]
            )
    return html_table(header, rows, "numbers")


def _against_table(t: Mapping[str, Any]) -> str:
    header = ["run", "energy in [J]", "backward [J]", "added [J]", "added [%]"]
    header += ["limits broken beyond the backward run", "loop poles, max real part [1/s]"]
    header += ["loop"]
    rows = []
    for name, run in t.get("runs", {}).items():
        a, s = run.get("against_backward", {}), run.get("stability", {})
        broken = ", ".join(
            f"{v.get('variable')} ({v.get('bound')})" for v in a.get("added_violations", [])
        )
        rows.append(
            [
                escape(name),
                fixed(a.get("energy_in_J")),
                fixed(a.get("energy_in_backward_J")),
                fixed(a.get("added_energy_J")),
                fixed(a.get("added_energy_pct"), 3),
                escape(broken or "none"),
                significant(s.get("largest_real_part_per_s")),
                escape(s.get("verdict", "")),
            ]
        )
    return html_table(header, rows, "numbers")


def _robustness_table(c: FolderContents, t: Mapping[str, Any]) -> str:
    rows_data = t.get("robustness", [])
    if not rows_data:
        return ""
    unit, factor = _error_unit(c, t)
    header = ["change", "value", f"max |error| [{escape(unit)}]", f"RMS error [{escape(unit)}]"]
    header += ["energy in [J]", "vs nominal [%]", "saturated [s]", "violations", "loop"]
    rows = []
    for r in rows_data:
        value = f"{significant(r.get('value'))} {escape(r.get('unit', ''))}".strip()
        if r.get("failure"):
            rows.append([escape(r.get("change")), value, escape(f"failed: {r['failure']}")])
            continue
        rows.append(
            [
                escape(r.get("change")),
                value,
                significant(_times(r.get("max_error"), factor)),
                significant(_times(r.get("rms_error"), factor)),
                fixed(r.get("energy_in_J")),
                fixed(r.get("energy_change_pct"), 3),
                fixed(r.get("saturated_s"), 4),
                escape(r.get("violations")),
                escape(r.get("stability")),
            ]
        )
    return "<h3>Robustness: the same controller on changed plants</h3>" + html_table(
        header, rows, "numbers"
    )


def _times(value: Any, factor: float) -> Any:
    return (
        value * factor if isinstance(value, (int, float)) and not isinstance(value, bool) else None
    )


def tracking_tables(c: FolderContents) -> str:
    """The section's HTML: what was tracked and how, then the three tables ("" for a
    folder without a ``tracking`` entry)."""
    t = c.tracking
    if not t:
        return ""
    controller = t.get("controller", {})
    kind = controller.get("kind", "?")
    how = (
        f"{controller.get('method')} design at t = {controller.get('time_s')} s"
        if kind == "design"
        else "PID"
    )
    facts = (
        f"<p>variant {escape(t.get('variant'))}: {escape(t.get('output'))} follows its "
        f"reference, {escape(t.get('input'))} driven by the controller ({escape(how)}); "
        f"feedforward {escape('on' if t.get('feedforward') else 'off')}; "
        f"{escape(t.get('start', ''))}.</p>"
    )
    return (
        facts
        + _runs_table(c, t)
        + "<h3>Against the backward run (perfect control)</h3>"
        + _against_table(t)
        + _robustness_table(c, t)
    )
