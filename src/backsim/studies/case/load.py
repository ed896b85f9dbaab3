"""Loading a case file: the file read and parsed as TOML with guards against files
that are not case files, then each section read and checked against the model."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from types import MappingProxyType
from typing import Any

from backsim.studies.case.control import read_control
from backsim.studies.case.duty_cycle import check_free, read_duty_cycle
from backsim.studies.case.presentation import read_figures, read_report
from backsim.studies.case.reader import Reader
from backsim.studies.case.schema import Case
from backsim.studies.case.sections import (
    read_limits,
    read_model,
    read_parameters,
    read_phases,
    read_simulation,
    read_studies,
    read_variants,
)

__all__ = ["MAX_CASE_BYTES", "load_case"]

#: The longest case file read [bytes] (cases are kilobytes; tables go into CSV files).
MAX_CASE_BYTES = 16 * 1024 * 1024
#: A key of 64 dotted parts or more (``a.b.c...``): refused before TOML parsing.
_LONG_DOTTED_KEY = re.compile(r"(?:[A-Za-z0-9_-]+[ \t]*\.[ \t]*){64}")

_TOP = (
    "title",
    "description",
    "model",
    "parameters",
    "variants",
    "duty_cycle",
    "phases",
    "limits",
    "report",
    "figures",
    "simulation",
    "study",  # [study.*] tables: read once here, checked by the study types (sweep, ...)
    "control",  # the closed loop of backsim track
)
_TOP_REQUIRED = ("model", "parameters", "duty_cycle", "report", "simulation")


def load_case(path: str | Path) -> Case:
    """Read and check the case file at ``path``.

    Raises
    ------
    CaseError
        The first problem found, naming the file and the key (see docs/case-files.md).
    """
    path = Path(path)
    r = Reader(path)
    data = _toml(r)
    r.table(data, "", _TOP, _TOP_REQUIRED)
    model, free = read_model(r, data["model"])
    sim = read_simulation(r, data["simulation"])
    base = read_parameters(r, data["parameters"], model)
    variants = read_variants(r, data.get("variants"), base, model)
    duty = read_duty_cycle(r, data["duty_cycle"], model)
    check_free(r, free, duty, model)
    phases = read_phases(r, data.get("phases", {}), sim)
    limits = read_limits(r, data.get("limits", {}), model, variants)
    report = read_report(r, data["report"], model, variants, free)
    figures = read_figures(r, data.get("figures"), model, duty, report, free, limits)
    studies = read_studies(r, data.get("study", {}))
    control = read_control(r, data.get("control"), model, free, duty, variants)
    title = r.text(data["title"], "title") if "title" in data else path.stem
    description = r.text(data["description"], "description") if "description" in data else ""
    # In the order of Case's fields (their types differ, so mypy checks the order).
    return Case(
        path=path,
        title=title,
        description=description,
        model=model,
        free=free,
        parameters=MappingProxyType(base),
        variants=variants,
        duty_cycle=duty,
        phases=phases,
        limits=limits,
        report=report,
        figures=figures,
        simulation=sim,
        studies=studies,
        control=control,
    )


def _toml(r: Reader) -> dict[str, Any]:
    """The parsed TOML of the file ``r.path``: a regular file of at most
    :data:`MAX_CASE_BYTES`, UTF-8, without keys nested beyond reading."""
    path = r.path
    if path.exists() and not path.is_file():
        # A folder, a FIFO or a device (/dev/zero) would block or never end.
        raise r.error("", "is not a regular file", "the path of a case file (TOML)")
    try:
        size = path.stat().st_size
    except OSError:
        size = 0
    if size > MAX_CASE_BYTES:
        raise r.error(
            "",
            f"is {size:,} bytes long (over {MAX_CASE_BYTES:,})",
            "a case file (TOML); measured duty cycles go into CSV files that the case names",
        )
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise r.error("", "no such file", "the path of a case file (TOML)") from None
    except OSError as exc:
        raise r.error("", f"cannot be read ({exc.strerror or exc})", "a readable file") from None
    text = raw.decode("utf-8", errors="replace")
    if _LONG_DOTTED_KEY.search(text):
        # TOML readers take time quadratic in a key's parts; no case needs 64 levels.
        raise r.error(
            "",
            "has a dotted key of more than 64 parts",
            "a case file (TOML) as described in docs/case-files.md",
        )
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise r.error("", f"is not UTF-8 text ({exc})", "a TOML file in UTF-8") from None
    except tomllib.TOMLDecodeError as exc:
        raise r.error(
            "", f"is not valid TOML: {exc}", "TOML syntax (see docs/case-files.md)"
        ) from None
    except RecursionError:
        raise r.error(
            "", "nests arrays or tables too deeply to be read", "a case file (TOML)"
        ) from None
