"""The files of an optimization: ``optimum.json``, ``evaluations.csv``, the time
series of the optimum and of the variants, and optionally a Pareto front."""

from __future__ import annotations

from pathlib import Path

from backsim.io import OutputFolder
from backsim.studies.case import Case, Reader
from backsim.studies.optimize.optimum import Optimum
from backsim.studies.optimize.settings import Settings
from backsim.studies.outputs import write_csv, write_json, write_parquet, write_png

__all__ = ["OPTIMUM", "parse_pareto", "write_outputs"]

#: The file whose presence says that an optimize folder is complete (written last).
OPTIMUM = "optimum.json"


def parse_pareto(case: Case, settings: Settings, text: str) -> tuple[str, bool]:
    """``NAME`` or ``NAME:max`` (``NAME:min`` too): the design parameter a Pareto front
    sets the objective against, and whether it is maximized.

    Raises
    ------
    CaseError
        ``NAME`` is not a design parameter of ``settings`` (the message names
        ``--pareto``).
    """
    name, _, goal = text.partition(":")
    names = [d.name for d in settings.design]
    if name not in names or goal not in ("", "min", "max"):
        raise Reader(case.path).error(
            "--pareto",
            f"got {text!r}",
            f"NAME or NAME:max with NAME one of the design parameters ({', '.join(names)})",
        )
    return name, goal == "max"


def write_outputs(
    opt: Optimum,
    folder: OutputFolder,
    *,
    pareto: tuple[str, bool] | None = None,
    figures: bool = True,
) -> list[Path]:
    """Write the optimization's files into ``folder``; returns their paths in order.

    ``NAME/timeseries.parquet`` and ``.csv`` for the optimum and every variant that
    simulated, ``evaluations.csv`` (one row per simulation of the search) and, with
    ``pareto`` (a design parameter, maximize it?), ``pareto.json`` and (if
    ``figures``) ``pareto.png``; ``optimum.json`` last.
    """
    import pandas as pd

    written: list[Path] = []
    runs = [r for r in (opt.run, *opt.variants.values()) if r is not None]
    for run in runs:
        written.append(write_parquet(run, folder, f"{run.name}/timeseries.parquet"))
        written.append(write_csv(run.result, folder, f"{run.name}/timeseries.csv"))
    frame = pd.DataFrame([e.row() for e in opt.evaluations])
    written.append(
        folder.write(
            "evaluations.csv",
            lambda tmp: frame.to_csv(tmp, index=False, float_format="%.10g"),
        )
    )
    data = opt.to_dict()
    if pareto is not None:
        from backsim.studies.pareto import pareto_figure, pareto_front

        name, maximize = pareto
        d = next(v for v in opt.settings.design if v.name == name)
        obj = opt.settings.objective
        table = pd.DataFrame(
            {name: frame[name], obj.text: frame["objective"], "feasible": frame["feasible"]}
        )
        front = pareto_front(
            table,
            name,
            obj.text,
            maximize=(maximize, False),
            units={name: d.unit, obj.text: obj.unit},
            source="evaluations of backsim optimize (feasible ones)",
        )
        written.append(write_json(front.to_dict(), folder, "pareto.json"))
        if figures:
            fig = pareto_figure(
                front,
                x_scale=d.shown(1.0) if d.display_unit != d.unit else 1.0,
                x_unit=d.display_unit,
                title=f"{opt.case.title}: {obj.text} against {name}",
            )
            written.append(write_png(fig, folder, "pareto.png"))
        data["pareto"] = {"file": "pareto.json", "x": name, "front": len(front.front)}
    written.append(write_json(data, folder, OPTIMUM))
    return written
