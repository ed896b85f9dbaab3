"""backsim: backward simulation of mechatronic drives.

Write a physical model once, prescribe the motion and load it must deliver, and backsim
derives the inverse model and computes what the drive must do (paper: "Backward
simulation - A tool for designing more efficient mechatronic systems").
"""

# First: the console command's start is guarded against Ctrl-C (see guard_start).
from backsim import interrupts as _interrupts  # noqa: F401
from backsim.errors import BacksimError, BacksimWarning
from backsim.library.energy import EnergyFlows
from backsim.model import (
    FRACTION,
    NON_NEGATIVE,
    POSITIVE,
    Component,
    Connector,
    Domain,
    Equation,
    Model,
    ModelError,
    Parameter,
    Signal,
    Variable,
    der,
    time,
)
from backsim.model.functions import (
    abs,
    atan,
    atan2,
    cos,
    cosh,
    exp,
    if_else,
    log,
    max,
    min,
    reg_root,
    sign,
    sin,
    sinh,
    smooth_sign,
    sqrt,
    tan,
    tanh,
)
from backsim.simulate import (
    EnergyFlowError,
    NotInvertibleError,
    ParameterDomainError,
    QuantityError,
    Result,
    SimulationError,
    Simulator,
    UnknownNameError,
    build,
    simulate,
)

__version__ = "0.1.0"

__all__ = [
    "BacksimError",
    "BacksimWarning",
    "Component",
    "Connector",
    "Domain",
    "EnergyFlowError",
    "EnergyFlows",
    "Equation",
    "FRACTION",
    "Model",
    "ModelError",
    "NON_NEGATIVE",
    "POSITIVE",
    "Parameter",
    "ParameterDomainError",
    "QuantityError",
    "Result",
    "Signal",
    "SimulationError",
    "NotInvertibleError",
    "Simulator",
    "UnknownNameError",
    "Variable",
    "abs",
    "atan",
    "atan2",
    "build",
    "cos",
    "cosh",
    "der",
    "exp",
    "if_else",
    "log",
    "max",
    "min",
    "reg_root",
    "sign",
    "simulate",
    "sin",
    "sinh",
    "smooth_sign",
    "sqrt",
    "tan",
    "tanh",
    "time",
]
