"""Typed access to a parsed case file: every value checked where it is read.

:class:`Reader` turns TOML values into tables, strings, flags, integers, numbers,
quantities, times, units and model names, and raises a :class:`CaseError` naming the
file, the key and what is expected for anything else. The quantity helpers below it
read a parameter value, command-line text and the unit a value was written in, for the
study types that take values from options as well as from the case file.

Units: a bare number is in the unit the model declares (SI in the bundled models); a
string is a quantity with its own unit, read by pint and converted. Hz and rad/s are
told apart (pint takes 1 Hz = 1 rad/s; they differ by 2*pi).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from backsim.studies.case.keys import did_you_mean, key_path, type_words
from backsim.studies.case.schema import Case, CaseError, ModelInfo, ModelParameter
from backsim.units import (
    FrequencyUnitError,
    UnitError,
    dimension,
    parse_unit,
    split_quantity,
    to_unit,
)

__all__ = ["Reader", "parameter_value", "text_number", "written_unit"]


@dataclass(frozen=True)
class Reader:
    """Typed access to the parsed TOML of the case file ``path``, raising CaseErrors
    that name file and key."""

    path: Path

    def error(self, key: str, problem: str, expected: str = "") -> CaseError:
        """The CaseError for ``key`` of this file (to raise)."""
        return CaseError(self.path, key, problem, expected)

    def table(
        self,
        data: object,
        key: str,
        allowed: Iterable[str] | None,
        required: Iterable[str] = (),
        what: str = "a table",
    ) -> dict[str, Any]:
        """``data`` as a dict with only ``allowed`` keys (None: any) and all ``required``."""
        if not isinstance(data, dict):
            raise self.error(key, f"got {type_words(data)}", what)
        if allowed is not None:
            allowed = list(allowed)
            for k in data:
                if k not in allowed:
                    raise self.error(
                        key_path(key, k) if key else k,
                        f"unknown key {k!r}{did_you_mean(k, allowed)}",
                        f"one of {', '.join(allowed)}",
                    )
        for k in required:
            if k not in data:
                raise self.error(key_path(key, k) if key else k, "missing", f"a value for {k}")
        return data

    def text(self, value: object, key: str, expected: str = "a string") -> str:
        """A non-blank string, stripped."""
        if not isinstance(value, str) or not value.strip():
            raise self.error(key, f"got {type_words(value)} {value!r}", expected)
        return value.strip()

    def flag(self, value: object, key: str) -> bool:
        """``true`` or ``false``."""
        if not isinstance(value, bool):
            raise self.error(key, f"got {type_words(value)} {value!r}", "true or false")
        return value

    def integer(self, value: object, key: str, minimum: int, maximum: int | None = None) -> int:
        """An integer in ``[minimum, maximum]`` (None: no upper bound)."""
        expected = f"an integer >= {minimum}" + (
            f" and <= {maximum:,}" if maximum is not None else ""
        )
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"got {type_words(value)} {value!r}", expected)
        if value < minimum or (maximum is not None and value > maximum):
            raise self.error(key, f"got {value:,}", expected)
        return value

    def number(self, value: object, key: str, *, positive: bool = False) -> float:
        """A finite number (> 0 with ``positive``), without a unit."""
        expected = "a positive number" if positive else "a number"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"got {type_words(value)} {value!r}", expected)
        v = float(value)
        if not math.isfinite(v) or (positive and v <= 0.0):
            raise self.error(key, f"got {v!r}", expected)
        return v

    def quantity(
        self,
        value: object,
        key: str,
        unit: str,
        *,
        number_unit: str | None = None,
        what: str = "",
        positive: bool = False,
    ) -> float:
        """A quantity in ``unit``: a bare number (in ``number_unit``, default ``unit``) or
        a string with a unit of the same dimension, converted."""
        example = f'"1.5 {unit}"' if unit not in ("1", "") else '"2.5 %"'
        expected = (
            f"a number in {unit} or a string with a unit of dimension {dimension(unit)}"
            f" such as {example}"
        )
        if what:
            expected = f"{what}: {expected}"
        if not isinstance(value, (bool, int, float, str)):  # a TOML array or table
            raise self.error(key, f"got {type_words(value)}", expected)
        try:
            v = to_unit(value, unit, number_unit=number_unit)
        except FrequencyUnitError as err:
            angular = "an angular frequency is in rad/s, a frequency in Hz"
            raise self.error(key, str(err), f"a value in {unit} ({angular})") from None
        except UnitError as err:
            raise self.error(key, str(err), expected) from None
        if positive and v <= 0.0:
            raise self.error(key, f"got {value!r}, not positive", f"a positive {expected}")
        return v

    def time(self, value: object, key: str, *, positive: bool = False) -> float:
        """A time [s]: a number of seconds or a string such as ``"20 ms"``."""
        return self.quantity(value, key, "s", what="a time", positive=positive)

    def unit(self, value: object, key: str, like: str) -> str:
        """A unit string with the dimension of ``like``."""
        text = self.text(value, key, f"a unit string with the dimension of {like}")
        try:
            u = parse_unit(text)
        except UnitError as err:
            raise self.error(key, str(err), f"a unit such as {like!r}") from None
        if u.dimensionality != parse_unit(like).dimensionality:
            raise self.error(
                key,
                f"{text!r} has dimension {dimension(u)}",
                f"a unit of dimension {dimension(parse_unit(like))} (like {like})",
            )
        return text

    def variable(self, value: object, key: str, model: ModelInfo) -> str:
        """The name of a variable of ``model``, given as a string."""
        name = self.text(value, key, "the name of a model variable")
        return self.known_variable(name, key, model)

    def known_variable(self, name: str, key: str, model: ModelInfo) -> str:
        """``name`` if ``model`` has a variable of that name (a key of the file)."""
        if name not in model.variables:
            raise self.error(
                key,
                f"the model {model.name!r} has no variable {name!r}"
                f"{did_you_mean(name, model.variables)}",
                "the name of a model variable",
            )
        return name

    def variables(self, value: object, key: str, model: ModelInfo) -> tuple[str, ...]:
        """An array of names of variables of ``model``."""
        if not isinstance(value, list):
            raise self.error(key, f"got {type_words(value)}", "an array of variable names")
        return tuple(self.variable(v, f"{key}[{i}]", model) for i, v in enumerate(value))


# -- parameter values, from the case file or from the command line ---------------------


def parameter_value(
    source: Reader | Case,
    value: object,
    key: str,
    parameter: ModelParameter,
    *,
    what: str = "",
) -> float:
    """The value of ``parameter`` in its unit (``parameter.unit``).

    Parameters
    ----------
    source:
        The case, or its :class:`Reader`, whose file the errors name.
    value:
        A number in the parameter's unit, or a string with a unit of the same dimension
        (``"7.6 cm^2"``, ``"150 bar"``, ``"-1 %"``), converted; Hz and rad/s are told
        apart. Command-line text that is only a number (``"3"``) goes through
        :func:`text_number` first.
    key:
        The key (or command-line option) at fault in messages.
    what:
        What the value is, for messages (default ``parameter NAME [UNIT]``).

    Raises
    ------
    CaseError
        Naming the file and ``key``: not a quantity, or of another dimension.
    """
    reader = source if isinstance(source, Reader) else Reader(source.path)
    what = what or f"parameter {parameter.name} [{parameter.unit}]"
    return reader.quantity(value, key, parameter.unit, what=what)


def text_number(value: object) -> object:
    """``value`` with a string that is only a number (command-line text such as
    ``"3"`` or ``"-1e-3"``) as that float, read in the model's unit like a TOML number;
    anything else (``"3 cm^2"``, numbers, other types) unchanged."""
    if isinstance(value, str):
        parts = split_quantity(value)
        if parts is not None and not parts[1]:
            return float(parts[0])
    return value


def written_unit(value: object, unit: str) -> str:
    """The unit a quantity was written in: the unit part of a string such as
    ``"3 cm^2"`` (``"cm^2"``), ``unit`` for a bare number or a string without one."""
    if isinstance(value, str):
        parts = split_quantity(value)
        return (parts[1] if parts else "") or unit
    return unit
