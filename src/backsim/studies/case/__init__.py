"""Case files: a backward-simulation study written once, in TOML.

A case file names the model, gives every parameter with its unit, lists the design
variants to compare, the duty cycle (which variable each reference signal prescribes),
the inputs the inverse model computes, named phases, limits, what to report and the
simulation settings. :func:`load_case` reads one into a frozen :class:`Case`, checked
against the model itself: every name must exist, every quantity must have the dimension
of the unit the model declares. Each mistake raises a :class:`CaseError` whose message
names the file, the key (a dotted path such as ``variants.table2.A_p``) and what is
expected. The format is described in ``docs/case-files.md``.

Units: a bare TOML number is in the unit the model declares for that quantity (SI in the
bundled models); a string is a quantity with its own unit, read by pint (``"200 bar"``,
``"7.6 cm^2"``, ``"-1 %"``) and converted. Times are in seconds, cut-off frequencies in Hz.

The package, one concept a module:

- :mod:`~backsim.studies.case.schema`: the frozen records (``Case``, ``Variant``, ...)
  and ``CaseError``;
- :mod:`~backsim.studies.case.reader`: ``Reader``, typed access raising CaseErrors that
  name file and key, and the quantity helpers (``parameter_value``, ...);
- :mod:`~backsim.studies.case.registry`: the models a case may name (``MODELS``,
  ``describe_model``, model files);
- :mod:`~backsim.studies.case.sections`, :mod:`~backsim.studies.case.duty_cycle` and
  :mod:`~backsim.studies.case.presentation`: one reader per section of the file;
- :mod:`~backsim.studies.case.control`: the ``[control]`` table of ``backsim track``;
- :mod:`~backsim.studies.case.load`: ``load_case``;
- :mod:`~backsim.studies.case.keys`: dotted key paths and the words of messages.
"""

from __future__ import annotations

from backsim.studies.case.control import (
    DESIGN_METHODS,
    ControlSpec,
    DesignSpec,
    ParameterChange,
    PIDSpec,
)
from backsim.studies.case.duty_cycle import MAX_FILTER_ORDER
from backsim.studies.case.keys import did_you_mean, key_path
from backsim.studies.case.load import MAX_CASE_BYTES, load_case
from backsim.studies.case.presentation import MAX_FIGURE_POINTS
from backsim.studies.case.reader import Reader, parameter_value, text_number, written_unit
from backsim.studies.case.registry import (
    MAX_MODEL_FILE,
    MODELS,
    ModelLookupError,
    describe_model,
)
from backsim.studies.case.schema import (
    Case,
    CaseError,
    DutyCycleSignal,
    FigureSpec,
    FilterSpec,
    FrictionSweep,
    Limit,
    ModelInfo,
    ModelParameter,
    ModelVariable,
    Phase,
    ReportSpec,
    SimulationSpec,
    Variant,
)

# Unit conversion, for the study modules that take a case and its units together.
from backsim.units import convert, same_dimension

__all__ = [
    "DESIGN_METHODS",
    "MAX_CASE_BYTES",
    "MAX_FIGURE_POINTS",
    "MAX_FILTER_ORDER",
    "MAX_MODEL_FILE",
    "MODELS",
    "Case",
    "CaseError",
    "ControlSpec",
    "DesignSpec",
    "DutyCycleSignal",
    "FigureSpec",
    "FilterSpec",
    "FrictionSweep",
    "Limit",
    "ModelInfo",
    "ModelLookupError",
    "ModelParameter",
    "ModelVariable",
    "PIDSpec",
    "ParameterChange",
    "Phase",
    "Reader",
    "ReportSpec",
    "SimulationSpec",
    "Variant",
    "convert",
    "describe_model",
    "did_you_mean",
    "key_path",
    "load_case",
    "parameter_value",
    "same_dimension",
    "text_number",
    "written_unit",
]
