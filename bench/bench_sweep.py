"""Sweep benchmark: throughput with 1 and 2 jobs, JIT cost on a cold and a warm cache, peak memory.

Writes a Markdown section (``--out``). Throughput numbers are medians of ``--repeat`` full runs of
``configs/paper_fig4.yaml`` in this process (warm numba cache); cold/warm JIT and memory are
measured in fresh subprocesses so that nothing of this process leaks into them.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "bench"))

from suspsweep import load_config  # noqa: E402
from suspsweep.sweep import run_sweep_detailed, sweep_size  # noqa: E402
from _common import median_time, write_markdown  # noqa: E402


def throughput(cfg, jobs: int, repeat: int) -> tuple[float, int]:
    return median_time(lambda: run_sweep_detailed(cfg, jobs=jobs), repeat), repeat


def child(code: str, env: dict | None = None) -> tuple[float, float]:
    """Run ``code`` in a fresh interpreter; wall time [s] and peak RSS [MiB] of that process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", code], env={**os.environ, **(env or {})})
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if status != 0:
        raise RuntimeError(f"benchmark child failed ({status})")
    return wall, usage.ru_maxrss / 1024.0


SWEEP_CODE = textwrap.dedent("""
    import sys; sys.path.insert(0, {src!r})
    from suspsweep import load_config
    from suspsweep.sweep import run_sweep
    cfg = load_config({cfg!r}, {overrides!r})
    run_sweep(cfg, jobs=1)
""")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="results/bench_sweep.md")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    cfg_path = ROOT / "configs" / "paper_fig4.yaml"
    cfg = load_config(cfg_path)
    n = sweep_size(cfg)["total"]
    steps = int(round(cfg.simulation.duration / cfg.simulation.dt))
    run_sweep_detailed(load_config(cfg_path, ["simulation.duration=0.2", "simulation.t_settle=0.1"]), jobs=2)  # warm
    t1, r1 = throughput(cfg, 1, args.repeat)
    t2, r2 = throughput(cfg, 2, args.repeat)
    print(f"1 job {t1:.1f} s, 2 jobs {t2:.1f} s")

    tiny = ["simulation.duration=0.2", "simulation.t_settle=0.1",
            "models=[{kind: type2, grid: {fc_low: [1.0]}}, {kind: sa_force, grid: {Ba_ratio: [1.0]}}]"]
    code = SWEEP_CODE.format(src=str(ROOT / "src"), cfg=str(cfg_path), overrides=tiny)
    with tempfile.TemporaryDirectory() as cache:
        cold, _ = child(code, {"NUMBA_CACHE_DIR": cache})
        warm, _ = child(code, {"NUMBA_CACHE_DIR": cache})
    print(f"JIT cold {cold:.1f} s, warm {warm:.1f} s")

    mem = {}
    for npts in (1000, 10000):
        grid = f"{{fc: {{start: 0.8, stop: 1.6, num: {npts // 10}}}, Dc: {{start: 0.18, stop: 0.7, num: 10}}}}"
        over = ["simulation.duration=2", "simulation.t_settle=1", f"models=[{{kind: standard, grid: {grid}}}]"]
        mem[npts] = child(SWEEP_CODE.format(src=str(ROOT / "src"), cfg=str(cfg_path), overrides=over))
        print(f"{npts} points: {mem[npts][1]:.0f} MiB peak")

    lines = [
        "## Sweep throughput (`configs/paper_fig4.yaml`)",
        "",
        f"{n} points, {steps} steps of {cfg.simulation.dt:g} s each ({n * steps:.3g} point-steps); warm cache; "
        f"median of {r1} runs (1 job) and {r2} runs (2 jobs, {cfg.execution.backend}).",
        "",
        "| jobs | wall (s) | points/s | point-steps/s | speed-up |",
        "|---:|---:|---:|---:|---:|",
        f"| 1 | {t1:.2f} | {n / t1:,.0f} | {n * steps / t1:.3g} | 1.00x |",
        f"| 2 | {t2:.2f} | {n / t2:,.0f} | {n * steps / t2:.3g} | {t1 / t2:.2f}x |",
        "",
        "In one process, run after run, so this is the fan-out a notebook sees: threads start nothing (on loky "
        "the workers stay up between sweeps, imports and the numba cache paid once per worker); whole "
        "`suspsweep run` processes, with the machine's two-process ceiling beside them, are in the scale section.",
        "",
        "## JIT cost (fresh process, 2-point sweep of 0.2 s)",
        "",
        "| numba cache | wall incl. imports (s) |",
        "|---|---:|",
        f"| cold (empty NUMBA_CACHE_DIR) | {cold:.2f} |",
        f"| warm (same cache, second run) | {warm:.2f} |",
        "",
        "## Peak memory (fresh process, 1 job, 2 s of road)",
        "",
        "| points | peak RSS (MiB) | wall (s) |",
        "|---:|---:|---:|",
        f"| 1 000 | {mem[1000][1]:.0f} | {mem[1000][0]:.1f} |",
        f"| 10 000 | {mem[10000][1]:.0f} | {mem[10000][0]:.1f} |",
        "",
        f"Growth from 1 000 to 10 000 points: {mem[10000][1] - mem[1000][1]:+.0f} MiB (the results table itself "
        f"is ~{10000 * 30 * 8 / 2**20:.1f} MiB): flat, results excepted.",
        "",
    ]
    write_markdown(args.out, lines)


if __name__ == "__main__":
    main()
