"""Dotted key paths and the words the case reader's messages are built from.

A message of the reader names the key at fault as a dotted path
(``variants.table2.A_p``, ``duty_cycle."cylinder.x_p".filter``), says what was found in
the engineer's words (``got an array``) and offers the names meant (``did you mean
A_p?``).
"""

from __future__ import annotations

import json
import re

from backsim.errors import did_you_mean

# did_you_mean is backsim.errors' (one hint format for every message), re-exported for the
# case modules that build their messages from this one.
__all__ = ["did_you_mean", "key_path", "type_words"]

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def key_path(prefix: str, *parts: str) -> str:
    """The dotted key path ``prefix.part...``; ``prefix`` is a path already, new parts
    that are not bare TOML keys (``cylinder.x_p``) are quoted."""
    out = [prefix] if prefix else []
    for p in parts:
        if _BARE_KEY.match(p):
            out.append(p)
        elif p.isprintable():
            out.append(f'"{p}"')
        else:  # control characters (NUL, newlines) are shown escaped, never raw
            out.append(json.dumps(p))
    return ".".join(out)


def type_words(value: object) -> str:
    """What a TOML value is, in words: ``"an integer"``, ``"an array"``, ``"a table"``."""
    names = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}
    names.update({list: "an array", dict: "a table"})
    return names.get(type(value), type(value).__name__)
