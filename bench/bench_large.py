"""Studies larger than memory: whole `suspsweep run` and `suspsweep pareto` processes of 10^6, 3x10^6
and 10^7 exact points and 10^5 RK4 points (10 s road), with the peak resident memory of the whole
process tree (the command and every process it starts), wall time and points/s; the same 10^6 study
and its fronts by the code before streaming (``--baseline-rev``) as the same-run baseline; and the
cost model extrapolated to 10^8 and 10^9 points on N workers.

Writes a Markdown section (``--out``). Peak memory of the tree: the sum of the resident set sizes
of the process and all its descendants, sampled every 50 ms from /proc (a thread pool is one
process; loky or dask workers are counted with it).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from _common import write_markdown  # noqa: E402

FIG4 = str(ROOT / "configs" / "paper_fig4.yaml")
GIB = 1024.0

#: the last commit whose runs held the whole results table in memory (the same-run baseline)
BASELINE_REV = "ac13882"
#: type2 grids over the Fig. 4 ranges: points -> (fc_low, Dc_low, Dc_high) values
SHAPES = {10**5: (40, 50, 50), 10**6: (100, 100, 100), 3 * 10**6: (100, 150, 200), 10**7: (200, 200, 250)}

# Starts the command in a small interpreter of its own and samples the resident memory of its whole
# process tree (the command and its descendants) every 50 ms from /proc.
_TREE = textwrap.dedent("""
    import os, subprocess, sys, time
    page = os.sysconf("SC_PAGE_SIZE")

    def tree_rss(root):
        parents = {}
        for d in os.listdir("/proc"):
            if d.isdigit():
                try:
                    with open(f"/proc/{d}/stat") as fh:
                        parents[int(d)] = int(fh.read().rsplit(")", 1)[1].split()[1])
                except (OSError, IndexError, ValueError):
                    pass
        members, grew = {root}, True
        while grew:
            grew = False
            for pid, ppid in parents.items():
                if ppid in members and pid not in members:
                    members.add(pid)
                    grew = True
        total = 0
        for pid in members:
            try:
                with open(f"/proc/{pid}/statm") as fh:
                    total += int(fh.read().split()[1]) * page
            except (OSError, IndexError, ValueError):
                pass
        return total

    t0 = time.perf_counter()
    proc = subprocess.Popen(sys.argv[2:], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    peak = 0
    while proc.poll() is None:
        peak = max(peak, tree_rss(proc.pid))
        time.sleep(0.05)
    out = proc.stdout.read().decode(errors="replace")
    wall = time.perf_counter() - t0
    with open(sys.argv[1], "w") as fh:
        fh.write(f"{wall!r} {peak} {proc.returncode}\\n" + out)
""")


def measured(argv: list[str], env: dict | None = None) -> tuple[float, float, str]:
    """Wall time [s], peak RSS of the process tree [MiB] and output of one fresh process."""
    with tempfile.TemporaryDirectory() as tmp:
        result = Path(tmp) / "result"
        subprocess.run([sys.executable, "-c", _TREE, str(result), *argv], env=env or os.environ, check=True)
        head, _, out = result.read_text().partition("\n")
        wall, peak, code = head.split()
    if int(code) != 0:
        raise RuntimeError(f"{' '.join(argv)} failed ({code}): {out[-800:]}")
    return float(wall), int(peak) / 2**20, out


def grid(n: int) -> str:
    a, b, c = SHAPES[n]
    return ("models=[{kind: type2, grid: {"
            f"fc_low: {{start: 0.8, stop: 1.6, num: {a}}}, Dc_low: {{start: 0.18, stop: 0.7, num: {b}}}, "
            f"Dc_high: {{start: 0.0, stop: 0.7, num: {c}}}}}}}]")


def suspsweep(src: Path) -> tuple[list[str], dict]:
    """The command line and environment of ``python -m suspsweep`` from the package in ``src``."""
    return [sys.executable, "-m", "suspsweep"], {**os.environ, "PYTHONPATH": str(src)}


def run_study(src: Path, n: int, method: str, out: Path, jobs: int = 2) -> tuple[float, float]:
    cmd, env = suspsweep(src)
    sets = [grid(n)] + (["simulation.method=exact"] if method == "exact" else
                        ["simulation.duration=10", "simulation.t_settle=1"])
    argv = [*cmd, "run", FIG4, "--out", str(out), "--force", "--quiet", "--jobs", str(jobs)]
    for s in sets:
        argv += ["--set", s]
    wall, peak, _ = measured(argv, env)
    return wall, peak


def run_pareto(src: Path, results: Path, fronts: Path) -> tuple[float, float]:
    cmd, env = suspsweep(src)
    wall, peak, _ = measured([*cmd, "pareto", str(results), "--out", str(fronts), "--force"], env)
    return wall, peak


def every_point_once(path: Path, n: int) -> bool:
    """Whether the file's point ids are 0 .. n-1, each once, in order (read a row group at a time)."""
    import numpy as np
    import pyarrow.parquet as pq

    expect = 0
    for batch in pq.ParquetFile(path).iter_batches(columns=["point_id"], batch_size=1 << 20):
        ids = batch.column(0).to_numpy()
        if not np.array_equal(ids, np.arange(expect, expect + len(ids))):
            return False
        expect += len(ids)
    return expect == n


def same_fronts(a: Path, b: Path) -> bool:
    import pyarrow.parquet as pq

    ta, tb = pq.read_table(a), pq.read_table(b)
    return ta.replace_schema_metadata(None).equals(tb.replace_schema_metadata(None))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="results/bench_large.md")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--big-repeat", type=int, default=1, help="repeats of the 10^7-point study")
    ap.add_argument("--baseline-rev", default=BASELINE_REV,
                    help="commit before streaming whose 10^6 study is the baseline (checked out as a git worktree; '' for none)")
    args = ap.parse_args()
    src = ROOT / "src"
    r = args.repeat
    rows, checks = {}, {}
    with tempfile.TemporaryDirectory(dir=ROOT / "results") as tmp:
        tmp = Path(tmp)
        old = None
        if args.baseline_rev:
            old = tmp / "baseline-src"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--quiet", str(old), args.baseline_rev],
                           check=True)
        try:
            run_study(src, 10**5, "exact", tmp / "warm.parquet")  # warm caches
            if old is not None:
                run_study(old / "src", 10**5, "exact", tmp / "warm.parquet")
            e6 = tmp / "exact_1e6.parquet"
            fronts6 = tmp / "exact_1e6_fronts.parquet"
            # the 10^6 study, new and before interleaved (a shared machine drifts within minutes), and
            # around the 10^7 run: its linearity is taken against the 10^6 runs beside it
            samples = {"new": [], "old": [], "new_pareto": [], "old_pareto": []}

            def one_e6_round():
                samples["new"].append(run_study(src, 10**6, "exact", e6))
                samples["new_pareto"].append(run_pareto(src, e6, fronts6))
                if old is not None:
                    samples["old"].append(run_study(old / "src", 10**6, "exact", tmp / "old.parquet"))
                    samples["old_pareto"].append(run_pareto(old / "src", tmp / "old.parquet", tmp / "old_fronts.parquet"))

            for _ in range(max(1, r // 2)):
                one_e6_round()
            for n, method, reps in ((10**7, "exact", args.big_repeat), (3 * 10**6, "exact", 1), (10**5, "rk4", r)):
                out = tmp / f"{method}_{n}.parquet"
                fronts = tmp / f"{method}_{n}_fronts.parquet"
                runs = [run_study(src, n, method, out) for _ in range(reps)]
                par = [run_pareto(src, out, fronts) for _ in range(reps if n < 10**7 else 1)]
                rows[(method, n)] = {"wall": statistics.median(w for w, _ in runs), "rss": max(p for _, p in runs),
                                     "pareto_wall": statistics.median(w for w, _ in par),
                                     "pareto_rss": max(p for _, p in par), "bytes": out.stat().st_size, "reps": reps}
                checks[(method, n)] = every_point_once(out, n)
                print(method, n, rows[(method, n)], "every point once:", checks[(method, n)], flush=True)
                out.unlink()
                if n == 10**7:
                    for _ in range(r - max(1, r // 2)):
                        one_e6_round()
            rows[("exact", 10**6)] = {"wall": statistics.median(w for w, _ in samples["new"]),
                                      "rss": max(p for _, p in samples["new"]),
                                      "pareto_wall": statistics.median(w for w, _ in samples["new_pareto"]),
                                      "pareto_rss": max(p for _, p in samples["new_pareto"]),
                                      "bytes": e6.stat().st_size, "reps": len(samples["new"])}
            checks[("exact", 10**6)] = every_point_once(e6, 10**6)
            rows = dict(sorted(rows.items(), key=lambda kv: (kv[0][0] != "exact", kv[0][1])))
            base = None
            if old is not None:
                base = {"wall": statistics.median(w for w, _ in samples["old"]), "rss": max(p for _, p in samples["old"]),
                        "pareto_wall": statistics.median(w for w, _ in samples["old_pareto"]),
                        "pareto_rss": max(p for _, p in samples["old_pareto"]),
                        "same_fronts": same_fronts(tmp / "old_fronts.parquet", fronts6),
                        "ratio": statistics.median(n[0] / o[0] for n, o in zip(samples["new"], samples["old"]))}
                print("baseline", base, flush=True)
        finally:
            if old is not None:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)], check=False)
    e6, e7, e3 = rows[("exact", 10**6)], rows[("exact", 10**7)], rows[("exact", 3 * 10**6)]
    rk = rows[("rk4", 10**5)]
    linear = e7["wall"] / (10 * e6["wall"])
    # the cost model: time per point with 2 workers from the 10^7 run (start-up is under a second of
    # it); memory of the tree a' + b' n through the 10^6 and 10^7 runs
    b_t = e7["wall"] / 10**7
    a_t = 0.0
    b_m = max(0.0, (e7["rss"] - e6["rss"]) / (9 * 10**6))
    a_m = e6["rss"] - b_m * 10**6
    per_point_disk = e7["bytes"] / 10**7
    lines = [
        "## Studies larger than memory (whole processes, exact path unless said, 2 jobs)",
        "",
        f"Type 2 grids over the Fig. 4 ranges. Peak RSS is that of the whole process tree (the command and every "
        f"process it starts), sampled every 50 ms; wall time and points/s are medians of {r} fresh processes "
        f"(10^7 and 3x10^6: {args.big_repeat} and 1). The 10^6 study runs alternately with the code before, half "
        "of its runs before the 10^7 study and half after it. `every point once`: the file's point ids, read "
        "back, are 0 .. n-1, each once and in order.",
        "",
        "| study | run wall (s) | points/s | run peak RSS (MiB) | file (MB) | `pareto` wall (s) | `pareto` peak RSS (MiB) | every point once |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for (method, n), v in rows.items():
        lines.append(f"| {method} {n:,} | {v['wall']:.1f} | {n / v['wall']:,.0f} | {v['rss']:.0f} | "
                     f"{v['bytes'] / 1e6:.0f} | {v['pareto_wall']:.1f} | {v['pareto_rss']:.0f} | "
                     f"{'yes' if checks[(method, n)] else 'NO'} |")
    if base is not None:
        lines += [f"| exact 1,000,000, the code before streaming (interleaved; its time / this: "
                  f"{1 / base['ratio']:.2f}) | {base['wall']:.1f} | "
                  f"{10**6 / base['wall']:,.0f} | {base['rss']:.0f} | | {base['pareto_wall']:.1f} | "
                  f"{base['pareto_rss']:.0f} | |"]
    lines += [
        "",
        "Targets:",
        f"- 10^7-point exact study, 2 jobs, peak RSS of all processes <= 1 GiB: **{e7['rss']:.0f} MiB** "
        f"({'met' if e7['rss'] <= GIB else 'not met'}); wall time linear in points, within 10 % of 10 x the "
        f"10^6 run: **{linear:.2f}** x ({'met' if abs(linear - 1) <= 0.10 else 'not met'}).",
        f"- `pareto` on the 10^7 file, peak RSS <= 1 GiB: **{e7['pareto_rss']:.0f} MiB** "
        f"({'met' if e7['pareto_rss'] <= GIB else 'not met'}).",
        f"- 3x10^6 points: study **{e3['rss']:.0f} MiB**, `pareto` **{e3['pareto_rss']:.0f} MiB**, every point "
        f"exactly once: {'yes' if checks[('exact', 3 * 10**6)] else 'NO'} "
        f"({'met' if max(e3['rss'], e3['pareto_rss']) <= GIB and checks[('exact', 3 * 10**6)] else 'not met'}).",
        f"- RK4 10^5 points with a 10 s road: {rk['wall']:.1f} s, {rk['rss']:.0f} MiB.",
    ]
    if base is not None:
        lines.append(f"- Fronts of the 10^6 study from the streamed `pareto` equal the code before's, row for row: "
                     f"{'yes' if base['same_fronts'] else 'NO'}.")
    lines += [
        "",
        "Cost model (from the runs of this table): wall time "
        f"{b_t * 1e6:.1f} s per 10^6 points with 2 workers (the 10^7 run); memory {a_m:.0f} MiB + "
        f"{b_m * 1e6:.2f} MiB per 10^6 points (a resume's bool per point, the part log's ranges); the file "
        f"{per_point_disk:.0f} bytes per point, and as much again in parts until the final write.",
        "",
        "| points | workers | wall time (model) | peak RSS (model) | disk (file + parts) | the code before: its 10^6 peak, scaled |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    old_per_point = (base["rss"] / 10**6) if base is not None else 0.55 * 1000 / 2**20
    for n in (10**8, 10**9):
        for workers in (2, 16, 128):
            t = a_t + b_t * n * 2 / workers  # the per-point work splits over the workers; start-up does not
            shown = f"{t / 3600:.1f} h" if t >= 3600 else f"{t / 60:.0f} min"
            lines.append(f"| {n:.0e} | {workers} | {shown} | {a_m + b_m * n:.0f} MiB on the client | "
                         f"{2 * per_point_disk * n / 1e9:.0f} GB | {old_per_point * n / 1024:.0f} GiB |")
    lines += [
        "",
        "The wall-time model assumes chunks scale with the workers as they do on two here (exact chunks are "
        "independent, about 0.25 s each, and their results come back at about 190 bytes per point pickled); the client "
        "holds at most two chunks per worker in flight and one row group (131 072 rows) while writing.",
        "",
    ]
    write_markdown(args.out, lines)
    (Path(args.out).with_suffix(".json")).write_text(json.dumps({f"{m} {n}": v for (m, n), v in rows.items()}, indent=1))


if __name__ == "__main__":
    main()
