"""Result files of backsim's studies: time series (CSV, Parquet), JSON, PNG figures.

Each writer *stages* its file in an :class:`~backsim.io.OutputFolder` under a relative
path (``"table1/timeseries.csv"``) and returns the path the file will have once the
folder is committed. Time series carry units: ``name [unit]`` in the CSV header, a
``unit`` entry in each Parquet field's metadata (``der(x,k)``: the unit of ``x`` per
``s^k``); a time that repeats (the values before and after a jump) is marked in the
last column, ``jump``. JSON is indented, non-finite floats are written as ``null``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from backsim.io import OutputFolder

__all__ = [
    "JUMP",
    "field_units",
    "json_text",
    "result_frame",
    "write_csv",
    "write_json",
    "write_parquet",
    "write_png",
]


#: The column that marks repeated times: the values just before and just after a jump
#: (at a source breakpoint or an event) share their time.
JUMP = "jump"


def field_units(schema: Any) -> dict[str, str]:
    """The ``unit`` entry of each field of a Parquet (Arrow) schema that has one, by name."""
    return {
        f.name: f.metadata[b"unit"].decode() for f in schema if f.metadata and b"unit" in f.metadata
    }


def _result_series(res: Any) -> tuple[list[str], list[str], list[Any]]:
    names = ["time", *res.keys()]
    units = [res.unit(n) for n in names]
    columns = [res.time, *(res[n] for n in res.keys())]
    return names, units, columns


def result_frame(result: Any) -> Any:
    """The time series of ``result`` as a DataFrame, columns ``name [unit]``, and last
    the column ``jump``: ``before`` / ``after`` on the two rows of a repeated time,
    empty elsewhere (:attr:`backsim.simulate.result.Result.jumps`)."""
    import pandas as pd

    names, units, columns = _result_series(result)
    header = [f"{n} [{u}]" if u else n for n, u in zip(names, units, strict=True)]
    return pd.DataFrame({**dict(zip(header, columns, strict=True)), JUMP: result.jumps})


def write_csv(result: Any, folder: OutputFolder, relative: str, *, now: bool = False) -> Path:
    """Stage the time series of ``result`` as CSV at ``relative`` in ``folder`` (with
    ``now``, write it into the folder at once: partial results of a failed run)."""
    frame = result_frame(result)
    write = folder.write_now if now else folder.write
    return write(relative, lambda tmp: frame.to_csv(tmp, index=False, float_format="%.10g"))


def write_parquet(run: Any, folder: OutputFolder, relative: str) -> Path:
    """Stage the time series of ``run`` (a run with ``.result`` and ``.name``) as
    Parquet (units in the field metadata)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    names, units, columns = _result_series(run.result)
    fields = [
        pa.field(n, pa.float64(), metadata={"unit": u}) for n, u in zip(names, units, strict=True)
    ]
    fields.append(pa.field(JUMP, pa.string()))
    arrays = [pa.array(c, type=pa.float64()) for c in columns]
    arrays.append(pa.array(list(run.result.jumps), type=pa.string()))
    table = pa.table(arrays, schema=pa.schema(fields, metadata={"variant": run.name}))
    return folder.write(relative, lambda tmp: pq.write_table(table, tmp))


def _clean(value: Any) -> Any:
    """JSON-safe: non-finite floats become null, tuples lists."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def json_text(data: dict[str, Any]) -> str:
    """``data`` as the JSON backsim writes (indented; non-finite floats as null)."""
    return json.dumps(_clean(data), indent=2, allow_nan=False) + "\n"


def write_png(fig: Any, folder: OutputFolder, relative: str) -> Path:
    """Stage a matplotlib figure as PNG (120 dpi)."""
    return folder.write(relative, lambda tmp: fig.savefig(tmp, format="png", dpi=120))


def write_json(data: dict[str, Any], folder: OutputFolder, relative: str) -> Path:
    """Stage ``data`` as JSON (see :func:`json_text`)."""
    return folder.write_text(relative, json_text(data))
