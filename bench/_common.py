"""Helpers shared by the benchmark scripts (timing medians, writing the Markdown table)."""
from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Starts the command and waits for it, from a small interpreter of its own: the peak resident
# memory that the kernel reports for a child (ru_maxrss) also counts the memory of the process it
# was forked from, up to its exec, and a benchmark process is larger than the commands it times.
_LAUNCHER = """
import os, subprocess, sys, time
t0 = time.perf_counter()
proc = subprocess.Popen(sys.argv[2:])
_, status, usage = os.wait4(proc.pid, 0)
wall = time.perf_counter() - t0
with open(sys.argv[1], "w") as fh:
    fh.write(f"{wall!r} {usage.ru_maxrss} {os.waitstatus_to_exitcode(status)}")
"""


def median_time(fn, repeat: int) -> float:
    """Median wall time [s] of ``repeat`` calls of ``fn``."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def run_measured(argv: list[str], env: dict | None = None, **popen) -> tuple[float, float, int]:
    """Run ``argv`` as a fresh process: wall time [s], its own peak resident memory [MiB] and exit
    code. ``popen``: ``stdout``/``stderr`` as for :class:`subprocess.Popen` (the command's streams)."""
    with tempfile.TemporaryDirectory() as tmp:
        result = Path(tmp) / "result"
        subprocess.run([sys.executable, "-c", _LAUNCHER, str(result), *argv],
                       env=os.environ if env is None else env, check=False, **popen)
        wall, rss_kib, code = result.read_text().split()
    return float(wall), int(rss_kib) / 1024.0, int(code)


def write_markdown(path: str | Path, lines: list[str]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    print(f"wrote {path}")
    return path
