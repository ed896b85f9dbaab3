"""The ``[control]`` table: how ``backsim track`` closes the loop around the sized drive.

The forward stage runs the physical model of the sizing study with its freed input driven
by a controller (docs/forward-stage.md). The table says which freed input the controller
drives (``input``) and which prescribed variable it makes follow its reference
(``output``), the controller, whether the backward run's input is fed forward, the
actuator's range, a measurement filter and the parameter changes of a robustness study::

    [control]
    feedforward = true                          # the backward run's input, an exact spline
    controller = { kind = "design", method = "lqr", time = "0.5 s", error = "1 mm" }
    saturation = { lower = -1, upper = 1 }      # the valve within +-100 %
    measurement_filter = "0.2 ms"               # first-order low-pass on what is measured

    [control.robustness]                        # one run per change, the controller kept
    m = "+20 %"
    E_max = "-30 %"
    omega_V = ["-50 %", "+50 %"]

Units: gains in the units the input and output give them (a PID from a position in m to
a valve command in 1 has ``k_p`` in 1/m, ``k_i`` in 1/(m.s), ``k_d`` in s/m), times in s,
poles in 1/s, the saturation and ``error`` in the units of the input and output. A bare
number is in that unit, a string carries its own (``"2 %/mm"``, ``"5 ms"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from backsim.library.control import gain_unit
from backsim.studies.case.keys import did_you_mean, key_path, type_words
from backsim.studies.case.reader import Reader
from backsim.studies.case.schema import DutyCycleSignal, ModelInfo, Variant

__all__ = [
    "DESIGN_METHODS",
    "ControlSpec",
    "DesignSpec",
    "ParameterChange",
    "PIDSpec",
    "read_control",
]

#: The ways a ``kind = "design"`` controller is computed from the linearization.
DESIGN_METHODS = ("lqr", "pole placement")

_CONTROL_KEYS = (
    "input",
    "output",
    "feedforward",
    "controller",
    "saturation",
    "measurement_filter",
    "robustness",
)
_PID_KEYS = ("kind", "k_p", "k_i", "k_d", "T_f", "T_t")
_DESIGN_KEYS = ("kind", "method", "time", "error", "poles")


@dataclass(frozen=True)
class PIDSpec:
    """``kind = "pid"``: a :class:`~backsim.library.control.PID` on the tracking error.

    ``k_p`` [input unit/output unit], ``k_i`` [the same per s], ``k_d`` [the same times
    s]; ``T_f`` (derivative filter) and ``T_t`` (anti-windup tracking) [s]. None: the
    part is left out (``k_i``, ``k_d``) or the block's default is taken (``T_f``,
    ``T_t``).
    """

    k_p: float
    k_i: float | None = None
    k_d: float | None = None
    T_f: float | None = None
    T_t: float | None = None


@dataclass(frozen=True)
class DesignSpec:
    """``kind = "design"``: a state feedback computed from the linearization of the
    forward model at ``time`` [s] of the backward run.

    ``method`` ``"lqr"``: the quadratic regulator whose weights make a tracking error of
    ``error`` [output unit] cost as much as the actuator's full range (Bryson's rule);
    ``"pole placement"``: the closed-loop poles ``poles`` [1/s], one per state the
    output depends on, complex ones in conjugate pairs.
    """

    method: str
    time: float
    error: float | None = None
    poles: tuple[complex, ...] = ()


@dataclass(frozen=True)
class ParameterChange:
    """One run of the robustness study: ``parameter`` at its design value times
    ``1 + change`` (``change = 0.2``: +20 %)."""

    parameter: str
    change: float

    @property
    def label(self) -> str:
        """``"m +20 %"``."""
        return f"{self.parameter} {100.0 * self.change:+g} %"


@dataclass(frozen=True)
class ControlSpec:
    """The ``[control]`` table, checked.

    ``input``: the freed input the controller drives; ``output``: the prescribed variable
    it makes follow the duty cycle's reference; ``controller``: a :class:`PIDSpec` or a
    :class:`DesignSpec`; ``feedforward``: whether the backward run's input (and, for a
    state feedback, its states as the references) is fed forward; ``lower``/``upper``:
    the actuator's range [input unit] (None: unlimited); ``filter_time``: the time
    constant [s] of a first-order low-pass on every measured signal (None: measured
    as is); ``robustness``: the parameter changes of the robustness study.
    """

    input: str
    output: str
    controller: PIDSpec | DesignSpec
    feedforward: bool = True
    lower: float | None = None
    upper: float | None = None
    filter_time: float | None = None
    robustness: tuple[ParameterChange, ...] = ()


def read_control(
    r: Reader,
    data: object,
    model: ModelInfo,
    free: tuple[str, ...],
    duty: tuple[DutyCycleSignal, ...],
    variants: tuple[Variant, ...],
) -> ControlSpec | None:
    """``[control]`` (None: the case has none), every key checked against the model,
    the freed inputs and the duty cycle; each change of the robustness study keeps the
    parameter inside its domain in every variant."""
    if data is None:
        return None
    t = r.table(data, "control", _CONTROL_KEYS, ("controller",))
    u = _loop_input(r, t, free)
    y = _loop_output(r, t, duty, model)
    u_unit, y_unit = model.variables[u].unit, model.variables[y].unit
    feedforward = r.flag(t["feedforward"], "control.feedforward") if "feedforward" in t else True
    controller = _controller(r, t["controller"], u_unit, y_unit)
    lower = upper = None
    if "saturation" in t:
        lower, upper = _saturation(r, t["saturation"], u, u_unit)
    filter_time = None
    if "measurement_filter" in t:
        filter_time = r.time(t["measurement_filter"], "control.measurement_filter", positive=True)
    changes = _robustness(r, t.get("robustness", {}), model, variants)
    return ControlSpec(u, y, controller, feedforward, lower, upper, filter_time, changes)


def _loop_input(r: Reader, t: dict[str, object], free: tuple[str, ...]) -> str:
    """``control.input``: one of the freed inputs (default: the only one). A loop drives
    one input: a case that frees several is refused (the others would be undriven)."""
    if len(free) != 1:
        raise r.error(
            "control",
            f"the case frees {len(free)} inputs ({', '.join(free) or 'none'}); backsim "
            "track closes one loop",
            "model.free with one input, which the controller drives",
        )
    if "input" in t:
        name = r.text(t["input"], "control.input", "the name of the freed input")
        if name != free[0]:
            raise r.error("control.input", f"{name!r} is not freed in [model] free", f"{free[0]!r}")
    return free[0]


def _loop_output(
    r: Reader, t: dict[str, object], duty: tuple[DutyCycleSignal, ...], model: ModelInfo
) -> str:
    """``control.output``: a variable the duty cycle prescribes that is not an input of
    the model (default: the only one); its reference becomes the setpoint."""
    tracked = [s.variable for s in duty if model.variables[s.variable].causality != "input"]
    expected = f"one of the prescribed variables that are not inputs ({', '.join(tracked)})"
    if "output" not in t:
        if len(tracked) != 1:
            raise r.error("control.output", "missing", expected)
        return tracked[0]
    name = r.text(t["output"], "control.output", expected)
    if name not in tracked:
        raise r.error(
            "control.output",
            f"{name!r} is not a variable the duty cycle prescribes (or it is an input)",
            expected,
        )
    return name


def _controller(r: Reader, data: object, u_unit: str, y_unit: str) -> PIDSpec | DesignSpec:
    """``control.controller``: ``{kind = "pid", ...}`` or ``{kind = "design", ...}``."""
    key = "control.controller"
    shape = '{kind = "pid", k_p = ...} or {kind = "design", method = "lqr", ...}'
    t = r.table(data, key, None, ("kind",), what=f"a table {shape}")
    kind = t["kind"]
    if kind == "pid":
        r.table(t, key, _PID_KEYS, ("k_p",))

        def gain(name: str, per_second: int) -> float | None:
            if name not in t:
                return None
            unit = gain_unit(u_unit, y_unit, per_second)
            return r.quantity(t[name], key_path(key, name), unit, what=f"the gain {name}")

        k_p = gain("k_p", 0)
        assert k_p is not None  # required above
        for extra, needs in (("T_f", "k_d"), ("T_t", "k_i")):
            if extra in t and needs not in t:
                raise r.error(key_path(key, extra), f"only used with {needs}", f"no {extra}")
        T_f, T_t = (
            r.time(t[n], key_path(key, n), positive=True) if n in t else None
            for n in ("T_f", "T_t")
        )
        return PIDSpec(k_p, gain("k_i", -1), gain("k_d", 1), T_f, T_t)
    if kind == "design":
        return _design(r, r.table(t, key, _DESIGN_KEYS, ("method", "time")), y_unit)
    raise r.error(key_path(key, "kind"), f"got {kind!r}", '"pid" or "design"')


def _design(r: Reader, t: dict[str, object], y_unit: str) -> DesignSpec:
    """The keys of a designed controller: ``error`` for LQR, ``poles`` for placement."""
    key = "control.controller"
    method = t["method"]
    if method not in DESIGN_METHODS:
        raise r.error(
            key_path(key, "method"),
            f"got {method!r}",
            " or ".join(f'"{m}"' for m in DESIGN_METHODS),
        )
    time = r.time(t["time"], key_path(key, "time"))
    needed, other = ("error", "poles") if method == "lqr" else ("poles", "error")
    if needed not in t:
        raise r.error(key_path(key, needed), "missing", f"a value for {needed} with {method}")
    if other in t:
        raise r.error(key_path(key, other), f"not used with {method}", f"no {other}")
    if method == "lqr":
        error = r.quantity(
            t["error"], key_path(key, "error"), y_unit, what="the tracking error", positive=True
        )
        return DesignSpec(method, time, error=error)
    return DesignSpec(method, time, poles=_poles(r, t["poles"], key_path(key, "poles")))


def _poles(r: Reader, value: object, key: str) -> tuple[complex, ...]:
    """An array of poles [1/s]: numbers, or strings such as ``"-300+200j"``, in the left
    half plane, complex ones with their conjugates."""
    expected = 'an array of poles in 1/s with negative real parts, such as [-100, "-300+200j"]'
    if not isinstance(value, list) or not value:
        raise r.error(key, f"got {type_words(value)}", expected)
    poles = []
    for i, p in enumerate(value):
        try:
            pole = complex(p.replace(" ", "")) if isinstance(p, str) else complex(p)
        except (TypeError, ValueError):
            raise r.error(f"{key}[{i}]", f"got {type_words(p)} {p!r}", expected) from None
        if isinstance(p, bool) or not (math.isfinite(pole.real) and math.isfinite(pole.imag)):
            raise r.error(f"{key}[{i}]", f"got {p!r}", expected)
        if not pole.real < 0.0:
            raise r.error(f"{key}[{i}]", f"{p!r} is not in the left half plane", expected)
        poles.append(pole)
    for i, pole in enumerate(poles):
        if pole.imag and not any(abs(q - pole.conjugate()) < 1e-9 * abs(pole) for q in poles):
            raise r.error(f"{key}[{i}]", f"{value[i]!r} has no conjugate in the array", expected)
    return tuple(poles)


def _saturation(r: Reader, data: object, u: str, u_unit: str) -> tuple[float, float]:
    """``control.saturation = {lower, upper}``: the actuator's range [u_unit]."""
    key = "control.saturation"
    t = r.table(data, key, ("lower", "upper"), ("lower", "upper"), what="a table {lower, upper}")
    lower, upper = (
        r.quantity(t[side], key_path(key, side), u_unit, what=f"a limit of {u} [{u_unit}]")
        for side in ("lower", "upper")
    )
    if not lower < upper:
        raise r.error(
            key_path(key, "upper"), f"{upper:g} is not above lower {lower:g}", "lower < upper"
        )
    return lower, upper


def _robustness(
    r: Reader, data: object, model: ModelInfo, variants: tuple[Variant, ...]
) -> tuple[ParameterChange, ...]:
    """``[control.robustness]``: parameter -> a relative change (``"+20 %"``, 0.2) or an
    array of them; each changed value inside the parameter's domain in every variant."""
    t = r.table(data, "control.robustness", None, what="a table of parameter changes")
    changes = []
    for name, value in t.items():
        key = key_path("control.robustness", name)
        if name not in model.parameters:
            hint = did_you_mean(name, model.parameters)
            expected = f"the name of a parameter of the model {model.name!r} to change"
            raise r.error(key, f"{name!r} is no parameter of the model{hint}", expected)
        values = value if isinstance(value, list) else [value]
        if not values:
            raise r.error(key, "got an empty array", 'a change such as "+20 %" or an array')
        for i, v in enumerate(values):
            where = f"{key}[{i}]" if isinstance(value, list) else key
            change = r.quantity(v, where, "1", what='a relative change such as "+20 %" or 0.2')
            for variant in variants:
                problem = model.parameters[name].domain_problem(
                    variant.parameters[name] * (1.0 + change)
                )
                if problem:
                    raise r.error(where, f"{problem} (variant {variant.name}, changed by {v!r})")
            changes.append(ParameterChange(name, change))
    return tuple(changes)
