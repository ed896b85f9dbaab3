"""Which cumulated energies [J] of a model are its input, its output and its losses.

A component that meters its energies (:mod:`backsim.library.energy`) declares which is
which with an :class:`EnergyFlows` in its attribute ``energy_flows``;
:func:`declared_flows` finds the declaration of a model, which its results carry
(``bs.simulate(model, ...).summary()`` then needs no arguments)::

    class Drive(Component):
        def __init__(self, name="drive"):
            ...
            self.energy_flows = EnergyFlows(
                energy_in="meter_in.E", energy_out="meter_out.E",
                losses={"friction": "meter_friction.E"},
            )
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from backsim.model.component import Component, ModelError
from backsim.model.model import Model

__all__ = ["EnergyFlows", "declared_flows"]


@dataclass(frozen=True)
class EnergyFlows:
    """Which cumulated energies [J] of a component are what: the energy drawn from the
    supply (``energy_in``), the energy delivered (``energy_out``, None: none is metered),
    the losses by kind (kind -> variable) and the energy sent back to the supply
    (``regenerated``, None: the drive cannot send any back, such as a valve). Names are
    relative to the component that declares them (its own variables: ``"E_in"``; a
    meter's: ``"meter_in.E"``).

    The balance they close is ``energy_in - regenerated = energy_out + losses``: with a
    regenerating drive, ``energy_in`` is the energy *drawn* (the integral of the positive
    part of the supply's power) and ``regenerated`` that of the negative part.

    A loss may also be an energy *stored* (kinetic, compression): its change over an
    interval counts, as for every entry. Raises ModelError for an empty name.
    """

    energy_in: str
    energy_out: str | None = None
    losses: Mapping[str, str] = field(default_factory=dict)
    regenerated: str | None = None

    def __post_init__(self) -> None:
        names = [("energy_in", self.energy_in)]
        if self.energy_out is not None:
            names.append(("energy_out", self.energy_out))
        if self.regenerated is not None:
            names.append(("regenerated", self.regenerated))
        names += [(f"losses[{kind!r}]", var) for kind, var in self.losses.items()]
        for key, name in names:
            if not isinstance(name, str) or not name.strip():
                raise ModelError(f"EnergyFlows: {key} must name an energy variable, got {name!r}")
        object.__setattr__(self, "losses", MappingProxyType(dict(self.losses)))

    def __reduce__(
        self,
    ) -> tuple[type, tuple[str, str | None, dict[str, str], str | None]]:
        # A mapping proxy does not pickle; results travel to and from worker processes.
        return (
            EnergyFlows,
            (self.energy_in, self.energy_out, dict(self.losses), self.regenerated),
        )

    def names(self) -> tuple[str, ...]:
        """Every variable named, input first, the energy regenerated last."""
        out = [self.energy_in, *([self.energy_out] if self.energy_out else [])]
        back = [self.regenerated] if self.regenerated else []
        return (*out, *self.losses.values(), *back)

    def under(self, path: str) -> EnergyFlows:
        """The same flows named from an enclosing component, for a component at
        ``path`` (``"drive"``: ``E_in`` becomes ``drive.E_in``)."""
        if not path:
            return self

        def full(name: str) -> str:
            return f"{path}.{name}"

        return EnergyFlows(
            full(self.energy_in),
            None if self.energy_out is None else full(self.energy_out),
            {kind: full(var) for kind, var in self.losses.items()},
            None if self.regenerated is None else full(self.regenerated),
        )


def declared_flows(model: Model) -> EnergyFlows | None:
    """The energy flows ``model`` declares: those of its system component
    (``energy_flows``), else those of the one sub-component that declares them (named
    from the system). None if none declares any, or several sub-components do."""
    own = _flows_of(model.system)
    if own is not None:
        return own
    found = [
        flows.under(c.path_or_name)
        for c in _descendants(model.system)
        if (flows := _flows_of(c)) is not None
    ]
    return found[0] if len(found) == 1 else None


def _flows_of(component: Component) -> EnergyFlows | None:
    flows = getattr(component, "energy_flows", None)
    return flows if isinstance(flows, EnergyFlows) else None


def _descendants(component: Component) -> Iterator[Component]:
    for child in component.children():
        yield child
        yield from _descendants(child)
