"""The modeling language: variables, equations, components, connectors, models."""

from backsim.model.component import Component, Connector
from backsim.model.errors import ModelError, ModelTypeError
from backsim.model.expr import Equation, Expr, time
from backsim.model.model import Model
from backsim.model.signal import Signal
from backsim.model.variables import (
    FRACTION,
    NON_NEGATIVE,
    POSITIVE,
    Domain,
    Parameter,
    Variable,
    der,
)

__all__ = [
    "Component",
    "Connector",
    "Domain",
    "Equation",
    "Expr",
    "FRACTION",
    "Model",
    "ModelError",
    "ModelTypeError",
    "NON_NEGATIVE",
    "POSITIVE",
    "Parameter",
    "Signal",
    "Variable",
    "der",
    "time",
]
