"""The modeling language: variables, equations, components, connectors, models."""

from backsim.model.component import Component, Connector, ModelError
from backsim.model.expr import Equation, Expr, time
from backsim.model.model import Model
from backsim.model.signal import Signal
from backsim.model.variables import Parameter, Variable, der

__all__ = [
    "Component",
    "Connector",
    "Equation",
    "Expr",
    "Model",
    "ModelError",
    "Parameter",
    "Signal",
    "Variable",
    "der",
    "time",
]
