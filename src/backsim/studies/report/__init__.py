"""One self-contained HTML page per output folder (``backsim report DIR``).

The page works offline (plotly's JavaScript is inlined, no request leaves it) and shows
what the folder holds, whichever command wrote it:

- ``summary.json`` (``backsim run``/``compare``): the runs side by side, energies per
  phase (bars) and the energy balance of each run (mechanical out and losses by kind);
- ``optimum.json`` (``backsim optimize``): the design against every variant, the method,
  the evaluations and the active constraints; the optimum's energies join the bars;
- ``NAME/timeseries.parquet``: the time series of every run, one plot with a selector
  for any variable (all runs overlaid, the case's limits dashed; ``report.html#var=p_A``
  opens the page on ``p_A``);
- ``sweep.parquet`` + ``sweep.json`` (``backsim sweep``): the energy drawn against each
  swept parameter and the designs in parallel coordinates, feasible ones coloured by
  their energy;
- ``pareto.json``: the Pareto front;
- ``summary.json``'s ``tracking`` (``backsim track``): the tracking error of each
  closed-loop run per phase, each against the backward run, and the robustness study;
- the violations of every run as a table.

Values are shown in SI units, or in the case's display units (bar, %, kN) recorded in
the folder's JSON. The page is built from the folder's data alone: the case file it names
is never read (nor its model imported), so a folder received from someone else cannot
run code. Only SVG plots are used (no WebGL), so the page renders in any browser,
headless ones included.

The report is not a study type (:class:`backsim.studies.study.StudyType`): it simulates
nothing and reads no case; it reads an output folder that a study wrote and writes one
file into it. A folder or file it cannot use ends in a :class:`FolderError` (a
:class:`backsim.errors.BacksimError`) that names the file.

The modules, in the order the page is made:

- :mod:`~backsim.studies.report.reading`: the folder as data (:func:`read_folder`);
- :mod:`~backsim.studies.report.presentation`: display units, colours, what is shown;
- :mod:`~backsim.studies.report.series`: the time series for the page's script;
- :mod:`~backsim.studies.report.figures`: the plotly figures;
- :mod:`~backsim.studies.report.tables`: the HTML tables and number formats;
- :mod:`~backsim.studies.report.tracking`: the tables of a ``track`` folder;
- :mod:`~backsim.studies.report.assets`: the page's stylesheet and script;
- :mod:`~backsim.studies.report.page`: the page (:func:`build_report`,
  :func:`write_report`).
"""

from __future__ import annotations

from backsim.studies.report.page import build_report, write_report
from backsim.studies.report.reading import (
    MAX_JSON_BYTES,
    FolderContents,
    FolderError,
    SeriesData,
    ShownLimit,
    read_folder,
)
from backsim.studies.report.series import MAX_POINTS

__all__ = [
    "MAX_JSON_BYTES",
    "MAX_POINTS",
    "FolderContents",
    "FolderError",
    "SeriesData",
    "ShownLimit",
    "build_report",
    "read_folder",
    "write_report",
]
