"""``suspsweep`` and ``python -m suspsweep``: signals handled first, then the CLI is loaded.

Loading the CLI (typer, numpy) takes about a second on a busy machine; a Ctrl-C or SIGTERM in that
time still ends with one line and exit code 130 / 143, not a traceback or death by the signal.
"""
from __future__ import annotations

import sys

from suspsweep.interrupt import install, stop_code, stop_word


def main() -> None:
    try:
        # inside the try: a signal can land the moment its handler is in place, before install returns
        install()
        from suspsweep.cli import main as cli_main

        # the CLI turns a stop inside a command into its line and code itself; one that lands while
        # it is still building the command (typer's command tree, the stream guards) arrives here
        cli_main()
    except KeyboardInterrupt as exc:
        code = stop_code(exc)
        sys.stderr.write(f"suspsweep: {stop_word(code)}\n")
        sys.exit(code)


if __name__ == "__main__":
    main()
