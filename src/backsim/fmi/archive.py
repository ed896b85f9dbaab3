"""Compiling an FMU's C source for this platform and packing the ``.fmu`` archive.

An FMU is a zip archive with ``modelDescription.xml`` at its root, the shared library
in ``binaries/<platform>/<modelIdentifier>.<ext>`` (FMI 2.0 names the platforms
``linux64``, ``darwin64``, ...), and here also the C source in ``sources/`` (it needs
nothing but the C library's ``math.h``, so an importer can build it for another
target: a hardware-in-the-loop computer).
"""

from __future__ import annotations

import io
import platform
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from backsim.fmi.errors import FmuError
from backsim.simulate.jit import compiler

__all__ = ["FLAGS", "binary_folder", "compile_source", "pack"]

#: The C compiler's flags: only the fmi2* functions are exported from the library.
FLAGS = ("-O1", "-shared", "-fPIC", "-fvisibility=hidden", "-fno-math-errno")
#: Seconds gcc may take on a model's source.
COMPILE_TIMEOUT_S = 600


def binary_folder() -> tuple[str, str]:
    """The FMI 2.0 platform folder and library extension of this machine
    (``("linux64", ".so")``); raises :class:`FmuError` where FMI 2.0 names none."""
    machine = platform.machine().lower()
    bits64 = sys.maxsize > 2**32
    if sys.platform.startswith("linux") and machine in ("x86_64", "amd64"):
        return "linux64", ".so"
    if sys.platform.startswith("linux") and machine in ("i386", "i686", "x86"):
        return "linux32", ".so"
    if sys.platform == "darwin" and bits64:
        return "darwin64", ".dylib"
    raise FmuError(
        f"FMU export builds binaries for Linux (x86) and macOS; this machine is "
        f"{sys.platform} {machine}, which FMI 2.0 has no binary folder for"
    )


def compile_source(source: str, identifier: str) -> bytes:
    """The shared library built from ``source`` by the C compiler (``$CC``, gcc or cc).

    Raises :class:`FmuError` if there is no compiler or it fails.
    """
    cc = compiler()
    if cc is None:
        raise FmuError(
            "no C compiler found: an FMU holds the model compiled to machine code. "
            "Install gcc (or set $CC to a C compiler) and export again."
        )
    _, ext = binary_folder()
    with tempfile.TemporaryDirectory(prefix="backsim-fmu-") as tmp:
        c_file = Path(tmp) / f"{identifier}.c"
        library = Path(tmp) / f"{identifier}{ext}"
        c_file.write_text(source, encoding="utf-8")
        try:
            done = subprocess.run(
                [cc, *FLAGS, str(c_file), "-o", str(library), "-lm"],
                capture_output=True,
                text=True,
                timeout=COMPILE_TIMEOUT_S,
            )
        except (OSError, subprocess.SubprocessError) as err:
            raise FmuError(f"the C compiler {cc} could not be run: {err}") from None
        if done.returncode != 0:
            tail = " ".join((done.stderr or done.stdout).strip().splitlines()[-3:])
            raise FmuError(f"the C compiler {cc} failed on the FMU's source: {tail}")
        return library.read_bytes()


def pack(identifier: str, description: str, library: bytes, source: str) -> bytes:
    """The ``.fmu`` archive (zip, deflated) of a model description, its shared library
    for this platform and its C source."""
    folder, ext = binary_folder()
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", description)
        zf.writestr(f"binaries/{folder}/{identifier}{ext}", library)
        zf.writestr(f"sources/{identifier}.c", source)
    return buffer.getvalue()
