"""A simulation model: a system of components plus the signals that drive it.

The same system simulates forward (its inputs prescribed) and backward (outputs prescribed,
inputs freed)::

    forward = Model(drive).prescribe("valve.u", command).prescribe("load.f", load)
    backward = forward.free("valve.u").prescribe("cylinder.x_p", duty_cycle)

Counting decides the rest: every prescribed variable removes one unknown, so each
prescribed output needs one freed input, and the build says which side has too many.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from backsim.model.component import Component, ModelError
from backsim.model.signal import Signal
from backsim.model.variables import Variable

__all__ = ["Model"]


@dataclass(frozen=True)
class Model:
    """A system plus prescriptions (variable -> known signal). Immutable."""

    system: Component
    prescriptions: tuple[tuple[Variable, Signal], ...] = ()

    def prescribe(self, variable: Variable | str, signal: Signal) -> Model:
        """A new model in which ``variable`` follows the known ``signal``."""
        var = self.variable(variable)
        if not isinstance(signal, Signal):
            raise ModelError(
                f"prescribe({self.name_of(var)!r}, ...): expected a Signal (for example "
                f"Filter(PiecewiseLinear(...), order=5, f_cut=20)), got {signal!r}"
            )
        if any(v is var for v, _ in self.prescriptions):
            raise ModelError(f"{self.name_of(var)} is already prescribed; free() it first")
        return replace(self, prescriptions=(*self.prescriptions, (var, signal)))

    def free(self, variable: Variable | str) -> Model:
        """A new model in which ``variable`` is no longer prescribed (an unknown)."""
        var = self.variable(variable)
        kept = tuple((v, s) for v, s in self.prescriptions if v is not var)
        if len(kept) == len(self.prescriptions):
            given = ", ".join(self.name_of(v) for v, _ in self.prescriptions) or "none"
            raise ModelError(
                f"cannot free {self.name_of(var)}: it is not prescribed (prescribed: {given})"
            )
        return replace(self, prescriptions=kept)

    def variable(self, ref: Variable | str) -> Variable:
        """Resolve a hierarchical name such as ``"cylinder.p_A"`` to its variable."""
        if isinstance(ref, Variable):
            return ref
        found = self.system.find(ref)
        if not isinstance(found, Variable):
            raise ModelError(f"{ref!r} is a {type(found).__name__}, not a variable")
        return found

    def name_of(self, var: Variable) -> str:
        """The hierarchical name of a variable of this model."""
        owner = var.owner
        if not isinstance(owner, Component):
            return var.name
        path = owner.path_or_name if owner is not self.system else ""
        node = owner
        while node.parent is not None:
            node = node.parent
        if node is not self.system:
            raise ModelError(f"variable {var.name!r} does not belong to this model")
        return f"{path}.{var.name}" if path else var.name
