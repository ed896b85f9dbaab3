"""Simulation of compiled models (forward and backward alike).

:func:`build` (:mod:`.build`) compiles a model once and returns a :class:`Simulator`;
:meth:`Simulator.run` runs it with a parameter set and returns a :class:`Result`;
:func:`simulate` does both. Every number may be given with its unit (``"2 s"``,
``"300 g"``, a pint quantity), converted to the model's unit (:mod:`.inputs`). A result
knows its limit violations (:mod:`.limits`), its energy balance (:mod:`.energy`) and
plots itself (:mod:`.plotting`). :func:`linearize` (:mod:`.linearize`) gives the
state-space model of a built model at a point of a result or at a steady state.
"""

from __future__ import annotations

from backsim.simulate.build import build, simulate
from backsim.simulate.energy import EnergyBalance, EnergyFlowError, EnergySummary
from backsim.simulate.errors import (
    InitializationError,
    LinearizationError,
    NotInvertibleError,
    ParameterDomainError,
    SimulationError,
    UnknownOptionError,
)
from backsim.simulate.inputs import QuantityError, UnknownNameError
from backsim.simulate.limits import Bound, Violation
from backsim.simulate.linearize import Linearization, linearize
from backsim.simulate.options import SimulationOptions
from backsim.simulate.parameters import StartValueError
from backsim.simulate.result import Extreme, Result
from backsim.simulate.simulator import JitNote, Simulator

__all__ = [
    "build",
    "simulate",
    "linearize",
    "Linearization",
    "Simulator",
    "SimulationOptions",
    "Result",
    "Extreme",
    "Bound",
    "Violation",
    "EnergyBalance",
    "EnergySummary",
    "JitNote",
    "SimulationError",
    "InitializationError",
    "NotInvertibleError",
    "ParameterDomainError",
    "QuantityError",
    "UnknownNameError",
    "StartValueError",
    "EnergyFlowError",
    "UnknownOptionError",
    "LinearizationError",
]
