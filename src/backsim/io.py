"""Files backsim writes: safe names, atomic writes, one consistent output folder.

Three guarantees, for result folders that users share and tools read while they change:

- **Names are data.** A name that becomes a file or folder (a variant, a run) must pass
  :func:`name_problem`: letters, digits, ``_``, ``-`` and inner dots, no path separator,
  no dot name, no clash with the files backsim writes. Every path written is proven to
  lie under the output folder (:func:`inside`), whatever the name.
- **Each file is whole or absent.** :func:`atomic_write` writes a temporary file in the
  target's folder and renames it into place, with the permissions of the user's umask
  (0644 by default), not the 0600 of a temporary file.
- **A folder holds one run.** :class:`OutputFolder` locks ``--out`` (a second command
  writing there is refused), writes everything into a staging folder inside it and
  moves the files in at the end, the *marker* file (``summary.json``, ``optimum.json``)
  last; the marker of the previous run is removed first. A reader who finds the marker
  finds the files of that run beside it; a folder without it is incomplete. Files of
  the previous run that this one does not write are removed, other files are left alone.

Example
-------
>>> import tempfile, pathlib
>>> root = pathlib.Path(tempfile.mkdtemp())
>>> with OutputFolder(root / "out", marker="summary.json") as out:
...     _ = out.write_text("a/data.csv", "t,x\\n0,1\\n")
...     _ = out.write_text("summary.json", "{}")
...     out.commit()
>>> sorted(p.name for p in (root / "out").iterdir())
['a', 'summary.json']
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from types import TracebackType

from backsim.errors import BacksimError

__all__ = [
    "file_sha256",
    "LOCK",
    "FolderInTheWayError",
    "OUTPUT_FILES",
    "OutputFolder",
    "OutputFolderError",
    "atomic_write",
    "inside",
    "is_output_file",
    "lock_folder",
    "name_problem",
    "prepare_folder",
    "unlock_folder",
]

#: Names of the files and folders backsim writes at the top of an output folder; no
#: variant may take one of them (compared without case, for case-insensitive disks).
OUTPUT_FILES = frozenset(
    {
        "summary.json",
        "comparison.png",
        "architecture.csv",
        "architecture.json",
        "architecture.png",
        "friction.png",
        "optimum.json",
        "evaluations.csv",
        "evaluations.json",
        "evaluations.jsonl",
        "pareto.json",
        "pareto.png",
        "report.html",
        "sweep.json",
        "sweep.lock",
        "sweep.parquet",
        "sweep.csv",
        "parts",
        "logs",
        "optimum",
    }
)
#: Names of the files backsim writes in a variant's folder (``DIR/NAME/...``).
RUN_FILES = frozenset(
    {
        "timeseries.csv",
        "timeseries.parquet",
        "partial_timeseries.csv",
        "duty_cycle.png",
        "valve.png",
        "drive.png",
    }
)
#: The longest name accepted for a file or folder made from a user's name.
MAX_NAME = 64
_NAME = re.compile(r"^[A-Za-z0-9_-](?:[A-Za-z0-9_.-]*[A-Za-z0-9_-])?$")
#: The lock file of an output folder (:func:`lock_folder`).
LOCK = ".backsim.lock"
#: The largest record of a folder's files read (a run writes a few kilobytes).
MAX_RECORD_BYTES = 1024 * 1024
_FILES = ".backsim-files.json"
_STAGING = ".staging-"


class FolderInTheWayError(BacksimError, IsADirectoryError):
    """A folder stands where a file is to be written (``filename`` is the path); an
    ``IsADirectoryError`` for callers that catch that."""


class OutputFolderError(BacksimError, OSError):
    """The output folder cannot be used: it is a file, not writable, or busy.

    ``path`` is the folder; the message says what to do.
    """

    def __init__(self, path: Path, problem: str) -> None:
        self.path = path
        super().__init__(f"--out {path}: {problem}")

    def __str__(self) -> str:
        return str(self.args[0])


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot be the name of an output file or folder, or None if it can.

    Accepted: 1 to 64 letters, digits, ``_``, ``-`` and dots inside (``design-2.5``).
    Refused: empty names, ``.`` and ``..``, path separators, names starting or ending
    with a dot, other characters, and the names of backsim's own output files
    (:data:`OUTPUT_FILES`).
    """
    if not name:
        return "an empty name"
    if len(name) > MAX_NAME:
        return f"longer than {MAX_NAME} characters"
    if "/" in name or "\\" in name:
        return "a path separator ('/' or '\\') in a name"
    if name.strip(".") == "":
        return "a dot name"
    if ".." in name:
        return "'..' in a name"
    if not _NAME.match(name):
        bad = sorted({c for c in name if not (c.isascii() and (c.isalnum() or c in "_.-"))})
        if bad:
            return f"the character(s) {' '.join(repr(c) for c in bad)}"
        return "a name starting or ending with a dot"
    if name.lower() in OUTPUT_FILES:
        return f"the name of an output file of backsim ({name})"
    return None


def is_output_file(relative: str) -> bool:
    """True if ``relative`` names a file backsim writes: one of :data:`OUTPUT_FILES` at
    the top of the folder; ``NAME/FILE`` with NAME a valid name and FILE one of
    :data:`RUN_FILES` (a variant's files) or of :data:`OUTPUT_FILES` (the files of one
    case of an architecture comparison); or ``CASE/NAME/FILE`` with FILE one of
    :data:`RUN_FILES` (a variant of such a case). Only such files are ever removed (a
    folder's record of its files could have been edited)."""
    parts = relative.split("/")
    *folders, name = parts
    if len(folders) > 2 or any(name_problem(f) is not None for f in folders):
        return False
    if len(folders) == 0:
        return name in OUTPUT_FILES
    if len(folders) == 1:
        return name in RUN_FILES or name in OUTPUT_FILES
    return name in RUN_FILES


def inside(root: Path, relative: str | Path) -> Path:
    """``root / relative``, proven to lie under ``root`` (symbolic links resolved).

    Raises :class:`OutputFolderError` for an absolute path, a ``..`` or a link that leads
    out of ``root``.
    """
    rel = Path(relative)
    if not str(relative) or not rel.parts or rel.is_absolute() or ".." in rel.parts:
        raise OutputFolderError(root, f"{str(relative)!r} is not a path inside the folder")
    path = root / rel
    base = root.resolve()
    target = path.resolve()
    if target != base and base not in target.parents:
        raise OutputFolderError(root, f"{str(relative)!r} leads outside the folder")
    return path


def prepare_folder(root: Path) -> bool:
    """Check that ``root`` can be an output folder and create it; returns whether it was
    created. Raises :class:`OutputFolderError` for an empty name, a dangling link, a
    file, or a folder that cannot be created or written."""
    if not str(root).strip():
        raise OutputFolderError(root, "an empty name; name a folder")
    if root.is_symlink() and not root.exists():
        raise OutputFolderError(root, "is a link to nothing; name a folder")
    if root.exists() and not root.is_dir():
        raise OutputFolderError(root, "is a file, not a folder; name a folder")
    created = not root.exists()
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputFolderError(
            root, f"cannot be created ({err.strerror or err}); name a writable folder"
        ) from None
    if not os.access(root, os.W_OK | os.X_OK):
        raise OutputFolderError(root, "is not writable; name a writable folder")
    return created


def _umask() -> int:
    # os.umask can only be read by setting it; set it back at once (single call site).
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: Path, write: Callable[[Path], object]) -> Path:
    """Write ``path`` through ``write(tmp)`` on a temporary file in the same folder, then
    rename it into place: the file is complete or absent (an old one untouched). The
    file gets the permissions a new file of the user gets (0666 less the umask). A
    link at ``path`` is replaced, its target untouched."""
    if path.is_dir() and not path.is_symlink():
        raise FolderInTheWayError(
            errno.EISDIR, "a folder is in the way of this file; remove or rename it", str(path)
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def lock_folder(root: Path) -> int:
    """Lock the output folder ``root`` (an existing folder) against every other backsim
    command writing there: a ``compare``, a ``sweep`` or an ``optimize``, whichever
    holds it, excludes the others. Returns the lock's file descriptor, for
    :func:`unlock_folder`.

    The lock is an advisory lock (``flock``) on ``root/.backsim.lock`` (:data:`LOCK`),
    which records the holder's process id. A link, or a hard-linked file, in its place
    is removed first: backsim never writes through a link (a crafted folder could aim
    it at any file). Where there is no ``fcntl`` (Windows) nothing is locked.

    Raises
    ------
    OutputFolderError
        The lock file cannot be written, is a folder, or another command holds the lock
        (the message gives its process id).
    """
    path = root / LOCK
    hard_linked = path.is_file() and not path.is_symlink() and path.stat().st_nlink > 1
    if hard_linked or path.is_symlink() or (path.exists() and not path.is_file()):
        if path.is_dir() and not path.is_symlink():
            raise OutputFolderError(root, f"{LOCK} is a folder; remove it")
        path.unlink()
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags, 0o666 & ~_umask())
    except OSError as err:
        raise OutputFolderError(
            root, f"cannot be written ({err.strerror or err}); name a writable folder"
        ) from None
    try:
        import fcntl
    except ImportError:  # Windows: no advisory lock; the staging still holds
        return fd
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip() or "?"
        os.close(fd)
        raise OutputFolderError(
            root,
            f"another backsim command (pid {holder}) is writing into this folder; "
            "wait for it to finish or name another --out",
        ) from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd


def unlock_folder(fd: int) -> None:
    """Release the lock :func:`lock_folder` returned (and close its descriptor)."""
    try:
        import fcntl

        fcntl.flock(fd, fcntl.LOCK_UN)
    except ImportError:  # no fcntl: nothing was locked
        pass
    os.close(fd)


class OutputFolder:
    """The output folder of one command: locked, staged, committed whole.

    Parameters
    ----------
    root : Path
        The ``--out`` folder; created if missing. Refused (:class:`OutputFolderError`)
        when it is a file, cannot be written, or another backsim command holds it.
    marker : str
        The file whose presence says the folder is complete (``"summary.json"``).
    staged : bool
        Stage the files and move them in at :meth:`commit` (True, the default); False
        for a study with its own documented scheme of complete files written as it
        runs (the sweep's parts, :mod:`backsim.studies.sweep.files`): the folder is
        checked and locked the same way, but :meth:`write` writes into it at once and
        :meth:`commit` removes nothing.

    Use it as a context manager: entering checks and locks the folder; files are
    written with :meth:`write` / :meth:`write_text` (into the staging folder) and
    :meth:`commit` moves them in. Leaving without a commit discards the staging folder
    and leaves the previous contents as they were; files written with
    :meth:`write_now` (partial results of a failed run) go in directly.
    """

    def __init__(self, root: Path, *, marker: str, staged: bool = True) -> None:
        self.root = Path(root)
        self.marker = marker
        self.staged = staged
        self._staging: Path | None = None
        self._lock_fd: int | None = None
        self._staged: list[str] = []
        self._committed = False
        self._created = False
        self._kept = False

    # -- context -----------------------------------------------------------------------

    def __enter__(self) -> OutputFolder:
        self.open()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def open(self) -> None:
        """Check, create and lock the folder; clean what killed runs left behind."""
        self._created = prepare_folder(self.root)
        self._lock_fd = lock_folder(self.root)
        self._clean_stale()
        if self.staged:
            self._staging = Path(tempfile.mkdtemp(prefix=_STAGING, dir=self.root))

    def close(self) -> None:
        """Discard the staging folder (if not committed) and release the lock; a folder
        this command created and left without results is removed again."""
        if self._staging is not None:
            shutil.rmtree(self._staging, ignore_errors=True)
            self._staging = None
        if self._created and not (self._committed or self._kept):
            for name in (LOCK, _FILES):
                (self.root / name).unlink(missing_ok=True)
            try:
                self.root.rmdir()
            except OSError:  # something else was put there meanwhile: leave it
                pass
        if self._lock_fd is not None:
            unlock_folder(self._lock_fd)
            self._lock_fd = None

    def _clean_stale(self) -> None:
        """Remove staging folders and temporary files of backsim's own files left by
        killed runs (we hold the lock, so no live command owns them). Links are not
        followed, and only names backsim gives its temporary files are removed."""
        for p in self.root.iterdir():
            if p.name.startswith(_STAGING) and p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
        mine = (*OUTPUT_FILES, _FILES)
        for p in self.root.glob(".*.tmp"):
            if any(p.name.startswith(f".{n}.") for n in mine) and p.is_file():
                p.unlink(missing_ok=True)
        for rel in self._previous():
            folder = self.root / rel.split("/")[0]
            if "/" in rel and folder.is_dir() and not folder.is_symlink():
                for p in folder.glob(".*.tmp"):
                    if any(p.name.startswith(f".{n}.") for n in RUN_FILES) and p.is_file():
                        p.unlink(missing_ok=True)

    # -- writing -----------------------------------------------------------------------

    def _staged_path(self, relative: str) -> Path:
        if not self.staged:
            return self.final(relative)
        if self._staging is None:
            raise AssertionError("OutputFolder used outside its 'with' block")
        return inside(self._staging, relative)

    def final(self, relative: str) -> Path:
        """Where ``relative`` lies once committed (under ``root``, proven)."""
        return inside(self.root, relative)

    def write(self, relative: str, write: Callable[[Path], object]) -> Path:
        """Stage ``relative`` (a path under the folder) through ``write(path)``; returns
        the path it will have once committed."""
        path = self._staged_path(relative)
        atomic_write(path, write)
        if relative not in self._staged:
            self._staged.append(relative)
        return self.final(relative)

    def write_text(self, relative: str, text: str) -> Path:
        """Stage a text file (UTF-8)."""
        return self.write(relative, lambda p: p.write_text(text, encoding="utf-8"))

    def write_now(self, relative: str, write: Callable[[Path], object]) -> Path:
        """Write ``relative`` into the folder at once (not staged): for partial results
        of a failed run, kept beside the previous complete contents."""
        path = self.final(relative)
        atomic_write(path, write)
        self._remember([relative])
        self._kept = True
        return path

    # -- committing --------------------------------------------------------------------

    def _previous(self) -> list[str]:
        """The files the previous run recorded (backsim's own record; a damaged or
        oversized one is ignored: then only this run's files are known)."""
        path = self.root / _FILES
        try:
            if path.stat().st_size > MAX_RECORD_BYTES:
                return []
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError):
            return []
        files = data.get("files", []) if isinstance(data, dict) else []
        return [f for f in files if isinstance(f, str)]

    def _remember(self, files: Iterable[str]) -> None:
        known = list(dict.fromkeys([*self._previous(), *files]))
        text = json.dumps({"files": known}, indent=1) + "\n"
        atomic_write(self.root / _FILES, lambda p: p.write_text(text, encoding="utf-8"))

    def commit(self) -> None:
        """Move the staged files into the folder, the marker last; remove the files of
        the previous run that this one did not write."""
        if not self.staged:  # the files are in place already (the study's own scheme)
            self._committed = True
            return
        if self._staging is None:
            raise AssertionError("OutputFolder.commit outside its 'with' block")
        new = list(self._staged)
        old = self._previous()
        # The marker goes first, so that no reader takes the mix below for a result.
        for rel in (self.marker, *old):
            if rel not in new or rel == self.marker:
                self._remove(rel)
        text = json.dumps({"files": new}, indent=1) + "\n"
        atomic_write(self.root / _FILES, lambda p: p.write_text(text, encoding="utf-8"))
        for rel in [r for r in new if r != self.marker] + [r for r in new if r == self.marker]:
            target, staged = self.final(rel), self._staged_path(rel)
            if not staged.exists():  # moved by a commit that was interrupted
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(staged, target)
        self._committed = True

    def _remove(self, relative: str) -> None:
        if not is_output_file(relative):  # a crafted record: only backsim's own names
            return
        try:
            path = self.final(relative)
        except OutputFolderError:  # a crafted file list: never leave the folder
            return
        if path.is_file() or path.is_symlink():
            path.unlink(missing_ok=True)
            parent = path.parent
            if parent != self.root:
                try:
                    parent.rmdir()  # only if it became empty
                except OSError:
                    pass


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of the file's bytes, as hex (what a study records of its case file,
    so that a resumed study can tell the file has changed)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
