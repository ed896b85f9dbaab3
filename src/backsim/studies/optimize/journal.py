"""The journal of an optimization: every simulated design, kept as it finishes.

``evaluations.jsonl`` in the output folder holds one JSON line per simulated design,
appended as soon as its simulation is done. Interrupted (Ctrl-C, SIGTERM, even
SIGKILL), the optimization keeps it; the same problem run again into the same folder
reads the designs from it and does not simulate them again: the search is
deterministic, so it replays to where it stopped in moments and goes on.

A line belongs to a *problem*, a hash of what decides the outcome of simulating a
design (:func:`problem_identity`); lines of other problems are left alone, a last line
cut off by a kill is skipped.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from backsim import __version__
from backsim.io import file_sha256
from backsim.studies.case import Case
from backsim.studies.optimize.evaluation import Evaluation
from backsim.studies.optimize.settings import Settings, base_variant

__all__ = [
    "JOURNAL",
    "Journal",
    "Record",
    "design_key",
    "journal_of",
    "kept_in_words",
    "problem_identity",
]

#: The journal's file in the output folder (JSON lines, one per simulated design).
JOURNAL = "evaluations.jsonl"
_FORMAT = "backsim-evaluations/1"


@dataclass(frozen=True)
class Record:
    """A simulated design as the journal keeps it: the evaluation, whether the
    simulation ran (else it failed), and the notes (warnings) it gave."""

    evaluation: Evaluation
    ran: bool
    notes: tuple[str, ...] = ()


def design_key(design: Mapping[str, float], names: Sequence[str]) -> tuple[str, ...]:
    """The exact design values in the order of ``names`` (hex floats): the key a
    design is found by in the journal."""
    return tuple(float(design[n]).hex() for n in names)


def problem_identity(case: Case, settings: Settings, base: Mapping[str, float]) -> str:
    """What decides the outcome of simulating a design, as a hash: the case file, the
    other parameters ``base`` [SI], the objective and constraints, the build and step
    settings, and backsim's version (not the bounds, starts or method: they only steer
    the search)."""
    what = {
        "format": _FORMAT,
        "backsim": __version__,
        "case_sha256": file_sha256(case.path),
        "base": {k: float(v).hex() for k, v in sorted(base.items())},
        "design": [d.name for d in settings.design],
        "objective": repr(settings.objective),
        "constraints": [repr(c) for c in settings.constraints],
        "jit": settings.jit,
        "max_steps": settings.max_steps,
        # 0 for none: the identity of journals written before time_limit_s was None.
        "time_limit": float(settings.time_limit_s or 0.0).hex(),
    }
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:20]


@dataclass(frozen=True)
class Journal:
    """The journal file at ``path`` as seen by problem ``identity`` whose design
    parameters are ``names`` (picklable: worker processes append to it)."""

    path: str
    identity: str
    names: tuple[str, ...]

    def read(self) -> dict[tuple[str, ...], Record]:
        """The records of this problem by :func:`design_key` (none if there is no
        journal); lines of other problems, and a last line cut off by a kill, are
        skipped."""
        memo: dict[tuple[str, ...], Record] = {}
        try:  # a damaged byte spoils its line only
            lines = Path(self.path).read_bytes().decode("utf-8", errors="replace").splitlines()
        except FileNotFoundError:
            return memo
        for line in lines:
            try:
                d = json.loads(line)
                if not isinstance(d, dict) or d.get("problem") != self.identity:
                    continue
                design = {n: float(d["design"][n]) for n in self.names}
                ev = Evaluation(
                    -1, -1, design, float(d["objective"]), float(d["energy_in"]),
                    {str(k): float(v) for k, v in d["constraints"].items()}, bool(d["feasible"]),
                    str(d["error"]), float(d["seconds"]),
                )  # fmt: skip
                record = Record(ev, bool(d["ran"]), tuple(str(n) for n in d.get("notes", ())))
            except (ValueError, KeyError, TypeError, AttributeError):
                continue
            memo[design_key(design, self.names)] = record
        return memo

    def size(self) -> int:
        """The number of designs of this problem in the journal (0 if unreadable)."""
        with contextlib.suppress(OSError):
            return len(self.read())
        return 0

    def append(self, record: Record) -> None:
        """Append one record: one line in one write, so that processes appending at
        once do not mix their lines, and a kill loses at most that line."""
        ev = record.evaluation
        line = json.dumps(
            {
                "problem": self.identity,
                "design": dict(ev.design),
                "objective": ev.objective,
                "energy_in": ev.energy_in,
                "constraints": dict(ev.constraints),
                "feasible": ev.feasible,
                "error": ev.error,
                "seconds": ev.seconds,
                "ran": record.ran,
                "notes": list(record.notes),
            }
        )  # floats as repr (exact); NaN as NaN, which json reads back
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o666)
        try:
            os.write(fd, (line + "\n").encode())
        finally:
            os.close(fd)

    def end_line(self) -> None:
        """End the last line if a kill cut it off, so that the next line appended
        stands on its own."""
        try:
            with open(self.path, "rb+") as f:
                if f.seek(0, os.SEEK_END) == 0:
                    return
                f.seek(-1, os.SEEK_END)
                if f.read(1) != b"\n":
                    f.write(b"\n")
        except FileNotFoundError:
            return


def journal_of(case: Case, settings: Settings, path: str | Path) -> Journal:
    """The journal at ``path`` of the problem that ``settings`` pose on ``case``."""
    identity = problem_identity(case, settings, base_variant(case, settings).parameters)
    return Journal(str(path), identity, tuple(d.name for d in settings.design))


def kept_in_words(case: Case, settings: Settings, path: str | Path) -> str:
    """What an interrupted optimization leaves in the journal at ``path``, in words."""
    n = journal_of(case, settings, path).size()
    if not n:
        return "no simulation of the search had finished"
    return (
        f"{n} simulated designs are kept in {path}; the same command run again reuses "
        "them and goes on from there"
    )
