"""Exporting a model as an FMI 2.0 FMU: :func:`export_fmu` and the :class:`Fmu` it makes.

The steps, one module each: the FMU's view of the model (:mod:`~backsim.fmi.interface`),
its model description (:mod:`~backsim.fmi.description`), its C source
(:mod:`~backsim.fmi.source`), compiled and packed (:mod:`~backsim.fmi.archive`). The
GUID that ties the description to the binary is a hash of both.
"""

from __future__ import annotations

import hashlib
import re
import uuid
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from backsim.compiler.errors import internal_error_text, raised_outside
from backsim.fmi.archive import compile_source, pack
from backsim.fmi.description import KINDS, Experiment, model_description
from backsim.fmi.errors import FmuError
from backsim.fmi.interface import Interface, interface
from backsim.fmi.source import c_source
from backsim.io import atomic_write
from backsim.model.model import Model

__all__ = ["Fmu", "export_fmu"]

_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,99}$")
#: Stands for the GUID until it is known (it is a hash of what contains it).
_PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"


@dataclass(frozen=True, eq=False)
class Fmu:
    """An exported FMU: the ``.fmu`` archive (``archive``, bytes) with what it holds."""

    identifier: str
    kinds: tuple[str, ...]
    guid: str
    description: str  # modelDescription.xml
    interface: Interface
    archive: bytes

    @property
    def direction(self) -> str:
        """``forward`` or ``backward``."""
        return self.interface.direction

    def write(self, path: str | Path) -> Path:
        """Write the archive to ``path`` (whole or not at all); returns the path.

        Raises :class:`~backsim.io.FolderInTheWayError` if a folder stands there.
        """
        return atomic_write(Path(path), lambda p: p.write_bytes(self.archive))


def export_fmu(
    model: Model,
    identifier: str,
    *,
    direction: str = "forward",
    kinds: Sequence[str] = KINDS,
    parameters: Mapping[str, float] | None = None,
    init: str = "steady",
    t0: float = 0.0,
    states: Mapping[str, float] | None = None,
    inputs: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
    name: str = "",
    description: str = "",
    experiment: Experiment | None = None,
) -> Fmu:
    """The FMU of ``model`` (the backward model: its system with the duty cycle
    prescribed and the inputs it computes freed) in ``direction`` (see
    :mod:`backsim.fmi.interface`).

    Parameters
    ----------
    identifier:
        The FMU's modelIdentifier: a C identifier, the name of its shared library.
    kinds:
        ``"me"`` (model exchange) and/or ``"cs"`` (co-simulation).
    parameters:
        Parameter values (name -> value in its declared unit) that become the FMU's
        defaults; the others keep the model's.
    init, t0:
        The initialization the FMU solves (``"steady"`` or ``"start"``, as
        :func:`backsim.build`) and the start time [s] of the backward model whose
        consistent start gives the start and iteration values.
    inputs, outputs:
        Forward only: the variables the importer gives (default: the inputs the
        system declares) and those the FMU outputs (default: the other prescribed
        variables), as :func:`~backsim.fmi.interface.interface` takes them.
    states:
        Start values of states (name -> value in its unit) overriding the model's
        (those that start at their start value): the FMU's defaults for them.
    name, description, experiment:
        The model's name, a sentence about it and the default experiment.

    Raises
    ------
    FmuError
        A wrong option, a model an FMU cannot hold, or no (working) C compiler.
    BuildError, SimulationError
        The model cannot be compiled, or its backward model cannot start.
    """
    if not _IDENTIFIER.match(identifier):
        raise FmuError(
            f"the FMU's model identifier {identifier!r} must be a C identifier: letters, "
            "digits and _, not starting with a digit, at most 100 characters"
        )
    chosen = tuple(k for k in KINDS if k in kinds)
    unknown = [k for k in kinds if k not in KINDS]
    if unknown or not chosen:
        raise FmuError(
            f"the FMU kinds must be me (model exchange) and/or cs (co-simulation), "
            f"not {', '.join(map(repr, unknown)) or 'none'}"
        )
    with _library_errors("exporting the FMU"):
        return _build(
            interface(
                model,
                direction,
                parameters,
                init=init,
                t0=t0,
                inputs=inputs,
                outputs=outputs,
                states=states,
            ),
            identifier,
            chosen,
            name=name,
            description=description,
            experiment=experiment,
        )


@contextmanager
def _library_errors(stage: str) -> Iterator[None]:
    """Turn an error raised inside numpy or CasADi into an :class:`FmuError` (never a
    raw traceback for the user); backsim's own errors pass."""
    try:
        yield
    except Exception as err:
        if raised_outside(err):
            raise FmuError(internal_error_text(err, stage)) from None
        raise


def _build(
    itf: Interface,
    identifier: str,
    kinds: tuple[str, ...],
    *,
    name: str,
    description: str,
    experiment: Experiment | None,
) -> Fmu:
    """The description, source, binary and archive of the FMU of ``itf``."""
    text = model_description(
        itf,
        identifier=identifier,
        guid=_PLACEHOLDER,
        kinds=kinds,
        name=name,
        description=description,
        experiment=experiment,
    )
    source = c_source(itf, _PLACEHOLDER)
    digest = hashlib.sha256((text + source).encode("utf-8")).digest()
    guid = "{" + str(uuid.UUID(bytes=digest[:16])) + "}"
    text, source = text.replace(_PLACEHOLDER, guid), source.replace(_PLACEHOLDER, guid)
    library = compile_source(source, identifier)
    archive = pack(identifier, text, library, source)
    return Fmu(identifier, kinds, guid, text, itf, archive)
