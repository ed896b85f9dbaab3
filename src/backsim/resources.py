"""What this machine can hold: a guard against allocations that would not fit.

Checks against memory are made *before* an allocation whose size the user's input
decides (output points, table rows), so that a careless ``output_step`` ends with a
message instead of a ``MemoryError`` or the kernel's out-of-memory kill.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["available_memory", "format_bytes"]


def available_memory() -> int | None:
    """Memory [bytes] this process can still allocate: the smaller of the system's
    ``MemAvailable`` and what the cgroup (container) limit leaves; None if unknown."""
    found: list[int] = []
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                found.append(int(line.split()[1]) * 1024)
                break
    except (OSError, ValueError, IndexError):
        pass
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit != "max":
            used = int(Path("/sys/fs/cgroup/memory.current").read_text().strip())
            found.append(max(int(limit) - used, 0))
    except (OSError, ValueError):
        pass
    if not found:
        try:  # other POSIX systems
            found.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (AttributeError, OSError, ValueError):
            return None
    return min(found)


def format_bytes(n: float) -> str:
    """``n`` bytes for a message: ``"1.2 GB"``, ``"350 MB"``."""
    for unit, size in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"
