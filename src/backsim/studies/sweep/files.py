"""The files of a sweep in its output folder ``DIR``, written so that a sweep can resume.

- ``DIR/sweep.json`` (:data:`MANIFEST`): the design, the case file's hash, progress and
  the status (``running``, ``complete`` or ``interrupted``). Its *identity* entries
  (:data:`IDENTITY`) say which sweep the folder holds: a run with other ones is
  refused, a run with the same ones resumes;
- ``DIR/sweep.parts/part-*.parquet`` (:data:`PARTS`): one part per finished chunk of
  variants, written atomically as it arrives, so an interrupted sweep keeps every
  finished variant;
- ``DIR/sweep.parquet`` (:data:`TABLE`): the whole table, written when the sweep is
  complete; the unit of each column in its Arrow field metadata (``unit``);
- ``DIR/sweep.log`` (:data:`LOG`): what the solvers write on stderr;
- ``DIR/.backsim.lock`` (:data:`backsim.io.LOCK`): the lock of every output folder, held while a
  sweep runs there (:func:`backsim.io.lock_folder`: one backsim command per folder).
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from backsim import __version__
from backsim.io import atomic_write, file_sha256, inside
from backsim.studies.case import Case, CaseError
from backsim.studies.outputs import field_units, json_text
from backsim.studies.sweep.design import KEY_COLUMNS, STATUS_COLUMNS, Design, SweepVariant
from backsim.studies.sweep.evaluate import ChunkOutcome

__all__ = [
    "FORMAT",
    "IDENTITY",
    "LOG",
    "MANIFEST",
    "PARTS",
    "TABLE",
    "consolidate",
    "count_failed",
    "finished_variants",
    "load_table",
    "manifest",
    "prepare",
    "update_manifest",
    "write_part",
]

MANIFEST = "sweep.json"
PARTS = "sweep.parts"
TABLE = "sweep.parquet"
LOG = "sweep.log"
#: The manifest's format (its ``format`` entry).
FORMAT = "backsim-sweep/1"
#: Manifest entries that make two sweeps the same (the rest is bookkeeping).
IDENTITY = (
    "format",
    "case_sha256",
    "method",
    "samples",
    "seed",
    "base_variant",
    "parameters",
    "variants_sha256",
)


# -- the manifest ----------------------------------------------------------------------------


def manifest(case: Case, design: Design, variants: Sequence[SweepVariant]) -> dict[str, Any]:
    """The manifest of the sweep of ``design`` (checked) over ``case``, without status."""
    ids = hashlib.sha256("\n".join(v.id for v in variants).encode()).hexdigest()
    return {
        "format": FORMAT,
        "backsim_version": __version__,
        "case": str(case.path),
        "case_sha256": file_sha256(case.path),
        "title": case.title,
        **case.presentation(),
        **design.to_dict(),
        "variants": len(variants),
        "variants_sha256": ids,
        "parts": PARTS,
        "table": TABLE,
    }


def prepare(out: Path, manifest: dict[str, Any], restart: bool) -> None:
    """Check that ``out`` holds nothing or the same sweep (or clear it with ``restart``)
    and write the manifest, status ``running``. Raises a CaseError naming ``--out``
    for another sweep there, or parts without a manifest."""
    for name in (MANIFEST, PARTS, TABLE):
        inside(out, name)  # a link that leads out of --out is refused, never followed
    path = out / MANIFEST
    parts = out / PARTS
    if restart:
        for p in parts.glob("*.parquet") if parts.is_dir() else ():
            p.unlink()
        (out / TABLE).unlink(missing_ok=True)
        path.unlink(missing_ok=True)
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            raise CaseError(
                path, "--out", f"is not a sweep manifest ({err})", "another --out, or --restart"
            ) from None
        differ = [k for k in IDENTITY if old.get(k) != manifest.get(k)]
        if differ:
            what = ", ".join("the case file" if k == "case_sha256" else k for k in differ)
            raise CaseError(
                path,
                "--out",
                f"holds another sweep (it differs in: {what})",
                "the same arguments to resume it, another --out, or --restart to discard it",
            )
    elif parts.is_dir() and any(parts.glob("*.parquet")):
        raise CaseError(
            parts, "--out", "holds results of a sweep without its manifest", "--restart"
        )
    parts.mkdir(parents=True, exist_ok=True)
    update_manifest(out, manifest, "running")


def update_manifest(
    out: Path,
    manifest: dict[str, Any],
    status: str,
    done: int | None = None,
    failed: int | None = None,
) -> None:
    """Write the manifest with ``status`` and the time (and ``done``/``failed`` variants,
    if given) atomically."""
    data = dict(manifest, status=status, updated=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
    if done is not None:
        data.update(done=done, failed=failed)
    text = json_text(data)

    def write(tmp: Path) -> None:
        tmp.write_text(text, encoding="utf-8")

    atomic_write(out / MANIFEST, write)


# -- the parts -------------------------------------------------------------------------------


def finished_variants(parts: Path) -> dict[str, bool]:
    """Variant id -> whether it failed, for the variants of the part files in the folder
    ``parts``: a variant that ran through or was refused (not run: a parameter outside
    its domain) did not fail. An unreadable part is set aside (renamed ``*.corrupt``):
    its variants run again."""
    import pyarrow.parquet as pq

    done: dict[str, bool] = {}
    for p in sorted(parts.glob("part-*.parquet")) if parts.is_dir() else ():
        try:
            names = pq.ParquetFile(p).schema_arrow.names
            columns = ["variant_id", "ok", *(["refused"] if "refused" in names else [])]
            t = pq.read_table(p, columns=columns)
        except Exception:  # whatever pyarrow says of a damaged file: it is not a part
            p.rename(p.with_suffix(".corrupt"))
            continue
        ok = t.column("ok").to_pylist()
        refused = t.column("refused").to_pylist() if "refused" in columns else [False] * len(ok)
        for vid, ran, no in zip(t.column("variant_id").to_pylist(), ok, refused, strict=True):
            done.setdefault(vid, not ran and not no)
    return done


def write_part(parts: Path, outcome: ChunkOutcome) -> Path:
    """The rows of a finished chunk as a part file in the folder ``parts`` (atomically),
    named by its first index, its size and a hash of its ids."""
    import pandas as pd

    rows = outcome.rows
    ids = "\n".join(r["variant_id"] for r in rows)
    digest = hashlib.sha256(ids.encode()).hexdigest()[:8]
    name = f"part-{rows[0]['index']:06d}-{len(rows):04d}-{digest}.parquet"
    table = _arrow(pd.DataFrame(list(rows)), outcome.units)
    return atomic_write(parts / name, lambda tmp: _write_parquet(table, tmp))


def _write_parquet(table: Any, path: Path) -> None:
    import pyarrow.parquet as pq

    pq.write_table(table, path)


def _arrow(frame: Any, units: Mapping[str, str]) -> Any:
    """``frame`` as an Arrow table, the unit of each column in its field metadata."""
    import pyarrow as pa

    table = pa.Table.from_pandas(frame, preserve_index=False)
    fields = [
        f.with_metadata({"unit": units[f.name]}) if units.get(f.name) else f for f in table.schema
    ]
    return pa.Table.from_arrays(table.columns, schema=pa.schema(fields, table.schema.metadata))


def _units_of(path: Path) -> dict[str, str]:
    """The units of the columns of the Parquet file ``path`` (its fields' metadata)."""
    import pyarrow.parquet as pq

    return field_units(pq.read_schema(path))


def _read_parts(out: Path) -> tuple[Any, dict[str, str]]:
    """The rows of every part in ``out`` (each variant once, by index) and the units."""
    import pandas as pd

    files = sorted((out / PARTS).glob("part-*.parquet"))
    units: dict[str, str] = {}
    frames = []
    for p in files:
        units.update(_units_of(p))
        frames.append(pd.read_parquet(p))
    if not frames:
        return pd.DataFrame({c: [] for c in (*KEY_COLUMNS, *STATUS_COLUMNS)}), units
    table = pd.concat(frames, ignore_index=True, sort=False)
    table = table.drop_duplicates("variant_id").sort_values("index", kind="stable")
    return table.reset_index(drop=True), units


# -- the table -------------------------------------------------------------------------------


def consolidate(out: Path, ids: Sequence[str], design: Design) -> Any:
    """The parts' rows of the variants ``ids`` as one table (a pandas DataFrame, the
    key columns, the varied parameters and the status first) in ``out/sweep.parquet``
    (atomically); returns it."""
    table, units = _read_parts(out)
    table = table[table["variant_id"].isin(set(ids))]
    first = [*KEY_COLUMNS, *design.names, *STATUS_COLUMNS]
    rest = [c for c in table.columns if c not in first]
    table = table[[c for c in first if c in table.columns] + rest].reset_index(drop=True)
    for col in ("ok", "feasible"):
        table[col] = table[col].astype(bool)
    # (Parts written before refused rows existed have no such column: none was refused.)
    table["refused"] = table["refused"].eq(True) if "refused" in table else False
    for col in ("index", "violations", "events", "warnings"):
        if col in table.columns:  # integers; null where a variant failed
            table[col] = table[col].astype("Int64")
    table["error"] = table["error"].fillna("").astype(str)
    arrow = _arrow(table, units)
    atomic_write(out / TABLE, lambda tmp: _write_parquet(arrow, tmp))
    return table


def count_failed(table: Any) -> int:
    """Rows of ``table`` whose simulation failed: not ok, and not refused unrun."""
    failed = ~table["ok"].astype(bool)
    if "refused" in table:
        failed &= ~table["refused"].eq(True)
    return int(failed.sum())


def load_table(out: str | Path) -> Any:
    """The table of the sweep in ``out``: ``sweep.parquet`` if complete, else what the
    part files hold so far (a pandas DataFrame, one row per variant)."""
    import pandas as pd

    out = Path(out)
    if (out / TABLE).exists():
        return pd.read_parquet(out / TABLE)
    return _read_parts(out)[0]
