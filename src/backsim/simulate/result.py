"""Simulation results: every variable by its hierarchical name, as arrays and a table,
with the run's limit violations, energy summary and plots."""

from __future__ import annotations

import functools
import html
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from backsim.errors import did_you_mean
from backsim.model.energy import EnergyFlows
from backsim.simulate.energy import EnergyFlowError, EnergySummary, energy_summary
from backsim.simulate.errors import ResultError
from backsim.simulate.inputs import Amount, UnknownNameError, seconds
from backsim.simulate.limits import Bound, Violation, violations

__all__ = ["Result", "Extreme", "per_second_power"]

#: ``der(x)`` or ``der(x,k)``: the k-th time derivative of ``x``.
_DERIVATIVE = re.compile(r"^der\((?P<name>.+?)(?:,(?P<k>\d+))?\)$")
#: A unit that ends in ``/s`` or ``/s^n``.
_PER_SECOND = re.compile(r"^(?P<head>.+)/s(?:\^(?P<n>\d+))?$")


def per_second_power(unit: str, k: int) -> str:
    """``unit`` per ``s^k``, written the way units are written here: ``m`` per ``s^2``
    is ``m/s^2``, ``m/s`` per ``s`` is ``m/s^2`` (not ``m/s/s``), ``1`` per ``s`` is
    ``1/s``; per ``s^0`` it is ``unit``."""
    if k == 0:
        return unit
    if unit in ("", "1"):
        return "1/s" if k == 1 else f"1/s^{k}"
    m = _PER_SECOND.match(unit)
    if m and "/" not in m.group("head") and "(" not in unit:
        n = int(m.group("n") or 1) + k
        return f"{m.group('head')}/s^{n}"
    return f"{unit}/s" if k == 1 else f"{unit}/s^{k}"


@dataclass(frozen=True)
class Extreme:
    """Largest and smallest value of a variable over a run [its unit], with times [s].

    ``located``: True for a watched variable (the states, the freed inputs, a variable
    with a limit, one given to ``build(watch=...)``), whose extremes the integrator
    located between output points; False for any other, whose extremes are taken at
    output points only (they may miss a peak between them): add it to ``watch=`` to
    locate it.
    """

    variable: str
    max: float
    t_max: float
    min: float
    t_min: float
    located: bool = True

    def __repr__(self) -> str:
        how = (
            "located between output points"
            if self.located
            else "at output points only: add it to watch= to locate it"
        )
        return (
            f"Extreme({self.variable}: max {self.max:.6g} at t = {self.t_max:.6g} s, "
            f"min {self.min:.6g} at t = {self.t_min:.6g} s; {how})"
        )


@dataclass(frozen=True, eq=False, repr=False)
class Result(Mapping[str, np.ndarray]):
    """Time series of a simulation.

    ``result["cylinder.p_A"]`` is an array over ``result.time``; ``result.table`` a
    :class:`pandas.DataFrame` indexed by time. ``units`` maps names to unit strings.
    ``complete`` is False when the run stopped early (``message`` says why).

    ``time`` is the output grid, plus every source breakpoint and every event, each of
    those twice: the values just before and just after the jump. Extremes and limit
    crossings between output points are in :attr:`critical`; :meth:`extreme`,
    :meth:`dense`, :meth:`violations` and :meth:`plot` use them.

    :meth:`violations` lists the windows in which a variable lies beyond a limit (its
    declared min/max, or one given to ``build(limits=...)``); :meth:`summary` gives the
    energies in, out and lost, in total and per phase. ``repr(result)`` is one line
    (never the arrays); in a notebook the result shows as a small table.
    """

    time: np.ndarray
    #: Name -> array over ``time`` (use ``result[name]``).
    series: dict[str, np.ndarray]
    units: dict[str, str] = field(default_factory=dict)
    states: tuple[str, ...] = ()
    prescribed: tuple[str, ...] = ()
    parameters: dict[str, float] = field(default_factory=dict)
    complete: bool = True
    message: str = ""
    simulate_s: float = 0.0
    #: Events: (time [s], the switch that changed), in order.
    events: tuple[tuple[float, str], ...] = ()
    #: Diagnostics that did not stop the run (e.g. locally unstable zero dynamics).
    warnings: tuple[str, ...] = ()
    #: Watched variables (states, freed inputs, variables with limits) at the points the
    #: integrator located between output points: extremes, limit crossings, events
    #: (both sides) and restarts: name -> (times [s], values).
    critical: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    #: Work done: residual and Jacobian evaluations, restarts, roots located, and what
    #: the solver said (messages are kept here, never printed).
    stats: dict[str, object] = field(default_factory=dict)
    #: The name of the model's system component.
    model: str = ""
    #: The limits the run was checked against, resolved for its parameters: the
    #: model's min/max and ``build(limits=...)``, on the preferred name of each quantity.
    bounds: tuple[Bound, ...] = ()
    #: Which energies the model declares as drawn, delivered and lost (None: none).
    energy_flows: EnergyFlows | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.series[name]
        except KeyError:
            raise UnknownNameError(
                f"no variable {name!r} in the result{did_you_mean(name, self.series)}"
            ) from None

    def unit(self, name: str) -> str:
        """The unit of ``name``; a derivative ``der(x,k)`` has the unit of ``x`` per
        ``s^k`` (``der(v)`` of ``v`` in m/s: ``m/s^2``). Empty where none is known."""
        if name == "time":
            return "s"
        if name in self.units:
            return self.units[name]
        m = _DERIVATIVE.match(name)
        if not m or m.group("name") not in self.units:
            return ""
        return per_second_power(self.units[m.group("name")], int(m.group("k") or 1))

    @property
    def jumps(self) -> np.ndarray:
        """Per time point: ``"before"`` / ``"after"`` where ``time`` repeats (the values
        just before and just after a jump at a source breakpoint or an event), else
        ``""``. Files carry it as the column ``jump``."""
        side = np.full(len(self.time), "", dtype=object)
        twice = np.flatnonzero(np.diff(self.time) == 0.0)
        side[twice] = "before"
        side[twice + 1] = "after"
        return side

    def __iter__(self) -> Iterator[str]:
        return iter(self.series)

    def __len__(self) -> int:
        return len(self.series)

    @property
    def table(self):  # type: ignore[no-untyped-def]
        """All variables as a :class:`pandas.DataFrame` indexed by time [s]. A time that
        repeats holds the values just before and just after a jump (:attr:`jumps`)."""
        import pandas as pd

        df = pd.DataFrame(self.series, index=pd.Index(self.time, name="time"))
        return df

    def dense(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """``name`` at the output points and at every located point of the solution
        (extremes, limit crossings, events), in time order: what limit checks and peaks
        are read from, independent of the output step."""
        y = self[name]
        extra = self.critical.get(name)
        if extra is None or not len(extra[0]):
            return self.time, y
        t = np.concatenate([self.time, extra[0]])
        v = np.concatenate([y, extra[1]])
        order = np.argsort(t, kind="stable")
        return t[order], v[order]

    def extreme(self, name: str) -> Extreme:
        """Largest and smallest value of ``name`` over the run: located between output
        points for the watched variables (:attr:`critical`), at output points only for
        the others (``Extreme.located`` says which; ``build(watch=...)`` adds one)."""
        t, y = self.dense(name)
        if not len(y):
            raise ResultError(f"no values of {name!r} in the result")
        i, j = int(np.argmax(y)), int(np.argmin(y))
        located = name in self.critical
        return Extreme(name, float(y[i]), float(t[i]), float(y[j]), float(t[j]), located)

    def at(self, name: str, t: float) -> float:
        """Value of ``name`` at time ``t``, linearly interpolated."""
        return float(np.interp(t, self.time, self[name]))

    def integral(self, name: str, t0: float | None = None, t1: float | None = None) -> float:
        """Trapezoidal integral of ``name`` over [t0, t1] (for checks; meters integrate
        exactly with the model)."""
        t, y = self.time, self[name]
        mask = np.ones_like(t, dtype=bool)
        if t0 is not None:
            mask &= t >= t0
        if t1 is not None:
            mask &= t <= t1
        return float(np.trapezoid(y[mask], t[mask]))

    # -- limits and energies ------------------------------------------------------------
    def violations(
        self, phases: Mapping[str, tuple[Amount, Amount]] | None = None
    ) -> tuple[Violation, ...]:
        """Every window in which a variable lies beyond one of :attr:`bounds` (its
        declared min/max, or a limit given to ``build(limits=...)``), ordered by start
        time, read from the dense data, so between output points too: the algorithm the
        studies use (:func:`backsim.simulate.limits.find_violations`).

        ``phases``: named windows ``{name: (start, end)}`` (times in s or quantities);
        each violation then names those it overlaps.
        """
        if not phases:
            return self._violations
        return violations(self, self.bounds, self._windows(phases))

    @functools.cached_property
    def _violations(self) -> tuple[Violation, ...]:
        return violations(self, self.bounds)

    def summary(
        self,
        phases: Mapping[str, tuple[Amount, Amount]] | None = None,
        *,
        energy_in: str | None = None,
        energy_out: str | None = None,
        losses: Mapping[str, str] | None = None,
        regenerated: str | None = None,
    ) -> EnergySummary:
        """Energies drawn, delivered and lost [J], with the efficiency, over the whole
        run and per phase, and the limit violations, each naming its phases.

        Parameters
        ----------
        phases:
            Named windows ``{name: (start, end)}``, times in s or quantities
            (``("1.2 s", "1600 ms")``), start < end, within the run. A bound that is an
            output point is read exactly (give the bounds to ``build(output_times=...)``);
            one that is not is interpolated, and ``notes`` says so.
        energy_in, energy_out, losses, regenerated:
            Cumulated energy variables [J]: the energy drawn, the energy delivered, the
            losses by kind (kind -> variable) and the energy sent back to the supply
            (a regenerating drive: ``energy_in - regenerated = energy_out + losses``).
            Each one left out is the one the model declares
            (:class:`~backsim.model.energy.EnergyFlows` in a component's ``energy_flows``,
            such as the servo drives of :mod:`backsim.library`).

        Returns
        -------
        EnergySummary
            Frozen: ``.total``, ``.phases``, ``.violations``, ``to_frame()``,
            ``to_dict()``; its ``repr`` is a table.

        Raises
        ------
        EnergyFlowError
            No energy drawn is given or declared, or a name is not an energy of the run.
        ResultError
            ``phases`` is not a mapping of ``(start, end)`` pairs, or a phase is empty or
            outside the run (the message names it).
        """
        declared = self.energy_flows
        if energy_in is None and declared is None:
            raise EnergyFlowError(
                "summary: the model declares no energy flows, so say which variables are "
                "the energies: summary(energy_in=..., energy_out=..., losses={kind: ...}); "
                "or declare them on the model's component (energy_flows = "
                "EnergyFlows(...), backsim.model.energy)"
            )
        flows = EnergyFlows(
            energy_in or (declared.energy_in if declared else ""),
            energy_out if energy_out is not None else (declared.energy_out if declared else None),
            losses if losses is not None else (declared.losses if declared else {}),
            regenerated or (declared.regenerated if declared else None),
        )
        windows = self._windows(phases or {})
        return energy_summary(self, flows, windows, self.violations(windows))

    def _windows(self, phases: object) -> dict[str, tuple[float, float]]:
        """``phases`` with their start and end in seconds, checked as a case file's
        ``[phases]`` are: each ``(start, end)`` with start < end, within the run's
        interval; raises :class:`ResultError` naming the phase."""
        if not isinstance(phases, Mapping):
            raise ResultError(
                f"phases must be a mapping {{name: (start, end)}}, such as "
                f'{{"working": (0, "1.2 s")}}; got {phases!r}'
            )
        t = self.time
        a, b = (float(t[0]), float(t[-1])) if len(t) else (0.0, 0.0)
        interval = f"[{a:g}, {b:g}] s"
        eps = 1e-12 * max(1.0, abs(b))
        windows = {}
        for name, window in phases.items():
            if isinstance(window, (str, bytes)) or not isinstance(window, Sequence):
                window = (window,)
            if len(window) != 2:
                raise ResultError(f"phase {name!r}: give (start, end), got {window!r}")
            start = seconds(window[0], f"phase {name!r}: start")
            end = seconds(window[1], f"phase {name!r}: end")
            if start < a - eps:
                raise ResultError(f"phase {name!r}: start {start:g} s is before the run {interval}")
            if end > b + eps:
                raise ResultError(f"phase {name!r}: end {end:g} s is after the run {interval}")
            if not end > start:
                raise ResultError(
                    f"phase {name!r}: end {end:g} s is not after the start ({start:g} s)"
                )
            windows[str(name)] = (start, end)
        return windows

    # -- looking at it --------------------------------------------------------------------
    def plot(self, *names: str, title: str | None = None) -> Any:
        """A :class:`matplotlib.figure.Figure` of ``names`` over time, one axes each,
        from the dense data (so peaks between output points show), units in the labels.
        Without names: the states."""
        from backsim.simulate.plotting import plot_result

        return plot_result(self, names or self.states, title=title)

    def _overview(self) -> list[tuple[str, str]]:
        """(label, text) pairs shared by ``repr`` and the notebook table."""
        t = self.time
        n = len(self.violations())
        status = "complete" if self.complete else f"stopped early: {self.message}"
        if len(status) > 120:
            status = status[:117] + "..."
        return [
            ("model", repr(self.model) if self.model else "?"),
            (
                "variables",
                f"{_count(len(self.series), 'variable')} ({_count(len(self.states), 'state')})",
            ),
            ("time", f"t = {t[0]:g} .. {t[-1]:g} s" if len(t) else "no points"),
            ("points", _count(len(t), "point")),
            ("events", _count(len(self.events), "event")),
            ("limits", _count(n, "limit violation")),
            ("run", f"{status} in {self.simulate_s:.3g} s"),
        ]

    def __repr__(self) -> str:
        o = dict(self._overview())
        return (
            f"Result(model {o['model']}: {o['variables']}, {o['time']}, {o['points']}, "
            f"{o['events']}, {o['limits']}; {o['run']})"
        )

    def _repr_html_(self) -> str:
        rows = "".join(
            f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
            f"<td style='text-align:left'>{html.escape(v)}</td></tr>"
            for k, v in self._overview()
        )
        return f"<table><caption>backsim Result</caption>{rows}</table>"


def _count(n: int, noun: str) -> str:
    """``"1 point"``, ``"3 points"``."""
    return f"{n} {noun}{'' if n == 1 else 's'}"
