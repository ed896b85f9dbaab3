"""FMU export: a backsim model as an FMI 2.0 FMU for other tools and hardware in the loop.

The same model that sizes a drive backward runs forward in another tool: ::

    from backsim.fmi import export_fmu

    fmu = export_fmu(case.build_model(), "servo_forward", parameters=variant.parameters)
    fmu.write("servo_forward.fmu")

:func:`export_fmu` compiles the model in the direction asked for (``forward``: the
physical inputs in, the prescribed variables out; ``backward``: the prescribed
trajectory and its derivatives in, the required inputs out), generates C code for its
functions with CasADi, adds a hand-written FMI 2.0 wrapper (model exchange with event
indicators for the switches, and co-simulation with an embedded integrator), compiles
it with gcc for this platform and packs the ``.fmu``. Parameters are tunable FMI
parameters with their units. The layer sits between the studies and the simulator: it
uses the compiler and the simulator's initialization, and nothing below imports it.
``backsim export CASE --fmu`` is the command line (docs/fmu.md).
"""

from __future__ import annotations

from backsim.fmi.description import KINDS, Experiment
from backsim.fmi.errors import FmuError
from backsim.fmi.export import Fmu, export_fmu
from backsim.fmi.interface import DIRECTIONS, FmuVariable, Interface, interface

__all__ = [
    "DIRECTIONS",
    "KINDS",
    "Experiment",
    "Fmu",
    "FmuError",
    "FmuVariable",
    "Interface",
    "export_fmu",
    "interface",
]
