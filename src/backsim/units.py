"""Physical units: one registry, a strict grammar for quantities, conversions.

Every unit string backsim reads (in a case file, on the command line, in a model) goes
through :func:`parse_unit`, and every quantity string through :func:`parse_quantity`.
Both accept a *grammar*, not an expression: a quantity is a decimal number followed by an
optional unit expression; a unit expression is unit names joined by ``*``, ``.``, ``/``
or a space, each with an optional power (``^2``, ``**-1``, ``^0.5``, ``^(1/2)``), and one level of
parentheses (``kg/(m*s)``). Nothing is evaluated: ``"9**9**9 kg"`` or ``"2*3 m"`` are
refused, not computed, so a case file cannot make the tool hang on arithmetic. The unit
names are pint's (``bar``, ``mm``, ``L/min``, ``N*s/m``, ``%``, ``Hz``, ``Ohm``).

Example
-------
>>> from backsim.units import parse_quantity, convert
>>> value, unit = parse_quantity("150 bar")
>>> convert(value, unit, "Pa")
15000000.0
"""

from __future__ import annotations

import functools
import math
import re
from typing import Any

from backsim.errors import BacksimError, did_you_mean

__all__ = [
    "MAX_POWER",
    "AngleUnitError",
    "FrequencyUnitError",
    "UnitError",
    "convert",
    "dimension",
    "has_angle",
    "si_factor",
    "parse_quantity",
    "parse_unit",
    "registry",
    "same_dimension",
    "split_quantity",
    "to_si",
    "to_unit",
]

#: The largest magnitude of a power in a unit expression (``m^3``, ``s^-2``).
MAX_POWER = 9
#: The longest unit or quantity string read (a guard, not a limit anyone meets).
MAX_LENGTH = 200

#: The units a misspelled unit name is compared with for the "did you mean" hint.
_COMMON_UNITS = ("m", "mm", "s", "kg", "N", "Pa", "bar")

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_QUANTITY = re.compile(rf"^\s*(?P<number>{_NUMBER})\s*(?P<unit>.*?)\s*$")
_TOKEN = re.compile(
    r"\s*(?:(?P<name>[A-Za-z_\u00b0\u00b5\u03bc\u03a9%][A-Za-z0-9_\u00b0\u00b5\u03bc\u03a9]*)"
    r"|(?P<power>\*\*|\^)\s*(?P<exp>\(\s*[-+]?\d+(?:\s*/\s*[1-9]\d*|\.\d+)?\s*\)|[-+]?\d+(?:\.\d+)?)"
    r"|(?P<op>[*/.()])|(?P<one>1))"
)


class UnitError(BacksimError, ValueError):
    """A unit or quantity string outside the grammar, or a unit pint does not know.

    ``text`` is the string as given; the message says what is wrong and what is meant.
    """

    def __init__(self, text: str, problem: str, message: str = "") -> None:
        self.text = text
        self.problem = problem
        super().__init__(message or f"{text!r}: {problem}")


class AngleUnitError(UnitError):
    """A value with an angle unit (``rad``, ``deg``, ``turn``, ``rpm``) where the unit
    wanted has none: pint takes an angle for a pure number (1 rad = 1, 1 turn = 2*pi),
    so ``"10 mm/turn"`` would silently become 1.59 mm where a screw's lead per
    revolution is meant; :func:`to_unit` refuses it."""


class FrequencyUnitError(UnitError):
    """Hz given where rad/s is meant, or the reverse: pint takes 1 Hz for 1 rad/s, but
    the two differ by 2*pi, so :func:`to_unit` refuses the one for the other."""


@functools.lru_cache(maxsize=1)
def registry() -> Any:
    """The one pint ``UnitRegistry`` of backsim (``Ohm`` accepted as ``ohm``, ``rev``
    as ``turn``)."""
    import pint

    reg: Any = pint.UnitRegistry()
    reg.define("Ohm = ohm")
    reg.define("rev = turn")
    return reg


def _power(text: str, whole: str) -> float:
    """The power in ``^2``, ``^-1``, ``^0.5`` or ``^(1/2)``, within +-MAX_POWER."""
    inner = text.strip().strip("()").strip()
    num, _, den = inner.partition("/")
    k = int(num) / int(den) if den else float(num)
    if not math.isfinite(k) or abs(k) > MAX_POWER:
        raise UnitError(whole, f"the power {inner} is out of range (|power| <= {MAX_POWER})")
    return int(k) if k == int(k) else k


@functools.lru_cache(maxsize=512)
def _named_unit(name: str, whole: str) -> Any:
    reg = registry()
    try:
        unit = reg.Unit(name)
    except Exception:  # pint: UndefinedUnitError and, for odd names, others
        hint = did_you_mean(name, _COMMON_UNITS)
        raise UnitError(whole, f"{name!r} is not a unit{hint}") from None
    # Logarithmic units (dB, Np, octave) are not factors: "3 dB" would silently become
    # 1.995. pint marks them non-multiplicative (as offset units such as degC, which
    # have a dimension and convert correctly).
    multiplicative = getattr(reg.Quantity(1.0, unit), "_is_multiplicative", True)
    if not multiplicative and unit.dimensionless:
        raise UnitError(whole, f"{name!r} is a logarithmic unit; give the plain ratio")
    return unit


def parse_unit(text: str) -> Any:
    """The pint unit of the unit expression ``text`` (see the module docstring).

    ``""`` and ``"1"`` are the dimensionless unit. Raises :class:`UnitError` naming the
    string for anything outside the grammar or an unknown unit name.
    """
    return _parse_unit(text.strip())


@functools.lru_cache(maxsize=1024)
def _parse_unit(text: str) -> Any:
    reg = registry()
    if len(text) > MAX_LENGTH:
        raise UnitError(text[:40] + "...", f"longer than {MAX_LENGTH} characters")
    if text in ("", "1"):
        return reg.dimensionless
    # Tokens: (kind, value, preceded by a space); then a product of factors with powers.
    pos, tokens = 0, []
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            rest = text[pos:].strip()
            if not rest:
                break
            raise UnitError(
                text,
                f"cannot read {rest[:20]!r}: a unit is names such as m, kg, bar with "
                "powers (m^3, Pa^0.5), joined by * . / or a space",
            )
        spaced = m.group(0)[:1].isspace()  # "kg m" multiplies; "%%" or "mkg" is an error
        if m.group("name"):
            tokens.append(("name", m.group("name"), spaced))
        elif m.group("power"):
            tokens.append(("power", _power(m.group("exp"), text), spaced))
        elif m.group("op"):
            tokens.append(("op", m.group("op"), spaced))
        else:
            tokens.append(("one", "1", spaced))
        pos = m.end()
    if not tokens:
        return reg.dimensionless
    unit, end = _product(tokens, 0, 0, text)
    if end != len(tokens):
        raise UnitError(text, "a ')' without its '('")
    return unit


def _product(tokens: list[tuple[str, Any, bool]], i: int, depth: int, text: str) -> tuple[Any, int]:
    """Factors joined by ``*``, ``.``, ``/`` or nothing from ``tokens[i]`` up to a ``)``
    or the end; each factor a name, ``1`` or a parenthesized product, with an optional
    power. ``/`` divides by the next factor only (``kg/m/s`` is kg m^-1 s^-1)."""
    result, sign, expect_factor = registry().dimensionless, 1, True
    while i < len(tokens):
        kind, value, spaced = tokens[i]
        if not expect_factor and not spaced and (kind in ("name", "one") or value == "("):
            raise UnitError(
                text, f"{value!r} follows a unit directly: join units by *, ., / or a space"
            )
        if kind == "op" and value == ")":
            break
        if kind == "op" and value in "*./":
            if expect_factor:
                raise UnitError(text, f"{value!r} must stand between two units")
            sign, expect_factor = (-1 if value == "/" else 1), True
            i += 1
            continue
        if kind == "power":
            raise UnitError(text, "a power must follow a unit name")
        if kind == "name":
            factor, i = _named_unit(str(value), text), i + 1
        elif kind == "one":
            factor, i = registry().dimensionless, i + 1
        else:  # "("
            if depth >= 1:
                raise UnitError(text, "parentheses nest only one level")
            factor, i = _product(tokens, i + 1, depth + 1, text)
            if i >= len(tokens):
                raise UnitError(text, "a '(' without its ')'")
            i += 1
        if i < len(tokens) and tokens[i][0] == "power":
            factor, i = factor ** tokens[i][1], i + 1
        result = result * factor**sign
        sign, expect_factor = 1, False
    if expect_factor:
        raise UnitError(text, "a unit expression must end with a unit")
    if depth == 0 and i < len(tokens):
        raise UnitError(text, "a ')' without its '('")
    return result, i


def split_quantity(text: str) -> tuple[str, str] | None:
    """The number and the unit of a quantity string as written, both stripped:
    ``"3 cm^2"`` is ``("3", "cm^2")``, ``" -1e-3 "`` is ``("-1e-3", "")``; ``None`` when
    ``text`` does not start with a decimal number. Nothing is checked beyond that (see
    :func:`parse_quantity`)."""
    m = _QUANTITY.match(text)
    return (m.group("number"), m.group("unit")) if m else None


def parse_quantity(text: str) -> tuple[float, Any]:
    """A number and its unit from ``"150 bar"``, ``"3cm^2"``, ``"-1 %"``, ``"1200/s"``.

    Returns the number (as written, in the returned unit) and the pint unit. Raises
    :class:`UnitError` when the number is missing or not finite, or the unit is outside
    the grammar of :func:`parse_unit`.
    """
    raw = text
    if len(raw) > MAX_LENGTH:
        raise UnitError(raw[:40] + "...", f"longer than {MAX_LENGTH} characters")
    parts = split_quantity(raw)
    if parts is None:
        raise UnitError(raw, "not a number with a unit, such as '150 bar' or '3 cm^2'")
    number = float(parts[0])
    if not math.isfinite(number):
        raise UnitError(raw, "the number is not finite")
    unit = parts[1]
    if unit.startswith("/"):  # "1200/s"
        unit = "1" + unit
    if unit[:1] in ("*", "^") or (unit[:1].isdigit() and not unit.startswith("1/")):
        raise UnitError(
            raw,
            "one number followed by a unit is read; arithmetic such as 2*3 or 9**9 is "
            "not evaluated: write the number out",
        )
    try:
        return number, parse_unit(unit)
    except UnitError as err:
        raise UnitError(raw, err.problem) from None


def dimension(unit: str | Any) -> str:
    """The dimension of ``unit`` in words for messages (``[length] / [time]``)."""
    u = parse_unit(unit) if isinstance(unit, str) else unit
    dim = str(u.dimensionality)
    return "no dimension" if dim == "dimensionless" else dim.replace(" ** ", "^")


def same_dimension(a: str, b: str) -> bool:
    """True if units ``a`` and ``b`` have the same dimension (``"bar"`` and ``"Pa"``)."""
    return bool(parse_unit(a or "1").dimensionality == parse_unit(b or "1").dimensionality)


def convert(value: float, from_unit: str | Any, to_unit: str | Any) -> float:
    """``value`` in ``from_unit`` expressed in ``to_unit`` (units of the same dimension).

    Raises :class:`UnitError` when the dimensions differ or the result is not finite.
    """
    if isinstance(from_unit, str) and isinstance(to_unit, str) and from_unit == to_unit:
        return float(value)
    src = parse_unit(from_unit) if isinstance(from_unit, str) else from_unit
    dst = parse_unit(to_unit) if isinstance(to_unit, str) else to_unit
    if src.dimensionality != dst.dimensionality:
        raise UnitError(
            str(from_unit),
            f"has dimension {dimension(src)}, not that of {to_unit} ({dimension(dst)})",
        )
    try:
        out = float(registry().Quantity(float(value), src).to(dst).magnitude)
    except (OverflowError, ValueError, ArithmeticError) as exc:
        raise UnitError(str(from_unit), f"cannot convert {value!r} to {to_unit}: {exc}") from None
    except Exception as exc:  # pint: offset units (degC) and others
        raise UnitError(str(from_unit), f"cannot convert to {to_unit}: {exc}") from None
    if not math.isfinite(out):
        raise UnitError(f"{value} {from_unit}", f"is not finite in {to_unit}")
    return out


def to_si(value: float, unit: str | Any) -> float:
    """``value`` in ``unit`` expressed in SI base units."""
    u = parse_unit(unit) if isinstance(unit, str) else unit
    q = registry().Quantity(float(value), u).to_base_units()
    out = float(q.magnitude)
    if not math.isfinite(out):
        raise UnitError(f"{value} {unit}", "is not finite in SI units")
    return out


def _is_quantity(value: object) -> bool:
    """True for a pint quantity (of any registry): it has a magnitude and units."""
    return hasattr(value, "magnitude") and hasattr(value, "units")


def to_unit(value: object, unit: str, *, number_unit: str | None = None) -> float:
    """``value`` expressed in ``unit``: the one reading of a number-or-quantity.

    Parameters
    ----------
    value:
        A number (int, float, a numpy scalar), taken to be in ``number_unit``; a quantity
        string (``"300 g"``, the grammar of :func:`parse_quantity`); or a pint quantity.
        A boolean is refused, not read as 0 or 1.
    unit:
        The unit wanted (``"kg"``; ``""`` or ``"1"``: dimensionless, so ``"5 %"`` is 0.05).
    number_unit:
        The unit a bare number is in (default ``unit``), converted to ``unit``.

    Returns
    -------
    float
        The value in ``unit``, finite.

    Raises
    ------
    FrequencyUnitError
        Hz given for rad/s or the reverse (they differ by 2*pi, pint takes them equal).
    AngleUnitError
        A value with an angle unit where ``unit`` has none (``"10 mm/turn"`` for m).
    UnitError
        ``value`` is a boolean, neither a number nor a quantity, not finite, outside the
        quantity grammar, or of another dimension than ``unit``. ``str(err)`` is one
        sentence naming the value (``'3 m' has dimension [length], but kg ([mass]) is
        needed``); a caller prefixes what the value is for.
    """
    shown = unit if unit not in ("", "1") else "1 (no dimension)"
    text = repr(value) if isinstance(value, str) else f"{value}"

    def refuse(problem: str, error: type[UnitError] = UnitError) -> UnitError:
        return error(text, problem, f"{text} {problem}")

    if isinstance(value, bool):
        raise refuse(f"is a boolean, not a number in {shown}")
    if isinstance(value, str):
        number, given = parse_quantity(value)
    elif _is_quantity(value):
        number, given = float(value.magnitude), parse_unit(str(value.units))  # type: ignore[attr-defined]
    else:
        try:
            number = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise refuse(
                f"is neither a number in {shown} nor a quantity such as '1.5 {unit or '%'}'"
            ) from None
        if not math.isfinite(number):
            raise refuse("is not a finite number")
        given = parse_unit(number_unit) if number_unit is not None else None
        return number if given is None or number_unit == unit else convert(number, given, unit)
    target = parse_unit(unit or "1")
    if given.dimensionality != target.dimensionality:
        raise refuse(
            f"has dimension {dimension(given)}, but {shown} ({dimension(target)}) is needed"
        )
    if _angular_mismatch(given, target):
        raise refuse(f"is not in {shown}: Hz and rad/s differ by 2*pi", FrequencyUnitError)
    if has_angle(given) and not has_angle(target):
        raise refuse(
            f"has an angle unit, but {shown} has none: an angle counts as a pure number "
            "(1 turn = 2*pi), so it would change the value; give it without the angle "
            "(a screw's lead, the travel per revolution, is written '10 mm')",
            AngleUnitError,
        )
    return convert(number, given, target)


#: pint's names of the units of plane angle (and of the angular speed rpm).
_ANGLES = frozenset(
    {
        "radian",
        "degree",
        "turn",
        "rev",
        "arcminute",
        "arcsecond",
        "gradian",
        "revolutions_per_minute",
    }
)


def si_factor(unit: Any) -> float | None:
    """The number ``unit`` stands for in coherent SI (``mm``: 0.001, ``N.m``: 1,
    ``rpm``: 2*pi/60); None for a unit with an offset (``degC``), which no factor
    converts."""
    reg = registry()
    try:
        one = reg.Quantity(1.0, unit).to_base_units().magnitude
        zero = reg.Quantity(0.0, unit).to_base_units().magnitude
    except Exception:  # pint refuses arithmetic on offset units (degC/s)
        return None
    return None if zero != 0.0 else float(one)


def has_angle(unit: Any) -> bool:
    """Whether the pint unit ``unit`` has a unit of plane angle among its factors
    (``rad/s``, ``rpm``, ``mm/turn``; not ``degC``, a temperature)."""
    return any(name in _ANGLES for name in re.findall(r"[A-Za-z_]+", str(unit)))


def _angular_mismatch(given: Any, target: Any) -> bool:
    """Hz given where rad/s is meant, or the reverse (both are 1/[time] to pint)."""
    if given.dimensionality != parse_unit("1/s").dimensionality:
        return False
    g, t = str(given), str(target)
    return ("hertz" in g and "radian" in t) or ("radian" in g and "hertz" in t)
