"""The parameters and start values of a run, and the checks made before it starts.

A run's parameter vector holds every parameter of the model in SI units, in the order of
``compiled.parameter_names``: the defaults, overridden by the caller's values (numbers
in the declared unit, or quantities converted to it, :mod:`backsim.simulate.inputs`).
Before integrating, the vector is checked twice: every value must lie in its declared
domain (a mass is positive), and no divisor of the compiled model may vanish with it
(the tearing and the cancellations the compiler proved safe hold for the values of the
build only). Start values of the states are converted the same way.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from backsim.compiler import Compilation
from backsim.compiler.blt import PivotProofs, failed_proofs, pivot_proofs
from backsim.compiler.codegen import CompiledModel
from backsim.errors import BacksimError
from backsim.simulate.errors import ParameterDomainError, SimulationError
from backsim.simulate.inputs import Amount, UnknownNameError, in_unit, unknown_name

__all__ = ["ParameterChecks", "StartValueError", "parameter_vector", "start_vector"]


class StartValueError(BacksimError, ValueError):
    """A start value given for a state that starts elsewhere (at steady state), so it
    would be ignored; the message says how to make it count."""


def parameter_vector(compiled: CompiledModel, overrides: Mapping[str, Amount]) -> np.ndarray:
    """The default parameter vector of ``compiled`` [SI] with ``overrides`` (name ->
    number in the parameter's declared unit, or a quantity converted to it).

    Raises :class:`~backsim.simulate.inputs.UnknownNameError` for a name that is not a
    parameter, :class:`~backsim.simulate.inputs.QuantityError` for a wrong value."""
    p = compiled.parameter_values.copy()
    index = {n: i for i, n in enumerate(compiled.parameter_names)}
    infos = {info.name: info for info in compiled.parameters}
    for name, value in overrides.items():
        if name not in index:
            raise unknown_name("parameter", name, index)
        info = infos.get(name)
        unit = info.unit if info is not None else ""
        p[index[name]] = in_unit(value, unit, f"parameter {name!r}")
    return p


def start_vector(
    compiled: CompiledModel, start: Mapping[str, Amount], units: Mapping[str, str]
) -> np.ndarray:
    """The start values of the states of ``compiled`` (in the states' units) with
    ``start`` (state name -> number in its unit, or a quantity) overriding them.

    Raises :class:`~backsim.simulate.inputs.UnknownNameError` for a name that is not a
    state, :class:`StartValueError` for a state that starts at steady state."""
    x_start = compiled.state_start.copy()
    for name, value in start.items():
        if name not in compiled.state_names:
            raise UnknownNameError(
                f"start: {name!r} is not a state; the states are {', '.join(compiled.state_names)}"
            )
        i = compiled.state_names.index(name)
        if not compiled.state_uses_start[i]:
            raise StartValueError(
                f"start: {name} starts at steady state (init='steady'), so a start value "
                "would be ignored; declare it fixed=True or build with init='start'"
            )
        x_start[i] = in_unit(value, units.get(name, ""), f"start value of {name}")
    return x_start


class ParameterChecks:
    """The checks of a parameter vector against a compiled model, prepared once.

    Parameters
    ----------
    compilation:
        The compilation (its cancellations hold for the build's parameter values).
    t_start:
        Start of the run [s], the time the errors report.
    """

    def __init__(self, compilation: Compilation, t_start: float) -> None:
        self._compilation = compilation
        self._t_start = t_start
        self._proofs: dict[int, PivotProofs] = {}

    def prepare(self, compiled: CompiledModel) -> None:
        """Prove the divisors of ``compiled`` non-zero now, so that no run does symbolic
        work (one state set of the model)."""
        self._proofs[id(compiled)] = pivot_proofs(compiled.sorted)

    def domains(self, compiled: CompiledModel, p: np.ndarray) -> None:
        """Every value of ``p`` [SI] must lie in its parameter's declared domain; raises
        :class:`ParameterDomainError` naming each one outside, its component and domain."""
        problems = []
        for info, value in zip(compiled.parameters, p.tolist(), strict=True):
            text = info.domain_problem(value)
            if text:
                problems.append((info.name, value, text))
        if problems:
            raise ParameterDomainError(
                "; ".join(text for _, _, text in problems)
                + ". The run is refused before it starts: give "
                + ("it a value" if len(problems) == 1 else "each a value")
                + " in that range.",
                tuple(problems),
                time=self._t_start,
            )

    def divisors(self, compiled: CompiledModel, p: np.ndarray) -> None:
        """Divisors made of parameters must not vanish with the values ``p`` [SI] (the
        cancellations and tearing of ``compiled`` included); raises
        :class:`SimulationError`."""
        self._cancellations(compiled.parameter_names, p)
        self._proven(compiled, p)
        if not compiled.parameter_pivot_labels:
            return
        with np.errstate(all="ignore"):
            values = np.asarray(compiled.parameter_pivots(p), dtype=float).ravel()
        bad = [
            label
            for label, v in zip(compiled.parameter_pivot_labels, values)
            if not (np.isfinite(v) and v != 0.0)
        ]
        if bad:
            given = ", ".join(f"{n} = {v:g}" for n, v in zip(compiled.parameter_names, p.tolist()))
            raise SimulationError(
                "with the parameter values of this run a divisor of the model is zero: "
                + "; ".join(bad)
                + f". Parameters: {given}. Choose values for which it is not zero.",
                time=self._t_start,
            )

    def _cancellations(self, names: Sequence[str], p: np.ndarray) -> None:
        """A cancellation found with the build's parameter values holds for those only."""
        values = dict(zip(names, p.tolist()))
        for conv in self._compilation.cancellations:
            changed = [(n, v0, values[n]) for n, v0 in conv.parameters if values.get(n, v0) != v0]
            if changed:
                what = ", ".join(f"{n} = {v:g} (built with {v0:g})" for n, v0, v in changed)
                raise SimulationError(
                    f"the model was converted for a cancellation ({', '.join(conv.cancelled)} "
                    f"cancel in {conv.combination}) that holds only for the parameter values "
                    f"of the build; this run has {what}. Build the simulator with these "
                    "values (bs.build): its structure (relative degree, states) may differ.",
                    time=self._t_start,
                )

    def _proven(self, c: CompiledModel, p: np.ndarray) -> None:
        """Divisors proven non-zero with the build's parameter values must stay proven
        with this run's (checked only where the values differ)."""
        if np.array_equal(p, c.parameter_values):
            return
        key = id(c)
        if key not in self._proofs:  # (prepared with the state set; symbolic work)
            self.prepare(c)
        values = dict(zip(c.parameter_names, p.tolist()))
        failed = failed_proofs(self._proofs[key], c.sorted, values)
        if failed:
            changed = ", ".join(
                f"{n} = {v:g}"
                for n, v, v0 in zip(c.parameter_names, p.tolist(), c.parameter_values.tolist())
                if v != v0
            )
            raise SimulationError(
                "with the parameter values of this run (" + changed + ") the tearing of the "
                "model may divide by zero: it was proven safe for the values of the build, "
                "but these divisors can vanish now: " + "; ".join(failed) + ". Build the "
                "simulator with these values (bs.build), so that the tearing avoids them.",
                time=self._t_start,
            )
