"""The ``modelDescription.xml`` of an FMU (FMI 2.0, model exchange and/or co-simulation).

It lists the units (:mod:`backsim.fmi.unit_definitions`), the default experiment (the
case's interval, tolerance and output step) and every variable of
:class:`~backsim.fmi.interface.Interface` with its value reference, causality,
variability, ``initial`` and start value; the model structure names the outputs, the
state derivatives and the unknowns computed at initialization (FMI 2.0, section 2.2.8).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

from backsim import __version__
from backsim.fmi.interface import FmuVariable, Interface
from backsim.fmi.unit_definitions import unit_definitions, unit_label

__all__ = ["KINDS", "Experiment", "model_description"]

#: The FMU kinds: model exchange (the importer integrates) and co-simulation (the FMU
#: integrates itself between communication points).
KINDS = ("me", "cs")


@dataclass(frozen=True)
class Experiment:
    """The default experiment: interval ``[start, stop]`` [s], relative ``tolerance``
    and output ``step`` [s]."""

    start: float
    stop: float
    tolerance: float
    step: float


def model_description(
    itf: Interface,
    *,
    identifier: str,
    guid: str,
    kinds: Sequence[str] = KINDS,
    name: str = "",
    description: str = "",
    experiment: Experiment | None = None,
) -> str:
    """The modelDescription.xml text of the FMU of ``itf`` whose shared library is
    ``binaries/<platform>/<identifier>.<ext>``, for the ``kinds`` of :data:`KINDS`."""
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": name or identifier,
            "guid": guid,
            "description": description,
            "generationTool": f"backsim {__version__}",
            "variableNamingConvention": "flat",
            "numberOfEventIndicators": str(len(itf.compiled.sorted.model.flat.modes)),
        },
    )
    common = {
        "modelIdentifier": identifier,
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "false",
        "canSerializeFMUstate": "false",
        "providesDirectionalDerivative": "false",
    }
    kind_attrs = {
        "me": ("ModelExchange", {"completedIntegratorStepNotNeeded": "true"}),
        "cs": (
            "CoSimulation",
            {
                "canHandleVariableCommunicationStepSize": "true",
                "canInterpolateInputs": "true",
                "maxOutputDerivativeOrder": "0",
            },
        ),
    }
    for kind in KINDS:
        if kind in kinds:
            tag, attrs = kind_attrs[kind]
            element = ET.SubElement(root, tag, {**common, **attrs})
            # The C source is in the archive (sources/), complete in one file.
            files = ET.SubElement(element, "SourceFiles")
            ET.SubElement(files, "File", {"name": f"{identifier}.c"})
    _units(root, itf.variables)
    categories = ET.SubElement(root, "LogCategories")
    for cat, text in (
        ("logEvents", "switch events"),
        ("logStatusError", "errors: the model cannot be evaluated or initialized"),
    ):
        ET.SubElement(categories, "Category", {"name": cat, "description": text})
    if experiment is not None:
        ET.SubElement(
            root,
            "DefaultExperiment",
            {
                "startTime": _number(experiment.start),
                "stopTime": _number(experiment.stop),
                "tolerance": _number(experiment.tolerance),
                "stepSize": _number(experiment.step),
            },
        )
    listed = ET.SubElement(root, "ModelVariables")
    for v in itf.variables:
        _variable(listed, v)
    _structure(root, itf.variables)
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"


def _units(root: ET.Element, variables: Sequence[FmuVariable]) -> None:
    defs = unit_definitions((v.unit, v.order) for v in variables)
    if not defs:
        return
    units = ET.SubElement(root, "UnitDefinitions")
    for d in defs:
        unit = ET.SubElement(units, "Unit", {"name": d.name})
        if d.exponents is not None:
            attrs = {attr: str(power) for attr, power in d.exponents}
            if d.factor != 1.0:
                attrs["factor"] = _number(d.factor)
            ET.SubElement(unit, "BaseUnit", attrs)


def _variable(parent: ET.Element, v: FmuVariable) -> None:
    attrs = {
        "name": v.name,
        "valueReference": str(v.value_reference),
        "causality": v.causality,
        "variability": v.variability,
    }
    if v.description:
        attrs["description"] = v.description
    if v.initial is not None:
        attrs["initial"] = v.initial
    scalar = ET.SubElement(parent, "ScalarVariable", attrs)
    real: dict[str, str] = {}
    label = unit_label(v.unit, v.order)
    if label:
        real["unit"] = label
    if v.derivative_of is not None:
        real["derivative"] = str(v.derivative_of + 1)  # FMI counts variables from 1
    if v.minimum is not None:
        real["min"] = _number(v.minimum)
    if v.maximum is not None:
        real["max"] = _number(v.maximum)
    if v.start is not None:
        real["start"] = _number(v.start)
    ET.SubElement(scalar, "Real", real)


def _structure(root: ET.Element, variables: Sequence[FmuVariable]) -> None:
    """Outputs, derivatives and the initial unknowns: outputs and states that are not
    given exactly, and every state derivative (FMI 2.0, section 2.2.8)."""
    structure = ET.SubElement(root, "ModelStructure")
    outputs = [v for v in variables if v.causality == "output"]
    derivatives = [v for v in variables if v.derivative_of is not None]
    initial = {v.value_reference for v in outputs if v.initial != "exact"}
    for d in derivatives:
        initial.add(d.value_reference)
        assert d.derivative_of is not None
        if variables[d.derivative_of].initial != "exact":
            initial.add(d.derivative_of)
    for tag, chosen in (
        ("Outputs", [v.value_reference for v in outputs]),
        ("Derivatives", [v.value_reference for v in derivatives]),
        ("InitialUnknowns", sorted(initial)),
    ):
        if chosen:
            group = ET.SubElement(structure, tag)
            for i in chosen:
                ET.SubElement(group, "Unknown", {"index": str(i + 1)})


def _number(value: float) -> str:
    return repr(float(value))
