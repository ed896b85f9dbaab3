"""Compiled model functions: C code from CasADi, built once by the C compiler and cached.

The functions a run evaluates at every integrator step (residual, Jacobian, root
functions) are generated as C by CasADi's code generator and compiled into a shared
library. The library's file name is a hash of the generated source, the compiler and
its flags, so that a second process, a sweep worker or a re-run of the same model loads
it from the cache without compiling; a model with another structure gets another file.

The cache folder is ``$BACKSIM_CACHE_DIR``, else ``$XDG_CACHE_HOME/backsim/jit``, else
``~/.cache/backsim/jit``. ``BACKSIM_JIT=0`` turns compiled code off.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from backsim.errors import BacksimError

__all__ = [
    "compiler",
    "cache_folder",
    "compile_functions",
    "compile_library",
    "jit_default",
    "JitError",
]

_FLAGS = ("-O1", "-shared", "-fPIC", "-fno-math-errno")


class JitError(BacksimError, RuntimeError):
    """The C compiler failed on generated code (the simulator then falls back)."""


def compiler() -> str | None:
    """The C compiler to use (``$CC`` or gcc or cc), or None if there is none."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def jit_default() -> bool:
    """Whether compiled code is used when the caller does not say (``jit=None``)."""
    flag = os.environ.get("BACKSIM_JIT", "").strip().lower()
    if flag in ("0", "false", "no", "off"):
        return False
    return compiler() is not None


def cache_folder() -> Path:
    """Where compiled model libraries are kept."""
    if os.environ.get("BACKSIM_CACHE_DIR"):
        return Path(os.environ["BACKSIM_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "backsim" / "jit"


def compile_library(
    functions: list[ca.Function],
    name: str = "model",
    extra_source: str = "",
    extra_args: tuple[str, ...] = (),
) -> Path:
    """A shared library of the C code CasADi generates for ``functions`` (followed by
    ``extra_source``), from the cache or compiled now; returns its path.

    ``extra_args`` are passed to the compiler after the source (libraries to link).
    Raises :class:`JitError` if there is no compiler or compiling fails.
    """
    cc = compiler()
    if cc is None:
        raise JitError("no C compiler found (gcc, cc or $CC)")
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False, "verbose": False})
    for f in functions:
        gen.add(f)
    source = gen.dump() + extra_source
    key = hashlib.sha256(
        "\n".join(
            [source, cc, " ".join(_FLAGS + extra_args), ca.__version__]  # type: ignore[attr-defined]
        ).encode()
    ).hexdigest()[:24]
    library = cache_folder() / f"{name}_{key}.so"
    if not library.exists():
        _build(cc, source, library, extra_args)
    return library


def compile_functions(functions: list[ca.Function], name: str = "model") -> list[ca.Function]:
    """The same functions, evaluated by compiled C code from the cache.

    Raises :class:`JitError` if there is no compiler or compiling fails.
    """
    library = compile_library(functions, name)
    return [ca.external(f.name(), str(library)) for f in functions]


def _build(cc: str, source: str, library: Path, extra_args: tuple[str, ...] = ()) -> None:
    """Compile ``source`` into ``library``, atomically (concurrent builders are safe)."""
    try:
        library.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise JitError(f"cannot create the cache folder {library.parent}: {err}") from None
    with tempfile.TemporaryDirectory(prefix="backsim-jit-") as tmp:
        c_file = Path(tmp) / "model.c"
        c_file.write_text(source)
        out = Path(tmp) / library.name
        try:
            done = subprocess.run(
                [cc, *_FLAGS, str(c_file), "-o", str(out), *extra_args, "-lm"],
                capture_output=True,
                text=True,
                timeout=600,
            )
        except (OSError, subprocess.SubprocessError) as err:
            raise JitError(f"{cc} could not be run: {err}") from None
        if done.returncode != 0:
            tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
            raise JitError(f"{cc} failed: {' '.join(tail)}")
        try:
            # A unique staging file in the cache folder, then an atomic rename: builders
            # in other processes or threads never see half a library.
            fd, staged = tempfile.mkstemp(prefix=f".{library.name}.", dir=library.parent)
            with os.fdopen(fd, "wb") as dst, open(out, "rb") as src:
                shutil.copyfileobj(src, dst)
            os.replace(staged, library)
        except OSError as err:
            raise JitError(f"cannot write {library}: {err}") from None
