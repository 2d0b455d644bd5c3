"""Scale benchmark: whole `suspsweep run` processes from 10^3 to 10^6 points, 1 and 2 jobs, beside
the machine's own two-process ceiling, all measured in the same run. Two jobs run on the configs'
backend (threads) and, beside them, on loky worker processes (``execution.backend=loky``).

Writes a Markdown section (``--out``). Every figure is the median of ``--repeat`` fresh processes
(warm numba cache): wall time, points/s and the peak resident memory of the process (the parent,
which writes the parts and then the results file from them; a worker holds one chunk and the road).

The ceiling: the same pure numba compute loop run once alone and twice side by side, each in its
own process. On a shared virtual machine two processes need not get two cores' worth of work; the
ratio ``2 x alone / side-by-side`` is the largest 1 -> 2 jobs speed-up this machine can give now.
What the machine gives drifts within minutes (a neighbour's load), so the ceiling is sampled again
beside every row: each repeat runs one ceiling sample, then the row's 1-job, 2-job and loky
processes, and a row's speed-ups are divided by the median of its own ceiling samples. For Fig. 4
the lane kernel itself is also run split between two processes side by side: that loop's own
ceiling (vector floating-point work over ~40 arrays per point, where the spin loop is one scalar
dependency chain; the two need not scale alike on a shared machine).
"""
from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from _common import run_measured, write_markdown  # noqa: E402

SUSPSWEEP = str(Path(sys.executable).with_name("suspsweep"))
LOKY = "execution.backend=loky"  # two jobs on worker processes, beside the default threads

SPIN = textwrap.dedent("""
    import sys, time
    from numba import njit

    @njit  # compiled before the timed call; timing covers the loop only
    def spin(n):
        x = 0.0
        for i in range(n):
            x = x * 0.9999999 + 1.0e-3 * (i & 7)
        return x

    spin(10)
    t = time.perf_counter()
    spin(int(sys.argv[1]))
    print(time.perf_counter() - t)
""")


def _side_by_side(codes: list[str], *argv: str) -> float:
    """Start one fresh interpreter per code string together (each with ``argv``); the longest of
    the times [s] they print (each times its own loop, not its start-up)."""
    procs = [subprocess.Popen([sys.executable, "-c", c, *argv], stdout=subprocess.PIPE, text=True) for c in codes]
    outs = [p.communicate()[0] for p in procs]
    if any(p.returncode for p in procs):
        raise RuntimeError(f"a benchmark child failed (exit codes {[p.returncode for p in procs]})")
    return max(float(o) for o in outs)


def _spin_processes(copies: int, n: int) -> float:
    """Wall time [s] of ``copies`` processes of the spin loop started together (loop time only)."""
    return _side_by_side([SPIN] * copies, str(n))


def ceiling(repeat: int, n: int = 600_000_000) -> tuple[float, float, float]:
    """(alone [s], side by side [s], speed-up ceiling) as medians of ``repeat`` pairs."""
    alone, pair = [], []
    for _ in range(repeat):
        alone.append(_spin_processes(1, n))
        pair.append(_spin_processes(2, n))
    a, p = statistics.median(alone), statistics.median(pair)
    return a, p, 2 * a / p


def run_process(args: list[str]) -> tuple[float, float, float]:
    """Wall time [s], peak RSS [MiB] and the simulate phase [s] of one ``suspsweep run`` process
    (the phase from the run's own summary line: chunks out and back, no start-up)."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        wall, rss, status = run_measured([SUSPSWEEP, *args], stdout=out, stderr=err)
        if status != 0:
            err.seek(0)
            raise RuntimeError(f"suspsweep {' '.join(args)} failed: {err.read().decode()[-500:]}")
        out.seek(0)
        phase = re.search(r"simulate ([0-9.]+)", out.read().decode())
    return wall, rss, float(phase.group(1)) if phase else float("nan")


def _run_args(config: str, sets: list[str], jobs: int, tmp: str) -> list[str]:
    args = ["run", config, "--out", str(Path(tmp) / "bench.parquet"), "--force", "--jobs", str(jobs), "--quiet"]
    for s in sets:
        args += ["--set", s]
    return args


def row(config: str, variants: list[tuple[list[str], int]], repeat: int, tmp: str) -> tuple[list[tuple], float]:
    """Each ``(sets, jobs)`` variant's medians of wall [s], peak RSS [MiB] and simulate phase [s]
    over ``repeat`` processes, and the median ceiling of samples taken beside them: every repeat
    runs one ceiling sample, then one process of each variant."""
    runs: list[list[tuple]] = [[] for _ in variants]
    ceilings = []
    for _ in range(repeat):
        ceilings.append(ceiling(1)[2])
        for runs_of, (sets, jobs) in zip(runs, variants):
            runs_of.append(run_process(_run_args(config, sets, jobs, tmp)))
    medians = [tuple(statistics.median(r[i] for r in rs) for i in range(3)) for rs in runs]
    return medians, statistics.median(ceilings)


def type2_grid(n_points: int) -> str:
    """A type2 grid over the Fig. 4 ranges with ``n_points`` points (a x b x c)."""
    shapes = {10**3: (10, 10, 10), 10**4: (20, 20, 25), 10**5: (40, 50, 50), 10**6: (100, 100, 100)}
    a, b, c = shapes[n_points]
    return ("models=[{kind: type2, grid: {"
            f"fc_low: {{start: 0.8, stop: 1.6, num: {a}}}, Dc_low: {{start: 0.18, stop: 0.7, num: {b}}}, "
            f"Dc_high: {{start: 0.0, stop: 0.7, num: {c}}}}}}}]")


KERNEL_ONLY = textwrap.dedent("""
    import sys, time
    import numpy as np
    sys.path.insert(0, {src!r})
    from suspsweep import load_config
    from suspsweep.engine.points import model_blocks, preflight, resolved_of
    from suspsweep.engine.evaluation import rk4_columns
    from suspsweep import iso2631
    cfg = load_config({cfg!r})
    pre = preflight(cfg)
    cols, v, size = pre.columns, cfg.vehicle_obj, 256
    sos = iso2631.digital_sos(pre.road.dt)
    rk4_columns(v, pre.road, cfg.simulation.t_settle, "standard", resolved_of(cols, "standard", np.arange(2)), 2, sos=sos)
    n, total, half = len(cols["point_id"]), 0.0, {half}
    for i in range(0, n, size):
        if half >= 0 and (i // size) % 2 != half:  # one of two processes: every other block
            continue
        idx = np.arange(i, min(i + size, n))
        sub = {{c: a[idx] for c, a in cols.items()}}
        for kind, j in model_blocks(sub["model"]):
            p = resolved_of(sub, kind, j)
            t = time.perf_counter()
            rk4_columns(v, pre.road, cfg.simulation.t_settle, kind, p, len(j), pre.stable[idx][j], sos=sos)
            total += time.perf_counter() - t
    print(total)
""")


def fans_out(config: str, sets: list[str], n_points: int) -> bool:
    """Whether ``--jobs 2`` splits this sweep over two workers (the sweep's own rule); where it does
    not, both job counts run on one thread, the same path."""
    from suspsweep import load_config
    from suspsweep.engine.executor import runs_in_process

    return not runs_in_process(load_config(config, sets), 2, n_points)


def kernel_only(config: str, repeat: int) -> float:
    """Median time [s] of the lane kernel alone over every point of ``config`` (one process)."""
    code = KERNEL_ONLY.format(src=str(ROOT / "src"), cfg=config, half=-1)
    return statistics.median(_side_by_side([code]) for _ in range(repeat))


def kernel_pair(config: str, repeat: int) -> float:
    """Median time [s] of the lane kernel over the points of ``config`` split between two processes
    side by side (every other block of 256 points each; the slower one's kernel time): the
    two-process ceiling of this very loop, with no sweep around it."""
    codes = [KERNEL_ONLY.format(src=str(ROOT / "src"), cfg=config, half=h) for h in (0, 1)]
    return statistics.median(_side_by_side(codes) for _ in range(repeat))


SERIAL_PARTS = textwrap.dedent("""
    import sys, time
    t0 = time.perf_counter()
    sys.path.insert(0, {src!r})
    import suspsweep.cli, suspsweep.engine.sweep, pyarrow.compute, pyarrow.parquet
    t1 = time.perf_counter()
    from suspsweep import kernel
    t2 = time.perf_counter()
    kernel._compiled_lanes()
    print(t1 - t0, t2 - t1, time.perf_counter() - t2)
""")


FLOOR = textwrap.dedent("""
    import time
    t0 = time.perf_counter()
    import numpy, pyarrow.parquet
    print(time.perf_counter() - t0)
""")


def _printed_medians(code: str, repeat: int) -> tuple[float, ...]:
    """Medians over ``repeat`` fresh interpreters running ``code`` of the numbers it prints (one
    line of floats)."""
    runs = [tuple(map(float, subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                                            text=True).stdout.split())) for _ in range(repeat)]
    return tuple(statistics.median(col) for col in zip(*runs))


def serial_floor(repeat: int) -> tuple[float, float]:
    """Medians [s], in fresh processes, of the least serial work any run has: the interpreter
    starting and exiting (``python -c pass``, whole process), and importing numpy and pyarrow's
    Parquet writer (no run can do without either)."""
    start = statistics.median(run_measured([sys.executable, "-c", "pass"])[0] for _ in range(repeat))
    return start, _printed_medians(FLOOR, repeat)[0]


def best_speedup(serial: float, parallel: float, ceiling: float) -> float:
    """Amdahl: the 1 -> 2 jobs speed-up of a run with ``serial`` s that no job count shortens and
    ``parallel`` s (on one job) that two jobs run ``ceiling`` times faster."""
    return (serial + parallel) / (serial + parallel / ceiling)


def serial_parts(repeat: int) -> tuple[float, float, float]:
    """Medians [s], each in a fresh process (warm numba cache), of three serial pieces of an RK4
    run: importing what ``run`` imports (the CLI, the sweep with pyarrow, pydantic and the
    config models), numba with the kernel module, and the first load of the lane kernel."""
    return _printed_medians(SERIAL_PARTS.format(src=str(ROOT / "src")), repeat)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="results/bench_scale.md")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--max-exact", type=int, default=10**6)
    ap.add_argument("--max-rk4", type=int, default=10**5)
    args = ap.parse_args()
    fig4 = str(ROOT / "configs" / "paper_fig4.yaml")
    r = args.repeat
    with tempfile.TemporaryDirectory() as tmp:
        run_process(_run_args(fig4, ["simulation.duration=0.2", "simulation.t_settle=0.1"], 2, tmp))  # warm the cache
        alone, pair, ceil_start = ceiling(r)
        print(f"ceiling: alone {alone:.2f} s, side by side {pair:.2f} s -> {ceil_start:.2f}x")
        kern = kernel_only(fig4, r)
        kern_pair = kernel_pair(fig4, r)
        parts = serial_parts(r)
        floor = serial_floor(r)
        (f1, f2, f2p), ceil = row(fig4, [([], 1), ([], 2), ([LOKY], 2)], r, tmp)
        print(f"fig4: kernel {kern:.2f} s (two halves side by side {kern_pair:.2f} s), 1 job {f1[0]:.2f} s, 2 jobs {f2[0]:.2f} s (loky {f2p[0]:.2f} s), "
              f"ceiling beside them {ceil:.2f}x")
        rows = []
        for method, sizes, extra in (
                ("exact", [n for n in (10**3, 10**4, 10**5, 10**6) if n <= args.max_exact], ["simulation.method=exact"]),
                ("rk4", [n for n in (10**3, 10**4, 10**5) if n <= args.max_rk4],
                 ["simulation.duration=10", "simulation.t_settle=1"])):
            for n in sizes:
                sets = extra + [type2_grid(n)]
                (one, two, procs), c = row(fig4, [(sets, 1), (sets, 2), (sets + [LOKY], 2)], r, tmp)
                rows.append((method, n, one, two, fans_out(fig4, sets, n), procs, c))
                print(f"{method} {n}: 1 job {one[0]:.2f} s {one[1]:.0f} MiB, 2 jobs {two[0]:.2f} s {two[1]:.0f} MiB, "
                      f"loky {procs[0]:.2f} s, ceiling beside them {c:.2f}x")
    bound = best_speedup(f1[0] - f1[2], f1[2], ceil)  # the 1-job run's serial part stays serial
    # and with the first chunk's serial work too (numba's import, the first kernel load)
    first = parts[1] + parts[2]
    bound_first = best_speedup(f1[0] - f1[2] + first, f1[2] - first, ceil)
    fig4_floor = floor[0] + floor[1] + first  # no chunk can run before the kernel is loaded
    ceilings = [ceil] + [x[6] for x in rows]
    lines = [
        "## Scale (whole `suspsweep run` processes, warm numba cache)",
        "",
        f"Median of {r} fresh processes each. Two-process ceiling of this machine, measured in the same run: "
        f"a pure numba loop takes {alone:.2f} s alone and {pair:.2f} s as two copies side by side at the start, "
        f"a speed-up ceiling of **{ceil_start:.2f}x** for two jobs. It drifts (a shared machine), so it is sampled "
        f"again beside every row (one sample per repeat, between the row's processes), and each row's speed-ups "
        f"are divided by its own median: {min(ceilings):.2f}x to {max(ceilings):.2f}x in this run.",
        "",
        f"### `configs/paper_fig4.yaml` (RK4, 3906 points x 105 000 steps; ceiling beside it {ceil:.2f}x, "
        f"0.9 x ceiling = {0.9 * ceil:.2f}x)",
        "",
        "| what | wall (s) | vs kernel-only | speed-up | vs ceiling |",
        "|---|---:|---:|---:|---:|",
        f"| lane kernel alone, same points (in one process, no imports) | {kern:.2f} | 1.00 | | |",
        f"| the same split between two processes side by side (this loop's own ceiling) | {kern_pair:.2f} | "
        f"{kern_pair / kern:.2f} | {kern / kern_pair:.2f}x | {kern / kern_pair / ceil:.2f} |",
        f"| `suspsweep run --jobs 1` | {f1[0]:.2f} | {f1[0] / kern:.2f} | 1.00x | |",
        f"| `suspsweep run --jobs 2` (threads) | {f2[0]:.2f} | {f2[0] / kern:.2f} | {f1[0] / f2[0]:.2f}x | "
        f"{f1[0] / f2[0] / ceil:.2f} |",
        f"| same on loky processes (`--set {LOKY}`) | {f2p[0]:.2f} | {f2p[0] / kern:.2f} | {f1[0] / f2p[0]:.2f}x | "
        f"{f1[0] / f2p[0] / ceil:.2f} |",
        f"| its simulate phase alone (the run's summary line), 1 job | {f1[2]:.2f} | {f1[2] / kern:.2f} | 1.00x | |",
        f"| its simulate phase alone, 2 jobs (threads) | {f2[2]:.2f} | {f2[2] / kern:.2f} | {f1[2] / f2[2]:.2f}x | "
        f"{f1[2] / f2[2] / ceil:.2f} |",
        f"| its simulate phase alone, 2 loky processes | {f2p[2]:.2f} | {f2p[2] / kern:.2f} | "
        f"{f1[2] / f2p[2]:.2f}x | {f1[2] / f2p[2] / ceil:.2f} |",
        "",
        f"The rest of each run is serial: start-up (interpreter, imports, config) and `prepare` (points, road, Wk "
        f"filter design; on threads starting the thread pool, on loky the workers starting): {f1[0] - f1[2]:.2f} s with 1 job, {f2[0] - f2[2]:.2f} s "
        f"with 2 threads, {f2p[0] - f2p[2]:.2f} s with 2 loky processes. With serial time S and simulate time P "
        f"(1 job), two jobs can at best give (S + P) / (S + P / ceiling) = **{bound:.2f}x** here, "
        f"{bound / ceil:.2f} of the ceiling. Measured apart in fresh processes (median of {r}): importing what "
        f"`run` imports (the CLI, the sweep with pyarrow, pydantic and the config models; no pandas) {parts[0]:.2f} s, "
        f"numba and the kernel module {parts[1]:.2f} s, the first load of the lane kernel from the warm cache "
        f"{parts[2]:.2f} s (numba's registries and scipy.linalg for its BLAS check, docs/sweep.md). The last two "
        "are not in S: the first chunk does them, inside the simulate phase, one thread while the other waits. "
        f"Counted as serial too, they lower the bound to **{bound_first:.2f}x**, {bound_first / ceil:.2f} of the "
        f"ceiling (measured: {f1[0] / f2[0]:.2f}x).",
        "",
        "Targets: end to end with 2 jobs <= 1.3 x kernel-only: "
        f"**{f2[0] / kern:.2f}** ({'met' if f2[0] / kern <= 1.3 else 'not met'}); 1 -> 2 jobs >= 0.9 x ceiling: "
        f"**{f1[0] / f2[0] / ceil:.2f}** ({'met' if f1[0] / f2[0] >= 0.9 * ceil else 'not met'}). Against the "
        f"lane kernel's own two-process speed-up ({kern / kern_pair:.2f}x) instead of the spin loop's: whole run "
        f"{f1[0] / f2[0] / (kern / kern_pair):.2f}, simulate phase {f1[2] / f2[2] / (kern / kern_pair):.2f}.",
        "",
        f"The least serial work any RK4 run can have, measured in fresh processes: the interpreter starting and "
        f"exiting {floor[0]:.2f} s, importing numpy and pyarrow's Parquet writer {floor[1]:.2f} s, numba with the "
        f"kernel module and the first load of the compiled kernel {first:.2f} s (no chunk, on a thread or in a "
        f"worker process, runs before it): **{fig4_floor:.2f} s**. With only that serial and the rest of this "
        f"run's simulate phase ({f1[2] - first:.2f} s) scaling by the full ceiling, two jobs would give "
        f"**{best_speedup(fig4_floor, f1[2] - first, ceil):.2f}x**, "
        f"{best_speedup(fig4_floor, f1[2] - first, ceil) / ceil:.2f} of the ceiling.",
        "",
        "### Type 2 grids over the Fig. 4 ranges (RK4: 10 s road of 1 ms steps)",
        "",
        "`2 jobs as`: `2 threads` splits the sweep over two threads; a sweep of one chunk runs on one thread "
        "whatever `--jobs` (`1 thread`: both columns time the same path and differ by noise). On loky, a sweep of "
        "less than 3 s of estimated work stays in the parent (starting a worker process costs about a second). "
        "Peak RSS is the parent's (a loky worker's own memory, one chunk and the mapped road, is not in it).",
        "",
        "| method | points | 1 job (s) | points/s | peak RSS (MiB) | 2 jobs as | 2 jobs (s) | points/s | peak RSS (MiB) | ceiling beside | speed-up | vs ceiling | simulate phase speed-up | vs ceiling | 2 loky processes (s) | speed-up |",
        "|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for method, n, one, two, split, procs, c in rows:
        phase = (f"{one[2] / two[2]:.2f}x | {one[2] / two[2] / c:.2f} |" if split and two[2] > 0 else "- | - |")
        lines.append(f"| {method} | {n:,} | {one[0]:.2f} | {n / one[0]:,.0f} | {one[1]:.0f} | "
                     f"{'2 threads' if split else '1 thread'} | {two[0]:.2f} | {n / two[0]:,.0f} | {two[1]:.0f} | "
                     f"{c:.2f}x | {one[0] / two[0]:.2f}x | {one[0] / two[0] / c:.2f} | " + phase +
                     f" {procs[0]:.2f} | {one[0] / procs[0]:.2f}x |")
    mid_exact = [x for x in rows if x[0] == "exact" and x[1] == 10**5]
    big_exact = [x for x in rows if x[0] == "exact" and x[1] == 10**6]
    big_rk4 = [x for x in rows if x[0] == "rk4" and x[1] == 10**5]
    lines += [""]
    if mid_exact:
        _, n, one, two, _, _, c = mid_exact[0]
        least = floor[0] + floor[1]
        lines.append(
            f"Target: 1 -> 2 jobs of the 10^5-point exact sweep >= 0.9 x ceiling: **{one[0] / two[0] / c:.2f}** "
            f"({'met' if one[0] / two[0] >= 0.9 * c else 'not met'}). Its serial part (start-up and `prepare`, "
            f"1 job) is {one[0] - one[2]:.2f} s: the best two jobs can then give is "
            f"{best_speedup(one[0] - one[2], one[2], c) / c:.2f} of the ceiling, and with only the interpreter, "
            f"numpy and pyarrow ({least:.2f} s) serial, {best_speedup(least, one[2], c) / c:.2f}, both with the "
            f"simulate phase scaling by the full ceiling (measured: {one[2] / two[2] / c:.2f} of it).")
    if big_exact:
        t = big_exact[0][3][0]
        lines.append(f"Target: 10^6-point exact study <= 60 s with 2 jobs: **{t:.1f} s** ({'met' if t <= 60 else 'not met'}).")
    if big_rk4:
        t = big_rk4[0][3][0]
        lines.append(f"Target: 10^5-point RK4 study (10 s road) <= 30 s with 2 jobs: **{t:.1f} s** "
                     f"({'met' if t <= 30 else 'not met'}).")
    lines += [
        "",
        "Memory: a thread holds one chunk's arrays (the road is shared); a loky worker holds one chunk and the "
        "road (mapped from one file). Finished chunks stream to `<out>.parts/` as they arrive and are dropped; "
        "the results file is written from the parts a row group at a time, so the parent's peak does not grow "
        "with the number of points (studies of 10^7 points: `results/bench_large.md`).",
        "",
    ]
    write_markdown(args.out, lines)


if __name__ == "__main__":
    main()
