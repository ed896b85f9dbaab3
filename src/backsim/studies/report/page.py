"""The page itself: its sections in order, the header, the inlined plotly.js, the
figures and series as JSON for the page's script; :func:`build_report` and
:func:`write_report`.
"""

from __future__ import annotations

import datetime
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from backsim import __version__
from backsim.io import atomic_write
from backsim.studies.report.assets import SCRIPT, STYLE
from backsim.studies.report.figures import (
    balance_figure,
    energy_figure,
    figure_json,
    pareto_figure,
    sweep_figures,
)
from backsim.studies.report.presentation import pareto_axes, unit_suffix
from backsim.studies.report.reading import FolderContents, read_folder, shape_of
from backsim.studies.report.series import empty_series, series_payload
from backsim.studies.report.tables import (
    escape,
    html_table,
    optimum_tables,
    runs_table,
    significant,
    sweep_table,
    violations_table,
)
from backsim.studies.report.tracking import tracking_tables

__all__ = ["build_report", "write_report"]


def _safe_json(data: Any) -> str:
    """JSON for a ``<script type="application/json">`` element: no ``</`` inside."""
    text = json.dumps(data, allow_nan=False, separators=(",", ":"))
    return text.replace("</", "<\\/").replace("<!--", "<\\!--")


@dataclass
class _Page:
    """Sections, figures and time series of the page being built (a working object)."""

    sections: list[tuple[str, str, str]] = field(default_factory=list)  # id, title, html
    figures: list[tuple[str, Any]] = field(default_factory=list)  # element id, figure
    series: dict[str, Any] = field(default_factory=empty_series)  # for the page's script

    def section(self, sid: str, title: str, body: str) -> None:
        self.sections.append(
            (sid, title, f'<section id="{sid}"><h2>{escape(title)}</h2>{body}</section>')
        )

    def plot(self, pid: str, fig: Any) -> str:
        """Place figure ``fig`` (drawn by the script into element ``pid``)."""
        self.figures.append((pid, fig))
        return f'<div id="{pid}" class="plot"></div>'


# -- sections, in the order of the page ----------------------------------------------


def _optimum_section(page: _Page, c: FolderContents) -> None:
    if c.optimum is not None:
        page.section("optimum", "Optimum", optimum_tables(c))


def _runs_section(page: _Page, c: FolderContents) -> None:
    if c.runs:
        page.section("runs", "Runs", runs_table(c))


def _series_section(page: _Page, c: FolderContents) -> None:
    if not c.series:
        return
    payload = page.series = series_payload(c)

    def option(n: str) -> str:
        selected = " selected" if n == payload["initial"] else ""
        shown = unit_suffix(payload["units"].get(n, ""))
        return f'<option value="{escape(n)}"{selected}>{escape(n + shown)}</option>'

    options = "".join(option(n) for n in payload["names"])
    runs_text = ", ".join(s.run for s in c.series)
    page.section(
        "series",
        "Time series",
        '<label for="series-select">variable</label>'
        f'<select id="series-select">{options}</select>'
        f'<span class="note"> runs: {escape(runs_text)}; dashed: the limits of the case</span>'
        '<div id="series-plot" class="plot"></div>',
    )


def _energy_section(page: _Page, c: FolderContents) -> None:
    energy = energy_figure(c)
    if energy is None:
        return
    body = page.plot("energy-plot", energy)
    balance = balance_figure(c)
    if balance is not None:
        body += page.plot("balance-plot", balance)
    page.section("energies", "Energies", body)


def _sweep_section(page: _Page, c: FolderContents) -> None:
    if c.sweep is None:
        return
    m = c.sweep_manifest or {}
    facts = f"<p>{len(c.sweep)} variants; method {escape(m.get('method', '?'))}"
    if m.get("method") not in (None, "grid"):
        facts += f", seed {escape(m.get('seed'))}"
    if m.get("base_variant"):
        facts += f"; base variant {escape(m.get('base_variant'))}"
    body = facts + "</p>"
    for k, fig in enumerate(sweep_figures(c)):
        body += page.plot(f"sweep-plot-{k}", fig)
    page.section("sweep", "Sweep", body + sweep_table(c))


def _pareto_section(page: _Page, c: FolderContents) -> None:
    fig = pareto_figure(c)
    if fig is None:
        return
    axes = pareto_axes(c)
    front = (c.pareto or {}).get("front", [])
    rows = [[significant(q["x"] * axes[0][2]), significant(q["y"] * axes[1][2])] for q in front]
    header = [escape(n + unit_suffix(u)) for n, u, _ in axes]
    body = page.plot("pareto-plot", fig)
    page.section(
        "pareto",
        "Pareto front",
        body + "<h3>Designs on the front</h3>" + html_table(header, rows, "numbers"),
    )


def _tracking_section(page: _Page, c: FolderContents) -> None:
    if c.tracking:
        page.section("tracking", "Tracking", tracking_tables(c))


def _violations_section(page: _Page, c: FolderContents) -> None:
    if c.runs:
        page.section("violations", "Violations", violations_table(c))


#: The sections in the order of the page, each with the part of the folder whose
#: file an error about its data names (see :meth:`FolderContents.source`).
SECTIONS: tuple[tuple[str, Callable[[_Page, FolderContents], None]], ...] = (
    ("optimum", _optimum_section),
    ("runs", _runs_section),
    ("runs", _tracking_section),
    ("runs", _series_section),
    ("runs", _energy_section),
    ("sweep", _sweep_section),
    ("pareto", _pareto_section),
    ("runs", _violations_section),
)


# -- the page --------------------------------------------------------------------------


def build_report(contents: FolderContents) -> str:
    """The HTML page (a string) for ``contents``: self-contained, plotly's JavaScript
    inlined.

    Raises
    ------
    FolderError
        Where the data of a file has a shape backsim does not write (the error names
        the file).
    """
    from plotly.offline import get_plotlyjs

    c = contents
    page = _Page()
    for part, add in SECTIONS:
        with shape_of(c.source(part)):
            add(page, c)
    fig_data = [{"id": pid, "figure": json.loads(figure_json(fig))} for pid, fig in page.figures]
    nav = "".join(f'<a href="#{sid}">{escape(title)}</a>' for sid, title, _ in page.sections)
    now = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    notes = "".join(f'<p class="note">{escape(n)}</p>' for n in c.notes)
    units = "the case's display units where it names one" if c.display_units else "SI units"
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{escape(c.title)} - backsim report</title><style>{STYLE}</style>"
        f'<script type="text/javascript">{get_plotlyjs()}</script></head><body>'
        f"<header><h1>{escape(c.title)}</h1>"
        f"<p>case {escape(c.case or '-')} &middot; folder {escape(c.folder)} &middot; "
        f"{escape(', '.join(c.kinds))}</p>"
        f"<p>backsim {escape(__version__)} &middot; report written {escape(now)} &middot; "
        f"values in {units}</p></header>"
        f'<nav>{nav}</nav><main>{notes}<div id="js-errors"></div>'
        + "".join(body for _, _, body in page.sections)
        + "</main>"
        f'<script type="application/json" id="figures-data">{_safe_json(fig_data)}</script>'
        f'<script type="application/json" id="series-data">{_safe_json(page.series)}</script>'
        f"<script>{SCRIPT}</script></body></html>\n"
    )


def write_report(folder: str | Path) -> Path:
    """Build the page for the output folder ``folder`` and write ``folder/report.html``
    atomically; returns its path.

    Raises
    ------
    FolderError
        If the folder or a file in it is not what backsim writes.
    OSError
        If the page cannot be written (a folder in the way, no permission).
    """
    folder = Path(folder)
    text = build_report(read_folder(folder))

    def write(tmp: Path) -> None:
        tmp.write_text(text, encoding="utf-8")

    return atomic_write(folder / "report.html", write)
