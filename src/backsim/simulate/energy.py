"""Energy balances of a run: energy drawn, delivered and lost by kind, in total and per phase.

The energies are the model's own cumulated energy variables [J] (states integrated with
the model, :mod:`backsim.library.energy`), so a balance is the *difference* of each one
between the bounds of an interval: it closes to the integrator's tolerance, not to a
quadrature error of the grid. A bound that is an output point (give the phase bounds to
``build(output_times=...)``) is read exactly; one that is not is interpolated linearly
between output points, and the summary says so in its :attr:`EnergySummary.notes`.
Which variable is the energy drawn, which the energy delivered and which the losses is an
:class:`~backsim.model.energy.EnergyFlows`: declared by the model, given by the caller
or, in a study, by the case file's ``[report]``.
"""

from __future__ import annotations

import html
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from backsim.errors import BacksimError, did_you_mean
from backsim.formatting import is_noise, scale_of
from backsim.model.energy import EnergyFlows, declared_flows
from backsim.simulate.limits import Phases, Violation
from backsim.units import UnitError, same_dimension

if TYPE_CHECKING:
    from backsim.simulate.result import Result

__all__ = [
    "EnergyBalance",
    "EnergyFlowError",
    "EnergySummary",
    "declared_flows",
    "energy_balance",
    "energy_summary",
    "is_output_point",
]


class EnergyFlowError(BacksimError, ValueError):
    """The energies of a summary are not known (the model declares none and none are
    given) or name variables that are not cumulated energies of the run."""


@dataclass(frozen=True)
class EnergyBalance:
    """Energies [J] over ``[start, end]`` [s]: drawn (``energy_in``), delivered
    (``energy_out``, None if none is metered), lost by kind (``losses``) and sent back
    to the supply (``regenerated``, None where the drive cannot send energy back)."""

    start: float
    end: float
    energy_in: float
    energy_out: float | None
    losses: Mapping[str, float]
    regenerated: float | None = None

    @property
    def net_energy_in(self) -> float:
        """``energy_in - regenerated`` [J]: what the supply gave, less what came back."""
        return self.energy_in - (self.regenerated or 0.0)

    @property
    def losses_total(self) -> float:
        """The sum of the losses [J]."""
        return float(sum(self.losses.values()))

    @property
    def unaccounted(self) -> float:
        """``energy_in - regenerated - energy_out - losses_total`` [J]: what the listed
        kinds miss."""
        return self.net_energy_in - (self.energy_out or 0.0) - self.losses_total

    @property
    def efficiency(self) -> float | None:
        """``energy_out / (energy_in - regenerated)`` [-], None where undefined."""
        if self.energy_out is None or not self.net_energy_in > 0.0:
            return None
        return self.energy_out / self.net_energy_in

    def to_dict(self) -> dict[str, object]:
        """Plain data, SI units in the keys."""
        return {
            "start_s": self.start,
            "end_s": self.end,
            "energy_in_J": self.energy_in,
            "energy_out_J": self.energy_out,
            "regenerated_J": self.regenerated,
            "net_energy_in_J": self.net_energy_in,
            "losses_J": dict(self.losses),
            "losses_total_J": self.losses_total,
            "unaccounted_J": self.unaccounted,
            "efficiency": self.efficiency,
        }

    def row(self) -> dict[str, object]:
        """One row of a table: :meth:`to_dict` with a column ``loss_KIND_J`` per loss."""
        data = self.to_dict()
        losses = data.pop("losses_J")
        assert isinstance(losses, dict)
        keys = ("start_s", "end_s", "energy_in_J", "regenerated_J", "net_energy_in_J")
        out = {k: data[k] for k in (*keys, "energy_out_J")}
        out.update({f"loss_{kind}_J": value for kind, value in losses.items()})
        out.update({k: data[k] for k in ("losses_total_J", "unaccounted_J", "efficiency")})
        return out


def _delta(result: Result, name: str, start: float, end: float) -> float:
    """Change of ``name`` over ``[start, end]``, linearly interpolated on the grid."""
    t, y = result.time, result[name]
    return float(np.interp(end, t, y) - np.interp(start, t, y))


def energy_balance(result: Result, flows: EnergyFlows, start: float, end: float) -> EnergyBalance:
    """The balance of ``flows`` in ``result`` over ``[start, end]`` [s]."""
    out, back = flows.energy_out, flows.regenerated
    return EnergyBalance(
        start=start,
        end=end,
        energy_in=_delta(result, flows.energy_in, start, end),
        energy_out=None if out is None else _delta(result, out, start, end),
        losses=MappingProxyType(
            {kind: _delta(result, var, start, end) for kind, var in flows.losses.items()}
        ),
        regenerated=None if back is None else _delta(result, back, start, end),
    )


@dataclass(frozen=True, eq=False)
class EnergySummary:
    """What a run did with energy: the balance over the whole run (``total``) and over
    each phase (name -> balance), and the limit violations, each naming its phases.

    ``notes``: what the reader should know about the numbers, such as a phase bound
    that is not an output point (its energies are then interpolated between output
    points, not read exactly).

    ``repr()`` is a small table (in a notebook an HTML table); :meth:`to_frame` a
    :class:`pandas.DataFrame` with one row per interval; :meth:`to_dict` plain data (SI
    units in the keys).
    """

    total: EnergyBalance
    phases: Mapping[str, EnergyBalance] = field(default_factory=dict)
    violations: tuple[Violation, ...] = ()
    flows: EnergyFlows | None = None
    notes: tuple[str, ...] = ()

    def __iter__(self) -> Iterator[tuple[str, EnergyBalance]]:
        """``("total", balance)``, then each phase's."""
        yield "total", self.total
        yield from self.phases.items()

    def to_dict(self) -> dict[str, object]:
        return {
            "total": self.total.to_dict(),
            "phases": {name: b.to_dict() for name, b in self.phases.items()},
            "violations": [v.to_dict() for v in self.violations],
            "notes": list(self.notes),
        }

    def to_frame(self) -> Any:
        """One row per interval (``total``, then the phases), columns as
        :meth:`EnergyBalance.row`."""
        import pandas as pd

        rows = dict(self)
        frame = pd.DataFrame([b.row() for b in rows.values()], index=list(rows))
        frame.index.name = "interval"
        return frame

    def _table(self) -> list[list[str]]:
        """The rows of :meth:`__repr__` and :meth:`_repr_html_`: a head, then one row
        per quantity (label, then one cell per interval)."""
        columns = dict(self)
        kinds = list(self.total.losses)
        rows: list[tuple[str, list[float | None], str]] = [
            ("energy in [J]", [b.energy_in for b in columns.values()], "{:.6g}"),
        ]
        if self.total.regenerated is not None:
            rows.append(("regenerated [J]", [b.regenerated for b in columns.values()], "{:.6g}"))
            rows.append(
                ("net energy in [J]", [b.net_energy_in for b in columns.values()], "{:.6g}")
            )
        if self.total.energy_out is not None:
            rows.append(("energy out [J]", [b.energy_out for b in columns.values()], "{:.6g}"))
        rows += [
            (f"loss: {k} [J]", [b.losses.get(k) for b in columns.values()], "{:.6g}") for k in kinds
        ]
        if kinds:
            rows.append(("losses, total [J]", [b.losses_total for b in columns.values()], "{:.6g}"))
            rows.append(("unaccounted [J]", [b.unaccounted for b in columns.values()], "{:.3g}"))
        if self.total.energy_out is not None:
            eff = [None if b.efficiency is None else 100 * b.efficiency for b in columns.values()]
            rows.append(("efficiency [%]", eff, "{:.4g}"))
        head = [""] + [f"{name} ({b.start:g}-{b.end:g} s)" for name, b in columns.items()]
        # Round-off against the energy drawn (or against 100 %) is shown as 0, not as
        # -4.3e-10 J or -1.2e-11 % (backsim.formatting.is_noise).
        energy_scale = scale_of(v for _, values, _ in rows[:1] for v in values)

        def shown(label: str, v: float | None, fmt: str) -> str:
            if v is None:
                return "-"
            scale = 100.0 if label.startswith("efficiency") else energy_scale
            return fmt.format(0.0 if is_noise(v, scale) else v)

        body = [[label, *(shown(label, v, fmt) for v in values)] for label, values, fmt in rows]
        return [head, *body]

    def _violations_line(self) -> str:
        n = len(self.violations)
        return f"{n} limit violation{'s' if n != 1 else ''}" + (":" if n else "")

    def __repr__(self) -> str:
        table = self._table()
        widths = [max(len(r[i]) for r in table) for i in range(len(table[0]))]
        lines = ["EnergySummary"]
        for r in table:
            cells = [r[0].ljust(widths[0])] + [c.rjust(w) for c, w in zip(r[1:], widths[1:])]
            lines.append("  " + "  ".join(cells).rstrip())
        lines.append(f"  {self._violations_line()}")
        lines += [f"    {v.describe()}" for v in self.violations]
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        """The table of :meth:`__repr__` as HTML, for notebooks."""
        head, *body = self._table()
        esc = html.escape

        def row(cells: list[str], tag: str) -> str:
            first = f"<{tag} style='text-align:left'>{esc(cells[0])}</{tag}>"
            rest = "".join(f"<{tag} style='text-align:right'>{esc(c)}</{tag}>" for c in cells[1:])
            return f"<tr>{first}{rest}</tr>"

        rows = row(head, "th") + "".join(row(r, "td") for r in body)
        items = [esc(v.describe()) for v in self.violations]
        items += [f"note: {esc(n)}" for n in self.notes]
        extra = "".join(f"<li>{i}</li>" for i in items)
        return (
            f"<table><caption>backsim EnergySummary</caption>{rows}</table>"
            f"<p>{esc(self._violations_line())}</p>" + (f"<ul>{extra}</ul>" if extra else "")
        )


def energy_summary(
    result: Result,
    flows: EnergyFlows,
    phases: Phases | None = None,
    violations: tuple[Violation, ...] = (),
) -> EnergySummary:
    """The balances of ``flows`` in ``result``: over the whole run (its first to its last
    time) and over each of ``phases`` (name -> (start, end) [s]).

    Raises
    ------
    EnergyFlowError
        A variable of ``flows`` is not in the result or not an energy (J).
    """
    for name in flows.names():
        if name not in result:
            raise EnergyFlowError(
                f"summary: the energy {name!r} is not a variable of the run"
                + did_you_mean(name, result)
            )
        unit = result.units.get(name, "")
        try:
            energy = same_dimension(unit, "J")
        except UnitError:
            energy = False
        if not energy:
            raise EnergyFlowError(
                f"summary: {name} is in {unit or '1'}, not an energy: name a cumulated "
                "energy variable (in J), such as an EnergyMeter's E"
            )
    t = result.time
    if not len(t):
        raise EnergyFlowError("summary: the run recorded no points")
    total = energy_balance(result, flows, float(t[0]), float(t[-1]))
    by_phase = {
        name: energy_balance(result, flows, start, end)
        for name, (start, end) in (phases or {}).items()
    }
    notes = tuple(
        f"phase {name!r}: its {side} {bound:g} s is not an output point, so the energies "
        "there are interpolated between output points; give the phase bounds to "
        "build(output_times=...) to read them exactly"
        for name, (start, end) in (phases or {}).items()
        for side, bound in (("start", start), ("end", end))
        if not is_output_point(t, bound)
    )
    return EnergySummary(total, MappingProxyType(by_phase), violations, flows, notes)


def is_output_point(time: np.ndarray, t: float) -> bool:
    """Whether ``t`` [s] is one of the output times ``time`` (to round-off)."""
    return bool(len(time)) and bool(np.min(np.abs(time - t)) <= 1e-12 * max(1.0, abs(t)))
