"""The contract of a study type: what it reads from the case, computes and writes.

A *study type* is one kind of question asked of a case file: simulate its variants side
by side (``compare``), vary parameters over a grid (``sweep``), search the best design
(``optimize``). Each is a subclass of :class:`StudyType` that implements three methods:

- :meth:`StudyType.read_settings`: its settings from the case's ``[study.NAME]`` table
  (already parsed by the case reader, see :attr:`backsim.studies.case.Case.studies`),
  entries replaced by the caller's ``overrides`` (the command-line options);
- :meth:`StudyType.compute`: the simulations and the figures they give, an *outcome*;
- :meth:`StudyType.write`: the outcome's files, into a staged output folder.

The public :meth:`StudyType.run` composes them (as SciPy's ``OdeSolver.step`` wraps
``_step_impl``): it opens the output folder through one hook, :meth:`StudyType.folder`
(by default locked and staged, :class:`backsim.io.OutputFolder`), lets the study write,
and commits the files with the study's ``marker`` last, so that a folder either holds a
complete study or says it does not. A study type whose results must outlive a stop
(a sweep's parts) documents its own scheme and overrides :meth:`StudyType.folder` to
return a locked, unstaged folder; it writes them in :meth:`compute` through it.

Three optional pieces serve a study that a command runs: ``run(progress=...)`` is a
callable that :meth:`compute` hands where the study stands while it runs (each type
says what it reports; the command draws it, the study never writes to the terminal);
``run(show=...)`` hands the outcome to the caller as soon as it is computed, before the
files are written (the command prints its tables while the figures are drawn);
:meth:`StudyType.keep` is called when computing, showing or writing fails or is
stopped, and may keep what is finished (``compare`` keeps the time series of the
variants simulated to the end and the results of the interrupted one up to the
interrupt). By default nothing is kept.

Registering a type (:func:`register`) lets callers find it by name (:func:`study_type`,
which refuses an unknown name with the list of known ones). ``docs/study-types.md``
walks through a complete new type.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar, Generic, TypeVar

from backsim.errors import BacksimError
from backsim.io import OutputFolder
from backsim.studies.case import Case, CaseError, Reader

__all__ = [
    "BUILT_IN",
    "ProgressCallback",
    "StudyType",
    "StudyTypeError",
    "register",
    "registered",
    "study_type",
]

SettingsT = TypeVar("SettingsT")
OutcomeT = TypeVar("OutcomeT")
#: What :meth:`StudyType.compute` calls with where the study stands (each study type
#: documents what it reports: a sweep a :class:`~backsim.studies.sweep.Progress`, an
#: optimization a line of text per finished local search).
ProgressCallback = Callable[[Any], None]


class StudyType(ABC, Generic[SettingsT, OutcomeT]):
    """One kind of study. Subclasses set :attr:`name` and :attr:`marker` and implement
    :meth:`read_settings`, :meth:`compute` and :meth:`write`; callers use :meth:`run`."""

    #: The study's name: its ``[study.NAME]`` table in case files and its command.
    name: ClassVar[str]
    #: The file (relative to the output folder) whose presence says the study is
    #: complete; written last, removed first when the folder is rewritten.
    marker: ClassVar[str]

    @abstractmethod
    def read_settings(
        self, case: Case, table: Mapping[str, Any], overrides: Mapping[str, Any]
    ) -> SettingsT:
        """The study's settings.

        Parameters
        ----------
        case
            The case file, read and checked.
        table
            The case's ``[study.NAME]`` table as TOML values (empty if the file has none).
        overrides
            Settings given by the caller (command-line options, keyword arguments), by
            setting name; a value of None means "not given": the table's entry, or the
            default, stands.

        Raises
        ------
        CaseError
            An entry is unknown, of the wrong type or out of range; the message names
            the file and the key (``study.NAME.KEY``, or the option ``--KEY``).
        """

    @abstractmethod
    def compute(
        self,
        case: Case,
        settings: SettingsT,
        folder: OutputFolder,
        *,
        progress: ProgressCallback | None = None,
    ) -> OutcomeT:
        """Run the study; returns its outcome (what :meth:`write` writes).

        ``folder`` is the locked output folder (:meth:`folder`): a study whose results
        come in while it runs may write them there (they are committed with the rest);
        files of a completed study go through :meth:`write`. ``progress``, if given, is
        called with where the study stands (what, the study type documents); an
        exception it raises stops the study. Simulation errors propagate as
        :class:`~backsim.simulate.errors.SimulationError`; a stop by the user as
        :class:`~backsim.interrupts.Interrupted`.
        """

    @abstractmethod
    def write(self, outcome: OutcomeT, folder: OutputFolder, *, figures: bool) -> list[Path]:
        """Write the outcome's files into ``folder`` (through ``folder.final(...)`` and
        :mod:`backsim.studies.outputs`), PNG figures only if ``figures``; the marker
        file last. Returns the paths written, in the order a listing shows them."""

    def refuse_keys(self, case: Case, table: Mapping[str, Any], hint: str) -> None:
        """For a study whose ``[study.NAME]`` table takes no keys: refuse its first key,
        if any, with ``hint`` (what sets the study instead).

        Raises
        ------
        CaseError
            ``table`` is not empty; the message names the file and ``study.NAME.KEY``.
        """
        if table:
            key = next(iter(table))
            raise Reader(case.path).error(f"study.{self.name}.{key}", f"unknown key {key!r}", hint)

    def keep(self, error: BaseException, folder: OutputFolder, outcome: OutcomeT | None) -> None:
        """Keep what is finished after :meth:`compute`, ``show`` or :meth:`write` failed
        with ``error`` (a :class:`~backsim.errors.BacksimError` or a stop by the user,
        :class:`~backsim.interrupts.Interrupted`); called by :meth:`run` before the error
        propagates.

        ``outcome`` is the computed outcome, or None if :meth:`compute` did not finish.
        An override may write into ``folder`` (``folder.write_now(...)`` for files kept
        beside the previous complete study; staged files and ``folder.commit()`` for an
        incomplete folder without the marker), say what it kept on the error (an
        Interrupted's ``kept``) or raise a replacement error that says where the files
        are. The default keeps nothing: the folder stays as it was.
        """

    def folder(self, out: Path) -> OutputFolder:
        """The output folder :meth:`run` opens: locked against a second backsim command
        and staged (its files appear, complete, when the study is done). A study type
        with its own documented scheme of files returns an unstaged one
        (``OutputFolder(out, marker=..., staged=False)``)."""
        return OutputFolder(out, marker=self.marker)

    def run(
        self,
        case: Case,
        out: str | Path,
        *,
        figures: bool = True,
        show: Callable[[OutcomeT], None] | None = None,
        progress: ProgressCallback | None = None,
        **overrides: Any,
    ) -> tuple[OutcomeT, list[Path]]:
        """Read the settings, compute and write the study into folder ``out``.

        The folder (:meth:`folder`) is locked against a second backsim command and, by
        default, staged: its files appear, complete, when the study is done (the marker
        last); a failure or a stop leaves the previous complete study or no marker,
        plus what :meth:`keep` keeps. ``progress``, if given, gets where the study
        stands while it computes; ``show``, if given, is called with the outcome once
        it is computed, before the files are written. ``overrides``: the caller's
        settings by name (see :meth:`read_settings`). Returns the outcome and the paths
        written.
        """
        table = case.studies.get(self.name, {})
        settings = self.read_settings(case, table, overrides)
        with self.folder(Path(out)) as folder:
            outcome: OutcomeT | None = None
            try:
                outcome = self.compute(case, settings, folder, progress=progress)
                if show is not None:
                    show(outcome)
                written = self.write(outcome, folder, figures=figures)
            except (BacksimError, KeyboardInterrupt) as err:
                self.keep(err, folder, outcome)
                raise
            folder.commit()
        return outcome, written


#: The study types by name, in the order they were registered.
_REGISTRY: dict[str, StudyType[Any, Any]] = {}
#: backsim's own study types and the module that registers each: imported on first
#: use, so that reading a case does not pull in every study's dependencies.
BUILT_IN: Mapping[str, str] = {
    "compare": "backsim.studies.compare",
    "sweep": "backsim.studies.sweep",
    "optimize": "backsim.studies.optimize",
    "track": "backsim.studies.track",
}


class StudyTypeError(BacksimError, ValueError):
    """A study type that cannot be registered: its name is taken by another class."""


def register(study: StudyType[Any, Any]) -> StudyType[Any, Any]:
    """Make ``study`` known by its name (:func:`study_type`); returns it.

    The same class registered again (a module reloaded, a notebook cell run twice)
    replaces the first; another class under a taken name is a :class:`StudyTypeError`
    (a ``ValueError``)."""
    name = study.name
    old = _REGISTRY.get(name)
    if old is not None and _qualified(type(old)) != _qualified(type(study)):
        raise StudyTypeError(
            f"a study type named {name!r} is registered already ({_qualified(type(old))}); "
            "give the new one another name"
        )
    _REGISTRY[name] = study
    return study


def _qualified(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def registered() -> tuple[str, ...]:
    """The names of the registered study types (backsim's own first)."""
    return tuple(dict.fromkeys([*BUILT_IN, *_REGISTRY]))


def study_type(name: str, case: Case | None = None) -> StudyType[Any, Any]:
    """The registered study type called ``name``; a :class:`CaseError` (naming the
    case's ``study.NAME`` table, if ``case`` is given) when there is none."""
    if name not in _REGISTRY and name in BUILT_IN:
        importlib.import_module(BUILT_IN[name])  # registers it
    try:
        return _REGISTRY[name]
    except KeyError:
        known = ", ".join(registered())
        path = case.path if case is not None else Path("<no case>")
        raise CaseError(path, f"study.{name}", "no such study type", f"one of {known}") from None
