"""The models a case file may name: the registered ones (:data:`MODELS`) and the
Component classes of a model file next to the case (``model.file``).

:func:`describe_model` builds a fresh instance and flattens it to learn the names, units
and domains of its variables and parameters, against which the case file is checked.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.util
from collections.abc import Callable, Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

from backsim.errors import BacksimError
from backsim.model.component import Component, ModelError
from backsim.model.model import Model
from backsim.studies.case.keys import did_you_mean
from backsim.studies.case.schema import ModelInfo, ModelParameter, ModelVariable

__all__ = ["MAX_MODEL_FILE", "MODELS", "ModelLookupError", "describe_model"]

#: Registered model names and the ``"module:Class"`` each stands for.
MODELS: Mapping[str, str] = MappingProxyType(
    {
        "servo-flat": "backsim.library.servo:FlatServoDrive",
        "servo": "backsim.library.servo_composed:ServoDrive",
    }
)

#: The largest model file read [bytes] (a guard against reading a wrong file).
MAX_MODEL_FILE = 4 * 1024 * 1024


class ModelLookupError(BacksimError, LookupError):
    """A model name or model file that does not lead to a Component class; ``key`` is
    the case file's key at fault (``model.name`` or ``model.file``)."""

    def __init__(self, message: str, key: str = "model.name") -> None:
        self.key = key
        super().__init__(message)


def describe_model(name: str, file: str | Path | None = None) -> ModelInfo:
    """Describe the model ``name``: a registered name (:data:`MODELS`), or, with
    ``file``, the :class:`~backsim.model.component.Component` class ``name`` defined in
    that Python file.

    Nothing else is imported or called: the registered names stand for classes of
    backsim's own libraries, and a model file is executed only because the case names
    it (see docs/security.md). Raises :class:`ModelLookupError` with a readable message
    when the name does not lead to a Component class that builds.
    """
    from backsim.compiler.aliases import eliminate_aliases
    from backsim.compiler.flatten import flatten

    if file is None:
        if name not in MODELS:
            raise ModelLookupError(f"unknown model {name!r}{did_you_mean(name, MODELS)}")
        target = MODELS[name]
        module_name, _, attr = target.partition(":")
        factory = getattr(importlib.import_module(module_name), attr)
    else:
        target = f"{file}:{name}"
        factory = _class_from_file(Path(file), name)
    try:
        system = factory()
    except ModelError:
        raise
    except Exception as exc:  # the user's model class failed to build
        raise ModelLookupError(
            f"{name}() failed: {type(exc).__name__}: {' '.join(str(exc).split())}"
        ) from None
    if not isinstance(system, Component):
        raise ModelLookupError(f"{name}() returned {type(system).__name__}, not a Component")
    flat = flatten(Model(system))
    variables = {
        info.name: ModelVariable(
            name=info.name,
            unit=info.unit or "1",
            causality=info.causality,
            is_state=len(syms) > 1,
            min=info.min,
            max=info.max,
            description=info.description,
        )
        for info, syms in zip(flat.variables, flat.symbols, strict=True)
    }
    parameters = {
        p.name: ModelParameter(
            p.name, p.unit or "1", float(p.value), p.description, p.component, p.domain
        )
        for p in flat.parameters
    }
    reduced = eliminate_aliases(flat)
    aliases = {al.name: (reduced.variables[al.variable].name, al.sign) for al in reduced.aliases}
    return ModelInfo(
        name=name,
        target=target,
        factory=factory,
        variables=MappingProxyType(variables),
        parameters=MappingProxyType(parameters),
        aliases=MappingProxyType(aliases),
    )


def _class_from_file(path: Path, name: str) -> Callable[[], Component]:
    """The Component class ``name`` of the Python file ``path`` (executed once, in a
    module of its own that is not put on ``sys.path`` nor into ``sys.modules``)."""
    file_error = functools.partial(ModelLookupError, key="model.file")
    if path.suffix != ".py":
        raise file_error(f"{path} is not a Python file (.py)")
    if path.stat().st_size > MAX_MODEL_FILE:
        raise file_error(f"{path} is larger than {MAX_MODEL_FILE // 2**20} MiB")
    try:
        source = path.read_bytes()
    except OSError as exc:
        raise file_error(f"cannot read {path}: {exc.strerror or exc}") from None
    digest = hashlib.sha256(str(path.resolve()).encode() + source).hexdigest()[:16]
    cached = _FILE_MODULES.get(digest)
    if cached is None:
        cached = _FILE_MODULES[digest] = _execute(path, source, digest)
    cls = cached.get(name)
    if cls is None:
        found = sorted(
            k for k, v in cached.items() if isinstance(v, type) and issubclass(v, Component)
        )
        found = [k for k in found if k != "Component"]
        raise ModelLookupError(
            f"{path} defines no {name!r}{did_you_mean(name, found)}"
            + (f"; its Component classes: {', '.join(found)}" if found else "")
        )
    if not (isinstance(cls, type) and issubclass(cls, Component)):
        raise ModelLookupError(
            f"{name} in {path} is {type(cls).__name__}, not a Component class "
            "(class NAME(Component) with a constructor that takes no arguments)"
        )
    return cls


def _execute(path: Path, source: bytes, digest: str) -> dict[str, Any]:
    """The namespace of the model file ``path`` (its bytes ``source``), run once."""
    file_error = functools.partial(ModelLookupError, key="model.file")
    spec = importlib.util.spec_from_file_location(f"backsim_model_{digest}", path)
    if spec is None or spec.loader is None:
        raise ModelLookupError(f"{path} cannot be loaded as a Python module")
    module = importlib.util.module_from_spec(spec)
    try:
        exec(compile(source, str(path), "exec"), module.__dict__)
    except SystemExit:
        raise file_error(f"{path} called exit() while being loaded") from None
    except ModuleNotFoundError as exc:
        raise file_error(
            f"{path} failed to load: {exc}. A model file is loaded on its own, not "
            "from a package: it may import backsim and installed packages, not files "
            "beside it; put the classes it needs into the one file"
        ) from None
    except Exception as exc:  # any error in the user's file: reported, not raised
        raise file_error(
            f"{path} failed to load: {type(exc).__name__}: {' '.join(str(exc).split())}"
        ) from None
    return vars(module)


#: Namespaces of the model files loaded (by path and content), each executed once.
_FILE_MODULES: dict[str, dict[str, Any]] = {}
