"""The explore page: how long `suspsweep explore` takes (whole processes), how large the page is,
and how fast it draws and answers in a browser, for the first paper's Fig. 4 study (3 906 points)
and a 10^5-point study (the faint cloud decimated).

Browser figures are from headless Chromium (Debian's package, driven by playwright) with software
WebGL (no GPU here): an upper bound of what a desktop with a graphics card shows. Each is the
median of ``--repeat`` page loads; the page measures its own draws (``window.suspsweepExplore.timings``,
milliseconds of the plotly calls and the page's filtering).

Writes a Markdown section (``--out``).
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))

from _common import run_measured, write_markdown  # noqa: E402
from test_explore_browser import FLAGS  # noqa: E402  (the tests' Chromium flags: closed network, no GPU)

SUSPSWEEP = [sys.executable, "-m", "suspsweep"]


def study(tmp: Path, name: str, models: list[dict]) -> tuple[Path, Path]:
    cfg = yaml.safe_load((ROOT / "configs" / "paper_fig4.yaml").read_text())
    cfg.update(name=name, models=models, simulation={**cfg["simulation"], "method": "exact"})
    cfg.pop("output", None)
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    results, fronts = tmp / f"{name}.parquet", tmp / f"{name}_fronts.parquet"
    subprocess.run([*SUSPSWEEP, "--quiet", "run", str(path), "--out", str(results)], check=True, stdout=subprocess.DEVNULL)
    subprocess.run([*SUSPSWEEP, "--quiet", "pareto", str(results), "--out", str(fronts)], check=True, stdout=subprocess.DEVNULL)
    return results, fronts


def in_browser(page: Path, repeat: int) -> dict:
    """Medians over ``repeat`` loads: until the page is drawn [s], its first draw, a model switch,
    a brush and a pin [ms]."""
    from playwright.sync_api import sync_playwright

    rows = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=shutil.which("chromium"), args=FLAGS)
        for _ in range(repeat):
            tab = browser.new_page(viewport={"width": 1400, "height": 1500})
            t0 = time.perf_counter()
            tab.goto(page.resolve().as_uri(), timeout=300_000)
            tab.wait_for_function("window.suspsweepExplore && window.suspsweepExplore.ready", timeout=300_000)
            ready = time.perf_counter() - t0
            first = tab.evaluate("window.suspsweepExplore.timings.first_draw")
            tab.select_option("#model", "type2")
            switch = tab.evaluate("(t => t.diagram + t.parcoords + t.freqresp + t.pins)(window.suspsweepExplore.timings)")
            box = tab.evaluate("""() => { const r = document.querySelector('#parcoords rect.background').getBoundingClientRect();
                                          return [r.left + r.width / 2, r.top, r.height]; }""")
            tab.mouse.move(box[0], box[1] + 0.9 * box[2])
            tab.mouse.down()
            tab.mouse.move(box[0], box[1] + 0.5 * box[2], steps=8)
            tab.mouse.up()
            tab.wait_for_function("window.suspsweepExplore.timings.brush !== undefined", timeout=60_000)
            brush = tab.evaluate("window.suspsweepExplore.timings.brush")
            pid = tab.evaluate("window.suspsweepExplore.drawnFrontIds()[0]")
            xy = tab.evaluate(f"window.suspsweepExplore.pixelOf({pid})")
            tab.mouse.click(xy["x"], xy["y"])
            tab.wait_for_function("window.suspsweepExplore.timings.pin !== undefined", timeout=60_000)
            pin = tab.evaluate("window.suspsweepExplore.timings.pin")
            rows.append((ready, first, switch, brush, pin))
            tab.close()
        browser.close()
    return dict(zip(("ready_s", "first_ms", "switch_ms", "brush_ms", "pin_ms"), map(statistics.median, zip(*rows))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/bench_explore.md")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    fig4 = yaml.safe_load((ROOT / "configs" / "paper_fig4.yaml").read_text())["models"]
    large = [{"kind": "standard", "grid": {"fc": {"start": 0.8, "stop": 1.6, "num": 41}, "Dc": {"start": 0.18, "stop": 0.7, "num": 50}}},
             {"kind": "type2", "grid": {"fc_low": {"start": 0.8, "stop": 1.6, "num": 20},
                                        "Dc_low": {"start": 0.18, "stop": 0.7, "num": 50},
                                        "Dc_high": {"start": 0.0, "stop": 0.7, "num": 100}}}]
    lines = ["## The explore page", "",
             f"`python bench/bench_explore.py` on {os.cpu_count()} cores; `suspsweep explore` as whole processes "
             f"(median of {args.repeat}), the page in headless Chromium with software WebGL (median of {args.repeat} loads; "
             "ready: from opening the file until every view is drawn).", "",
             "| study | points | on the page | front points | explore [s] | peak memory [MiB] | page [MB] | ready [s] | first draw [ms] "
             "| model switch [ms] | brush [ms] | pin [ms] |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    from suspsweep.explore import read_page_data

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name, models in (("fig4", fig4), ("large", large)):
            results, fronts = study(tmp, name, models)
            page = tmp / f"{name}.html"
            runs = []
            for _ in range(args.repeat):
                wall, rss, code = run_measured([*SUSPSWEEP, "--quiet", "explore", str(results), str(fronts), "--out", str(page),
                                               "--force"], stdout=subprocess.DEVNULL)
                assert code == 0, code
                runs.append((wall, rss))
            data = read_page_data(page)
            b = in_browser(page, args.repeat)
            d = data["decimation"]
            lines.append(f"| {name} | {d['rows']} | {len(data['points'])} | {d['front_points']} | "
                         f"{statistics.median(w for w, _ in runs):.1f} | {statistics.median(r for _, r in runs):.0f} | "
                         f"{page.stat().st_size / 1e6:.1f} | {b['ready_s']:.1f} | {b['first_ms']:.0f} | {b['switch_ms']:.0f} | "
                         f"{b['brush_ms']:.0f} | {b['pin_ms']:.0f} |")
            print(lines[-1], flush=True)
    write_markdown(args.out, lines + [""])


if __name__ == "__main__":
    main()
