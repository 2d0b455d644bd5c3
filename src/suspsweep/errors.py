"""The errors suspsweep raises for input it cannot use (pure, no I/O).

Every error class of the package derives from :class:`SuspsweepError`; its message is one line
that names the file, key or value. The command line turns a ``SuspsweepError`` into exit code 2
and anything else into exit code 1 ("internal error"), so that a bug inside a dependency is never
reported as bad input.
"""
from __future__ import annotations


class SuspsweepError(ValueError):
    """Bad input: a config, a file or a value that suspsweep cannot use (one-line message)."""
