"""Controller blocks: PID, actuator saturation, state feedback, feedforward, measurement filters.

Signal components for the forward stage (issue 13): the physical model of a sizing study,
run forward with its inputs driven by a controller. Inputs and outputs are signal
variables, joined with ``connect()`` to sensors, sources and the plant's inputs, as the
blocks of :mod:`backsim.library.blocks`.

Units. Every variable and parameter declares one. A block is told the units of the
signals it reads and writes (``error_unit``, ``output_unit``, ``state_units``, ``unit``)
and derives its gains' units from them (:func:`gain_unit`): a PID from a position error
in m to a valve opening in 1 has ``k_p`` in 1/m, ``k_i`` in 1/(m.s) and ``k_d`` in s/m,
so the units check of the build refuses a controller wired to a signal of another
dimension, naming the connection.

Limits (:class:`Saturation`, the output limits of :class:`PID`) are written with
``min``/``max``, which the compiler locks into modes: the simulator stops where the
signal crosses a limit (an event) and clips exactly; nothing is smoothed.

Parameters are given as numbers in the declared unit, as quantities (``T_f="5 ms"``,
``k_p="2 %/mm"``), or as a :class:`~backsim.model.variables.Parameter` of an enclosing
component, shared as in :mod:`backsim.library.mechanics`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from backsim.library.blocks import Source
from backsim.library.mechanics import ParameterLike, shared_parameter
from backsim.library.signals import Spline
from backsim.model.arguments import check_real
from backsim.model.component import Component
from backsim.model.errors import ModelError
from backsim.model.expr import Expr, ExprLike, as_sx
from backsim.model.functions import max as upper_of
from backsim.model.functions import min as lower_of
from backsim.model.variables import POSITIVE, Domain, Parameter, Variable, der
from backsim.units import UnitError, parse_unit

__all__ = [
    "FirstOrderLowPass",
    "Feedforward",
    "PID",
    "SampledResult",
    "Saturation",
    "SecondOrderLowPass",
    "StateFeedback",
    "gain_unit",
    "saturate",
]

#: Modelica's ``LimPID.Nd``: the default derivative filter is T_f = T_d / N_D.
N_D = 10.0


# -- units and parameters ------------------------------------------------------------------


def gain_unit(output_unit: str, input_unit: str, per_second: int = 0) -> str:
    """The unit of a gain from a signal in ``input_unit`` to one in ``output_unit``,
    times s^``per_second``: ``gain_unit("1", "m")`` is ``"1/m"`` (a proportional gain),
    ``gain_unit("1", "m", -1)`` is ``"1/m/s"`` (integral), ``gain_unit("1", "m", 1)``
    is ``"s/m"`` (derivative), ``gain_unit("1", "1")`` is ``"1"``.

    Raises
    ------
    ModelError
        A unit that cannot be read (:func:`backsim.units.parse_unit`).
    """
    try:
        unit = parse_unit(output_unit) / parse_unit(input_unit) * parse_unit("s") ** per_second
    except UnitError as err:
        raise ModelError(f"gain unit from {input_unit!r} to {output_unit!r}: {err}") from None
    return f"{unit:~C}".replace("**", "^") or "1"  # pint's compact form: N*s^2/m


def _unit(block: str, argument: str, unit: str) -> str:
    """``unit`` if backsim can read it, else a ModelError naming the block's argument.
    An empty unit (not checked) is refused: a controller's signals have units."""
    if not isinstance(unit, str) or not unit.strip():
        raise ModelError(f'{block}: {argument} must be a unit string ("1" for a pure number)')
    try:
        parse_unit(unit)
    except UnitError as err:
        raise ModelError(f"{block}: {argument}: {err}") from None
    return unit.strip()


def _parameter(
    block: Component,
    name: str,
    value: ParameterLike | str,
    unit: str,
    description: str,
    domain: Domain | None = None,
) -> Parameter:
    """A parameter of ``block``: a number in ``unit``, a quantity (``"5 ms"``), or a
    shared :class:`Parameter` of an enclosing component."""
    if isinstance(value, Parameter):
        return shared_parameter(block, name, value, unit=unit, domain=domain)
    number = check_real(name, value, unit=unit, block=f"{type(block).__name__} {block.name!r}")
    return shared_parameter(block, name, number, unit=unit, description=description, domain=domain)


def saturate(value: ExprLike, lower: ExprLike | None, upper: ExprLike | None) -> Expr:
    """``min(max(value, lower), upper)``; a limit that is None is left out.

    ``min`` and ``max`` are locked into modes by the compiler, so the clipping is exact
    and the simulator locates every time the value crosses a limit (an event).
    """
    out = Expr(as_sx(value))
    if lower is not None:
        out = upper_of(out, lower)
    if upper is not None:
        out = lower_of(out, upper)
    return out


def _limits(
    block: Component,
    u_max: ParameterLike | str | None,
    u_min: ParameterLike | str | None,
    unit: str,
) -> tuple[Parameter | None, Parameter | None]:
    """``(u_min, u_max)`` parameters [unit]: none without ``u_max``; ``u_min`` defaults
    to ``-u_max`` (a valve at +-100 %); ``u_min < u_max`` is required."""
    if u_max is None:
        if u_min is not None:
            raise ModelError(f"{block.path_or_name}: u_min needs u_max (the upper limit)")
        return None, None
    upper = _parameter(block, "u_max", u_max, unit, "upper output limit")
    lower_value = -upper.value if u_min is None else u_min
    lower = _parameter(block, "u_min", lower_value, unit, "lower output limit")
    if not lower.value < upper.value:
        raise ModelError(
            f"{block.path_or_name}: the limits must satisfy u_min < u_max; got u_min = "
            f"{lower.value:g} {unit}, u_max = {upper.value:g} {unit}"
        )
    return lower, upper


# -- actuator limit ------------------------------------------------------------------------


class Saturation(Component):
    """Actuator limit ``y = min(max(u, u_min), u_max)`` (Modelica ``Blocks.Nonlinear.Limiter``).

    ``u_max`` [unit] and ``u_min`` [unit] (default ``-u_max``: a valve at +-100 % is
    ``Saturation("limit", 1.0)``), ``u_min < u_max``. Event-based, not smooth: the
    output is clipped exactly, and each time the input crosses a limit is an event of
    the run (``result.events``).
    """

    def __init__(
        self,
        name: str,
        u_max: ParameterLike | str,
        u_min: ParameterLike | str | None = None,
        *,
        unit: str = "1",
        nominal: float = 1.0,
    ):
        super().__init__(name, "actuator saturation")
        unit = _unit(f"Saturation {name!r}", "unit", unit)
        self.u_min, self.u_max = _limits(self, u_max, u_min, unit)
        self.u = self.input("u", unit=unit, nominal=nominal, description="demanded value")
        self.y = self.output("y", unit=unit, nominal=nominal, description="limited value")
        self.equations((self.y == saturate(self.u, self.u_min, self.u_max)).named("actuator limit"))


# -- PID -----------------------------------------------------------------------------------


class PID(Component):
    """PID controller with a filtered derivative, output limits and back-calculation
    anti-windup (Astrom & Hagglund, *Advanced PID Control*, ISA 2006, ch. 3).

    Inputs ``u_s`` (setpoint) and ``u_m`` (measurement) [error_unit], output ``y``
    [output_unit]. Equations, in parallel form::

        e = u_s - u_m                                  control error      [error_unit]
        P = k_p*e                                      proportional part  [output_unit]
        der(I) = k_i*e + (y - v)/T_t                   integral part      [output_unit]
        T_f*der(x_d) = e - x_d,  D = k_d*(e - x_d)/T_f derivative part    [output_unit]
        v = P + I + D (+ u_ff)                         before the limits  [output_unit]
        y = min(max(v, u_min), u_max)                  the output         [output_unit]

    so that ``Y(s) = (k_p + k_i/s + k_d*s/(T_f*s + 1)) E(s)`` while ``y`` is inside its
    limits. The parts are optional: ``k_i=None`` leaves out ``I`` (no integrator state),
    ``k_d=None`` leaves out ``D``, ``u_max=None`` the limits. ``feedforward=True`` adds
    the input ``u_ff`` [output_unit] before the limits (the input a backward run
    computed, :class:`Feedforward`): the feedback then corrects only what it misses, and
    the limits and the anti-windup act on the total.

    Anti-windup is back-calculation, not conditional integration: while the output is
    held at a limit, ``(y - v)/T_t`` drives the integrator back so that ``v`` tracks the
    limit with the time constant ``T_t`` [s]; it is zero inside the limits. For a
    constant error ``e`` during saturation at ``u_max`` the integrator settles at
    ``I = u_max - k_p*e + k_i*T_t*e`` instead of growing without bound.

    Parameters
    ----------
    k_p, k_i, k_d
        Gains in output_unit/error_unit, times 1/s for ``k_i`` and s for ``k_d``
        (:func:`gain_unit`); numbers, quantities or shared parameters.
    T_f
        Derivative filter time constant [s] > 0; default ``T_d/N_D`` with
        ``T_d = k_d/k_p`` and ``N_D = 10`` (Modelica ``LimPID``).
    u_max, u_min
        Output limits [output_unit]; ``u_min`` defaults to ``-u_max``.
    T_t
        Tracking time constant [s] > 0 of the anti-windup; default ``sqrt(T_i*T_d)``,
        or ``T_i`` without derivative, with ``T_i = k_p/k_i`` (Astrom and Hagglund's
        rule). ``math.inf`` turns the anti-windup off (the integrator winds up), for
        comparison.
    error_unit, output_unit
        Units of the error (and of ``u_s``, ``u_m``) and of the output.
    feedforward
        Whether the block has the feedforward input ``u_ff``.
    I_start
        Initial value of the integral part [output_unit], fixed; None leaves it to the
        initialization (a steady state).
    error_nominal, output_nominal
        Typical magnitudes of the error and of the output (solver scaling).

    Raises
    ------
    ModelError
        A unit that cannot be read, a limit or time constant out of range, a default
        that cannot be formed (``T_f`` or ``T_t`` with ``k_p = 0``), or ``T_t`` where
        there is nothing to track (no integral part or no limits).
    """

    def __init__(
        self,
        name: str,
        k_p: ParameterLike | str = 1.0,
        k_i: ParameterLike | str | None = None,
        k_d: ParameterLike | str | None = None,
        *,
        T_f: ParameterLike | str | None = None,
        u_max: ParameterLike | str | None = None,
        u_min: ParameterLike | str | None = None,
        T_t: ParameterLike | str | None = None,
        error_unit: str = "1",
        output_unit: str = "1",
        feedforward: bool = False,
        I_start: float | None = 0.0,
        error_nominal: float = 1.0,
        output_nominal: float = 1.0,
    ):
        super().__init__(name, "PID controller")
        block = f"PID {name!r}"
        err = _unit(block, "error_unit", error_unit)
        out = _unit(block, "output_unit", output_unit)
        self.k_p = _parameter(self, "k_p", k_p, gain_unit(out, err), "proportional gain")
        self.u_s = self.input("u_s", unit=err, nominal=error_nominal, description="setpoint")
        self.u_m = self.input("u_m", unit=err, nominal=error_nominal, description="measurement")
        self.y = self.output("y", unit=out, nominal=output_nominal, description="output")
        self.e = self.variable("e", unit=err, nominal=error_nominal, description="control error")
        self.P = self.variable("P", unit=out, nominal=output_nominal, description="P part")
        self.v = self.variable(
            "v", unit=out, nominal=output_nominal, description="output before the limits"
        )
        self.u_min, self.u_max = _limits(self, u_max, u_min, out)
        self.equations(
            (self.e == self.u_s - self.u_m).named("control error"),
            (self.P == self.k_p * self.e).named("proportional part"),
            (self.y == saturate(self.v, self.u_min, self.u_max)).named("output limits"),
        )
        parts: list[Expr] = [self.P]
        self.u_ff: Variable | None = None
        if feedforward:
            self.u_ff = self.input(
                "u_ff", unit=out, nominal=output_nominal, description="feedforward"
            )
            parts.append(self.u_ff)
        self.k_d: Parameter | None = None
        self.T_f: Parameter | None = None
        self.D: Variable | None = None
        if k_d is not None:
            parts.append(self._derivative(k_d, T_f, err, out, error_nominal, output_nominal))
        elif T_f is not None:
            raise ModelError(f"{block}: T_f (derivative filter) needs k_d (derivative gain)")
        self.k_i: Parameter | None = None
        self.T_t: Parameter | None = None
        self.I: Variable | None = None
        if k_i is not None:
            parts.append(self._integral(k_i, T_t, I_start, err, out, output_nominal))
        elif T_t is not None:
            raise ModelError(f"{block}: T_t (anti-windup) needs k_i (integral gain)")
        self.equations((self.v == sum(parts[1:], parts[0])).named("sum of the parts"))

    def _derivative(
        self,
        k_d: ParameterLike | str,
        T_f: ParameterLike | str | None,
        err: str,
        out: str,
        error_nominal: float,
        output_nominal: float,
    ) -> Variable:
        """Declare ``k_d``, ``T_f``, the filter state ``x_d`` and ``D``; return ``D``."""
        self.k_d = _parameter(self, "k_d", k_d, gain_unit(out, err, 1), "derivative gain")
        if T_f is None:
            T_d = self.k_d.value / self.k_p.value if self.k_p.value else 0.0
            if not T_d > 0.0:
                raise ModelError(
                    f"{self.path_or_name}: give T_f (derivative filter time constant, s): "
                    f"the default T_d/{N_D:g} with T_d = k_d/k_p needs k_d/k_p > 0"
                )
            T_f = T_d / N_D
        self.T_f = _parameter(self, "T_f", T_f, "s", "derivative filter time constant", POSITIVE)
        x_d = self.variable("x_d", unit=err, nominal=error_nominal, description="filtered error")
        self.D = self.variable("D", unit=out, nominal=output_nominal, description="D part")
        self.equations(
            (self.T_f * der(x_d) == self.e - x_d).named("derivative filter"),
            (self.D == self.k_d * (self.e - x_d) / self.T_f).named("derivative part"),
        )
        return self.D

    def _integral(
        self,
        k_i: ParameterLike | str,
        T_t: ParameterLike | str | None,
        I_start: float | None,
        err: str,
        out: str,
        output_nominal: float,
    ) -> Variable:
        """Declare ``k_i``, ``T_t`` (with limits) and the integral part ``I``; return it."""
        self.k_i = _parameter(self, "k_i", k_i, gain_unit(out, err, -1), "integral gain")
        self.I = self.variable(
            "I",
            unit=out,
            nominal=output_nominal,
            start=0.0 if I_start is None else I_start,
            fixed=I_start is not None,
            description="I part",
        )
        rate: Expr = self.k_i * self.e
        limited = self.u_max is not None
        if not limited and T_t is not None:
            raise ModelError(f"{self.path_or_name}: T_t (anti-windup) needs output limits")
        if limited and not (isinstance(T_t, (int, float)) and math.isinf(T_t) and T_t > 0):
            self.T_t = _parameter(
                self, "T_t", self._tracking(T_t), "s", "anti-windup tracking time", POSITIVE
            )
            rate = rate + (self.y - self.v) / self.T_t
        self.equations((der(self.I) == rate).named("integral part with anti-windup"))
        return self.I

    def _tracking(self, T_t: ParameterLike | str | None) -> ParameterLike | str:
        """``T_t`` as given, or Astrom and Hagglund's rule (see the class docstring)."""
        if T_t is not None:
            return T_t
        assert self.k_i is not None
        T_i = self.k_p.value / self.k_i.value if self.k_i.value else 0.0
        if not T_i > 0.0:
            raise ModelError(
                f"{self.path_or_name}: give T_t (anti-windup tracking time constant, s): "
                "the default needs T_i = k_p/k_i > 0"
            )
        T_d = self.k_d.value / self.k_p.value if self.k_d is not None else 0.0
        return math.sqrt(T_i * T_d) if T_d > 0.0 else T_i


# -- state feedback ------------------------------------------------------------------------


def _units(block: str, argument: str, units: str | Sequence[str], count: int) -> tuple[str, ...]:
    """``count`` unit strings: one for all, or one per signal."""
    given = [units] * count if isinstance(units, str) else list(units)
    if len(given) != count:
        raise ModelError(f"{block}: {argument} must be one unit or {count}; got {len(given)}")
    return tuple(_unit(block, f"{argument}[{i}]", u) for i, u in enumerate(given))


def _matrix(block: str, argument: str, value: object, rows: int | None = None) -> np.ndarray:
    """``value`` as a 2-D array of finite floats (a 1-D one is one row)."""
    try:
        m = np.array(value, dtype=float, ndmin=2)
    except (TypeError, ValueError):
        raise ModelError(
            f"{block}: {argument} must be a matrix of numbers; got {value!r}"
        ) from None
    if m.ndim != 2 or m.size == 0 or not np.all(np.isfinite(m)):
        raise ModelError(f"{block}: {argument} must be a non-empty matrix of finite numbers")
    if rows is not None and m.shape[0] != rows:
        raise ModelError(f"{block}: {argument} must have {rows} row(s), one per output")
    return m


class StateFeedback(Component):
    """Linear state feedback ``u = -K x + N r`` over vectors of signals.

    Inputs ``x1 ... xn`` (the states, [state_units]) and, with a reference gain,
    ``r1 ... rp`` ([reference_units]); outputs ``u1 ... um`` ([output_units]). Equations,
    for each output ``i``::

        u_i = -sum_j K_i_j*x_j + sum_l N_i_l*r_l

    ``K`` is an m x n matrix (a sequence of n numbers for one output), such as
    ``control.place(A, B, poles)`` or ``control.lqr(A, B, Q, R)[0]`` return; each entry
    is a parameter ``K_i_j`` (1-based) in output_unit_i/state_unit_j. ``N`` (None: no
    reference input) is a number (N times the identity, p = m) or an m x p matrix,
    parameters ``N_i_l`` in output_unit_i/reference_unit_l. ``x``, ``u`` and ``r`` are
    the lists of the input and output variables.
    """

    def __init__(
        self,
        name: str,
        K: Sequence[float] | Sequence[Sequence[float]] | np.ndarray,
        *,
        N: float | Sequence[Sequence[float]] | np.ndarray | None = None,
        state_units: str | Sequence[str] = "1",
        output_units: str | Sequence[str] = "1",
        reference_units: str | Sequence[str] = "1",
        nominal: float = 1.0,
    ):
        super().__init__(name, "state feedback")
        block = f"StateFeedback {name!r}"
        gains = _matrix(block, "K", K)
        m, n = gains.shape
        if N is None:
            refs = np.zeros((m, 0))
        elif isinstance(N, (int, float)):
            refs = np.eye(m) * check_real("N", N, block=block)
        else:
            refs = _matrix(block, "N", N, rows=m)
        p = refs.shape[1]
        x_units = _units(block, "state_units", state_units, n)
        u_units = _units(block, "output_units", output_units, m)
        r_units = _units(block, "reference_units", reference_units, p)
        self.x = [self.input(f"x{j + 1}", unit=x_units[j], nominal=nominal) for j in range(n)]
        self.r = [self.input(f"r{k + 1}", unit=r_units[k], nominal=nominal) for k in range(p)]
        self.u = [self.output(f"u{i + 1}", unit=u_units[i], nominal=nominal) for i in range(m)]
        for i, u_i in enumerate(self.u):
            law: Expr = Expr(as_sx(0.0))
            for j, x_j in enumerate(self.x):
                law = law - self._gain(f"K_{i + 1}_{j + 1}", gains[i, j], u_i, x_j) * x_j
            for k, r_k in enumerate(self.r):
                law = law + self._gain(f"N_{i + 1}_{k + 1}", refs[i, k], u_i, r_k) * r_k
            self.equations((u_i == law).named(f"state feedback {u_i.name}"))

    def _gain(self, name: str, value: float, output: Variable, source: Variable) -> Parameter:
        """The gain ``name`` from ``source`` to ``output``, in output unit/source unit."""
        return self.parameter(
            name,
            float(value),
            unit=gain_unit(output.unit, source.unit),
            description=f"gain from {source.name} to {output.name}",
        )


# -- feedforward ---------------------------------------------------------------------------


class SampledResult(Protocol):
    """What :class:`Feedforward` reads of a run (:class:`backsim.Result` has it): the
    output times, each variable's samples by name (``der(x)``, ``der(x,2)``: its
    derivatives) and its unit."""

    @property
    def time(self) -> np.ndarray: ...

    def __getitem__(self, name: str) -> np.ndarray: ...

    def __contains__(self, name: object) -> bool: ...

    def unit(self, name: str) -> str: ...


class Feedforward(Source):
    """Output ``y``: a variable of a run, most often the input a backward run computed
    (the "perfect control" of the sizing study), replayed as an exact spline.

    ``y(t)`` is :meth:`Spline.from_result <backsim.library.signals.Spline.from_result>`
    of ``variable``. *Exact* means: the spline passes through every sample of the result
    and, where the result carries them (``der(u)``, ``der(u,2)``, ... as a backward run
    records for the variables it differentiates), takes their derivatives too (Hermite
    interpolation, error O(h^(2m+2)) for m derivatives, O(h^4) from the values alone);
    each jump of the result (a time recorded twice: a source breakpoint or an event) is
    a breakpoint of the signal, so the forward run restarts there as the backward run
    did. Before the first sample and after the last the output holds the end values.

    ``unit`` defaults to the unit the result declares for ``variable``; a result that
    declares none needs ``unit`` ("1" for a pure number).
    """

    def __init__(self, name: str, result: SampledResult, variable: str, *, unit: str | None = None):
        block = f"Feedforward {name!r}"
        samples = np.asarray(result[variable], dtype=float)  # a misspelled name: say so
        declared = result.unit(variable) if unit is None else unit
        if not declared.strip():
            raise ModelError(
                f"{block}: the result declares no unit for {variable!r}; give unit= "
                '("1" for a pure number)'
            )
        nominal = float(np.max(np.abs(samples))) if samples.size else 0.0
        super().__init__(
            name,
            Spline.from_result(result, variable),
            unit=_unit(block, "unit", declared),
            nominal=nominal if nominal > 0.0 else 1.0,
        )


# -- measurement filters -------------------------------------------------------------------


def _filter_ports(
    block: Component, unit: str, nominal: float, y_start: float | None
) -> tuple[Variable, Variable]:
    """The input ``u`` and output ``y`` [unit] of a measurement filter; ``y_start``
    fixes the output's initial value (None: the initialization decides, a steady state
    ``y = u``)."""
    unit = _unit(f"{type(block).__name__} {block.name!r}", "unit", unit)
    u = block.input("u", unit=unit, nominal=nominal, description="measured signal")
    y = block.output(
        "y",
        unit=unit,
        nominal=nominal,
        start=0.0 if y_start is None else y_start,
        fixed=y_start is not None,
        description="filtered signal",
    )
    return u, y


class FirstOrderLowPass(Component):
    """First-order low-pass on a measured signal (Modelica ``Blocks.Continuous.FirstOrder``
    with k = 1)::

        T*der(y) + y = u          H(s) = 1/(T*s + 1)

    ``T`` [s] > 0 the time constant (cut-off 1/(2*pi*T) Hz); ``u`` and ``y`` in ``unit``.
    A unit step of ``u`` at t0 from y = 0 gives ``y = 1 - exp(-(t - t0)/T)``.
    """

    def __init__(
        self,
        name: str,
        T: ParameterLike | str,
        *,
        unit: str = "1",
        nominal: float = 1.0,
        y_start: float | None = None,
    ):
        super().__init__(name, "first-order low-pass")
        self.T = _parameter(self, "T", T, "s", "time constant", POSITIVE)
        self.u, self.y = _filter_ports(self, unit, nominal, y_start)
        self.equations((self.T * der(self.y) + self.y == self.u).named("first-order low-pass"))


class SecondOrderLowPass(Component):
    """Second-order low-pass on a measured signal (Modelica ``Blocks.Continuous.SecondOrder``
    with k = 1)::

        der(y, 2) + 2*zeta*w*der(y) + w^2*y = w^2*u       H(s) = w^2/(s^2 + 2*zeta*w*s + w^2)

    ``w`` [rad/s] > 0 the natural angular frequency, ``zeta`` [1] > 0 the damping ratio
    (1: critical damping, no overshoot; 1/sqrt(2): Butterworth). ``dy`` [unit/s] is the
    output's rate, a state with ``y``. For ``zeta < 1`` a unit step at t0 from rest gives
    ``y = 1 - exp(-zeta*w*s)*(cos(w_d*s) + zeta*w/w_d*sin(w_d*s))``, ``s = t - t0``,
    ``w_d = w*sqrt(1 - zeta^2)``.
    """

    def __init__(
        self,
        name: str,
        w: ParameterLike | str,
        zeta: ParameterLike | str = 1.0,
        *,
        unit: str = "1",
        nominal: float = 1.0,
        y_start: float | None = None,
    ):
        super().__init__(name, "second-order low-pass")
        self.w = _parameter(self, "w", w, "rad/s", "natural angular frequency", POSITIVE)
        self.zeta = _parameter(self, "zeta", zeta, "1", "damping ratio", POSITIVE)
        self.u, self.y = _filter_ports(self, unit, nominal, y_start)
        self.dy = self.variable(
            "dy",
            unit=gain_unit(self.y.unit, "s"),
            nominal=nominal,
            fixed=y_start is not None,
            description="rate of the filtered signal",
        )
        w2 = self.w * self.w
        self.equations(
            (der(self.y) == self.dy).named("rate"),
            (der(self.dy) == w2 * (self.u - self.y) - 2 * self.zeta * self.w * self.dy).named(
                "second-order low-pass"
            ),
        )
