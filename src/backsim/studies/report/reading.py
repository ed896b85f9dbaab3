"""Reading an output folder as data: :func:`read_folder` and what it returns.

Every file is read as data only: JSON objects (at most :data:`MAX_JSON_BYTES`) and
Parquet tables. The case file a summary names is never opened (nor its model
imported); display units and limits come from the JSON files themselves. A file that
is not what backsim writes (truncated, corrupt, valid JSON of another shape) ends in a
:class:`FolderError` that names it, never in a Python traceback.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from backsim.errors import BacksimError
from backsim.studies.outputs import JUMP, field_units

__all__ = [
    "FILE_EXPECTED",
    "FOLDER_EXPECTED",
    "MAX_JSON_BYTES",
    "FolderContents",
    "FolderError",
    "SeriesData",
    "ShownLimit",
    "read_folder",
    "read_json",
    "read_parquet",
    "read_series",
    "shape_of",
]

#: The largest JSON file read (summaries are kilobytes; a guard against wrong files).
MAX_JSON_BYTES = 64 * 1024 * 1024
#: What a file of the folder should be, and what to do about one that is not.
FILE_EXPECTED = (
    "a file as backsim writes it: run the command that wrote the folder again, or remove the file"
)
#: What the folder given should be.
FOLDER_EXPECTED = "an output folder of backsim run, compare, sweep or optimize"
#: The files that make a folder one the page can show (one of them, at least).
KNOWN_FILES = "summary.json, optimum.json, sweep.parquet, pareto.json or NAME/timeseries.parquet"


class FolderError(BacksimError, ValueError):
    """An output folder the page cannot be built from: the folder itself (missing, a
    file, holding none of the files backsim writes) or a file in it that is not what
    backsim writes (truncated JSON, a corrupt Parquet file, values of the wrong shape).

    ``path`` is the folder or the file, ``problem`` what is wrong with it and
    ``expected`` what it should be (and what to do).
    """

    def __init__(self, path: Path, problem: str, expected: str = FILE_EXPECTED) -> None:
        self.path = path
        self.problem = problem
        self.expected = expected
        super().__init__(f"{path}: {problem}; expected {expected}")


#: What a value of the wrong shape raises where the page reads it: valid JSON that
#: backsim did not write (a list where a table belongs, a text where a number does).
SHAPE_ERRORS = (KeyError, TypeError, ValueError, AttributeError, IndexError)


@contextmanager
def shape_of(path: Path) -> Iterator[None]:
    """Read data of ``path`` inside this block: a value of the wrong shape or type
    ends in a :class:`FolderError` naming ``path``.

    Raises
    ------
    FolderError
        For any of :data:`SHAPE_ERRORS` raised inside (a FolderError passes as it is).
    """
    try:
        yield
    except FolderError:
        raise
    except SHAPE_ERRORS as err:
        detail = " ".join(str(err).split())[:200]
        raise FolderError(
            path, f"does not have the shape backsim writes ({type(err).__name__}: {detail})"
        ) from None


@dataclass(frozen=True)
class SeriesData:
    """The time series of one run: time [s], columns (name -> values) and their units
    (as the Parquet file records them)."""

    run: str
    time: np.ndarray
    columns: Mapping[str, np.ndarray]
    units: Mapping[str, str]


@dataclass(frozen=True)
class ShownLimit:
    """A limit of the case as the JSON records it: bounds in the model's unit of
    ``variable`` or names of parameters (resolved per run)."""

    variable: str
    lower: float | str | None
    upper: float | str | None
    label: str = ""


@dataclass(frozen=True)
class FolderContents:
    """What an output folder holds, read by :func:`read_folder` (plain data).

    ``runs`` maps each run to its summary as the JSON holds it (energies in J, its
    violations, its parameters in SI units); ``phases`` the phases of the cycle;
    ``sources`` the file each part of the page comes from (``runs``, ``optimum``,
    ``sweep``, ``pareto``), named by the errors about it.
    """

    folder: Path
    title: str
    case: str
    runs: Mapping[str, Mapping[str, Any]]
    phases: Mapping[str, Mapping[str, Any]]
    baseline: str = ""
    series: tuple[SeriesData, ...] = ()
    optimum: Mapping[str, Any] | None = None
    sweep: Any = None
    sweep_manifest: Mapping[str, Any] | None = None
    pareto: Mapping[str, Any] | None = None
    display_units: Mapping[str, str] = field(default_factory=dict)
    limits: tuple[ShownLimit, ...] = ()
    notes: tuple[str, ...] = ()
    sources: Mapping[str, Path] = field(default_factory=dict)
    #: ``summary.json``'s ``tracking`` entry (``backsim track``), None if it has none.
    tracking: Mapping[str, Any] | None = None

    @property
    def kinds(self) -> tuple[str, ...]:
        """Which commands wrote the folder: run/compare, optimize, sweep, pareto."""
        out = []
        if self.runs and self.optimum is None:
            out.append("compare" if len(self.runs) > 1 else "run")
        if self.optimum is not None:
            out.append("optimize")
        if self.sweep is not None:
            out.append("sweep")
        if self.pareto is not None:
            out.append("pareto")
        return tuple(out)

    def source(self, part: str) -> Path:
        """The file that ``part`` of the page is read from (the folder if none is known)."""
        return self.sources.get(part, self.folder)


# -- files -----------------------------------------------------------------------------


def read_json(path: Path) -> dict[str, Any] | None:
    """The JSON object in ``path``, or None if there is no such file.

    Raises
    ------
    FolderError
        For a file larger than :data:`MAX_JSON_BYTES`, not UTF-8, not valid JSON, nested
        too deeply, or holding something other than an object.
    """
    if not path.is_file():
        return None
    if path.stat().st_size > MAX_JSON_BYTES:
        raise FolderError(path, f"larger than {MAX_JSON_BYTES // 2**20} MiB")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise FolderError(path, "not UTF-8 text") from None
    except json.JSONDecodeError as err:
        raise FolderError(path, f"not valid JSON ({err.msg} at line {err.lineno})") from None
    except RecursionError:
        raise FolderError(path, "nested too deeply") from None
    if not isinstance(data, dict):
        raise FolderError(path, f"holds a JSON {type(data).__name__}, not an object")
    return data


def read_parquet(path: Path) -> Any:
    """The Parquet table in ``path`` (a ``pyarrow.Table``).

    Raises
    ------
    FolderError
        For a file pyarrow cannot read as Parquet.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.read_table(path)
    except (pa.ArrowException, OSError, ValueError) as err:
        raise FolderError(path, f"not a readable Parquet file ({err})") from None


def read_series(path: Path, run: str) -> SeriesData:
    """The time series of run ``run`` in the Parquet file ``path``: the ``time`` column
    [s] (or the row numbers, if there is none) and every other column as floats, with
    the units in the fields' metadata."""
    table = read_parquet(path)
    units = field_units(table.schema)
    with shape_of(path):  # a column of text, say
        columns = {
            n: np.asarray(table.column(n).to_numpy(), dtype=float)
            for n in table.column_names
            if n != JUMP  # before/after marks of repeated times: text, not a series
        }
    time = columns.pop("time", None)
    if time is None:
        time = np.arange(len(next(iter(columns.values()), [])), dtype=float)
    return SeriesData(run, time, columns, units)


def _read_sweep(folder: Path) -> tuple[Any, dict[str, Any] | None]:
    """The sweep's table (a pandas DataFrame) and manifest; the table of an unfinished
    sweep is what its part files hold so far."""
    manifest = read_json(folder / "sweep.json")
    table = None
    if (folder / "sweep.parquet").is_file():
        table = read_parquet(folder / "sweep.parquet").to_pandas()
    elif manifest is not None:
        try:
            from backsim.studies.sweep import load_table

            table = load_table(folder)
        except Exception:  # parts being written or damaged: the page shows no sweep table
            table = None
    return table, manifest


# -- shapes of the JSON files ----------------------------------------------------------


def _kind(value: Any) -> str:
    """What a JSON value is, in JSON's words."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    names: dict[type, str] = {dict: "an object", list: "an array", str: "a text"}
    return names.get(type(value), "null" if value is None else type(value).__name__)


def _wrong(path: Path, key: str, value: Any, what: str) -> FolderError:
    return FolderError(
        path, f"{key!r} does not have the shape backsim writes: {what}, not {_kind(value)}"
    )


def _table(value: Any, path: Path, key: str) -> dict[str, Any]:
    """``value`` (the entry ``key`` of ``path``) if it is a JSON object."""
    if not isinstance(value, dict):
        raise _wrong(path, key, value, "an object")
    return value


def _tables(value: Any, path: Path, key: str) -> dict[str, dict[str, Any]]:
    """``value`` if it is an object of objects (names -> tables)."""
    for name, item in _table(value, path, key).items():
        _table(item, path, f"{key}.{name}")
    return value  # type: ignore[no-any-return]


def _run(value: Any, path: Path, key: str) -> dict[str, Any]:
    """The summary of one run: an object whose phases are tables, its losses a table,
    its violations a list of tables (variable and unit as text) and its parameters a
    table."""
    run = _table(value, path, key)
    _tables(run.get("phases", {}), path, f"{key}.phases")
    _table(run.get("losses_J") or {}, path, f"{key}.losses_J")
    _table(run.get("parameters", {}), path, f"{key}.parameters")
    violations = run.get("violations", [])
    if not isinstance(violations, list):
        raise _wrong(path, f"{key}.violations", violations, "an array")
    for k, v in enumerate(violations):
        where = f"{key}.violations[{k}]"
        for name, text in _table(v, path, where).items():
            if name in ("variable", "unit") and not isinstance(text, str):
                raise _wrong(path, f"{where}.{name}", text, "a text")
    return run


def _runs(value: Any, path: Path, key: str) -> dict[str, dict[str, Any]]:
    """The runs under ``key``: an object of run summaries (see :func:`_run`)."""
    return {name: _run(v, path, f"{key}.{name}") for name, v in _table(value, path, key).items()}


def _presentation(data: Mapping[str, Any], path: Path) -> tuple[dict[str, str], tuple[Any, ...]]:
    """Display units and limits recorded in a JSON file of the folder (the case file
    itself is never read: a folder is data)."""
    units = data.get("display_units", {})
    limits = data.get("limits", [])
    if not isinstance(units, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in units.items()
    ):
        raise FolderError(path, "'display_units' is not a table of unit names")
    if not isinstance(limits, list):
        raise FolderError(path, "'limits' is not a list")
    out = []
    for item in limits:
        ok = isinstance(item, dict) and isinstance(item.get("variable"), str)
        bounds = (item.get("lower"), item.get("upper")) if ok else ()
        if not ok or not all(
            b is None
            or isinstance(b, str)
            or (isinstance(b, (int, float)) and not isinstance(b, bool))
            for b in bounds
        ):
            raise FolderError(path, f"an entry of 'limits' is not a limit: {str(item)[:80]}")
        out.append(
            ShownLimit(
                item["variable"], item.get("lower"), item.get("upper"), str(item.get("label", ""))
            )
        )
    return dict(units), tuple(out)


# -- the folder ------------------------------------------------------------------------


def read_folder(folder: str | Path) -> FolderContents:
    """Everything the page shows, from the output folder ``folder``: the runs of
    ``summary.json`` and ``optimum.json``, the time series ``NAME/timeseries.parquet``,
    the sweep (``sweep.parquet``, ``sweep.json``) and the Pareto front (``pareto.json``).

    Raises
    ------
    FolderError
        If ``folder`` is not a folder or holds none of these files, or a file is not
        what backsim writes (the error names the file).
    """
    folder = Path(folder)
    if not folder.is_dir():
        what = "is a file, not a folder" if folder.exists() else "no such folder"
        raise FolderError(folder, what, FOLDER_EXPECTED)
    summary = read_json(folder / "summary.json")
    optimum = read_json(folder / "optimum.json")
    pareto = read_json(folder / "pareto.json")
    sweep, manifest = _read_sweep(folder)
    sources: dict[str, Path] = {}
    runs: dict[str, Mapping[str, Any]] = {}
    phases: dict[str, Mapping[str, Any]] = {}
    title, case, baseline = folder.name, "", ""
    tracking: dict[str, Any] | None = None
    if summary is not None:
        path = sources["runs"] = folder / "summary.json"
        runs.update(_runs(summary.get("variants", {}), path, "variants"))
        phases.update(_tables(summary.get("phases", {}), path, "phases"))
        title, case = summary.get("title", title), summary.get("case", case)
        baseline = _table(summary.get("comparison", {}), path, "comparison").get("baseline", "")
        if "tracking" in summary:
            tracking = _table(summary["tracking"], path, "tracking")
    if optimum is not None:
        path = sources["optimum"] = folder / "optimum.json"
        sources.setdefault("runs", path)
        best = {}  # no optimum run when no design of the search simulated
        if optimum.get("summary"):
            best = {"optimum": dict(_run(optimum["summary"], path, "summary"), label="optimum")}
        runs = {
            **best,
            **_runs(optimum.get("variant_summaries", {}), path, "variant_summaries"),
            **runs,
        }
        if not phases:
            phases = {
                name: {"start_s": b.get("start_s"), "end_s": b.get("end_s"), "label": name}
                for name, b in _tables(optimum.get("phases", {}), path, "phases").items()
            }
        title, case = optimum.get("title", title), optimum.get("case", case)
        baseline = baseline or optimum.get("base_variant", "")
    if manifest is not None:
        case = case or manifest.get("case", "")
    sources["sweep"] = folder / ("sweep.json" if manifest is not None else "sweep.parquet")
    sources["pareto"] = folder / "pareto.json"
    units: dict[str, str] = {}
    limits: tuple[Any, ...] = ()
    for name, data in (
        ("summary.json", summary),
        ("optimum.json", optimum),
        ("sweep.json", manifest),
    ):
        if data is not None and not limits and not units:
            units, limits = _presentation(data, folder / name)
    series = []
    for sub in sorted(p for p in folder.iterdir() if p.is_dir()):
        ts = sub / "timeseries.parquet"
        if ts.is_file():
            series.append(read_series(ts, sub.name))
    order = list(runs)
    series.sort(key=lambda s: (order.index(s.run) if s.run in order else len(order), s.run))
    if not (runs or series or sweep is not None or pareto is not None):
        partial = sorted(folder.glob("*/partial_timeseries.csv"))
        if partial:
            # A run or compare that failed or was stopped: no summary, only what it kept.
            raise FolderError(
                folder,
                "holds only the partial results of a run that failed or was stopped ("
                + ", ".join(str(p.relative_to(folder)) for p in partial[:3])
                + "): there is no summary to report",
                "the folder of a complete run; the partial time series is a CSV file to "
                "open directly, and the command's message said why the run stopped",
            )
        raise FolderError(
            folder, f"no {KNOWN_FILES}: not an output folder of backsim", FOLDER_EXPECTED
        )
    if summary is None and optimum is None and manifest is not None:
        title = str(manifest.get("title", title))
    return FolderContents(
        folder=folder,
        title=title,
        case=case,
        runs=runs,
        phases=phases,
        baseline=baseline,
        series=tuple(series),
        optimum=optimum,
        sweep=sweep,
        sweep_manifest=manifest,
        pareto=pareto,
        display_units=units,
        limits=limits,
        sources=sources,
        tracking=tracking,
    )
