"""The errors suspsweep raises for input it cannot use (pure, no I/O).

Every error class of the package derives from :class:`SuspsweepError`; its message is one line
that names the file, key or value. The command line turns a ``SuspsweepError`` into exit code 2
and anything else into exit code 1 ("internal error"), so that a bug inside a dependency is never
reported as bad input.
"""
from __future__ import annotations

import re


class SuspsweepError(ValueError):
    """Bad input: a config, a file or a value that suspsweep cannot use (one-line message)."""


_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f]")


def one_line(text: str, limit: int = 200) -> str:
    """``text`` as one printable line: control bytes escaped, cut at ``limit`` characters."""
    text = _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", str(text)).replace("\n", " ").replace("\r", " ")
    text = " ".join(text.split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def did_you_mean(name: str, choices) -> str:
    """``"; did you mean 'x'?"`` for the closest of ``choices`` to a mistyped ``name`` (difflib), or ``""``."""
    import difflib

    close = difflib.get_close_matches(str(name), [str(c) for c in choices], n=1)
    return f"; did you mean {close[0]!r}?" if close else ""
