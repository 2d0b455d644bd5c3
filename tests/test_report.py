"""`make report` runs end to end on configs/quick.yaml."""
import os
import subprocess

import pytest

from suspsweep.files import markdown as md
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow  # the whole report: sweeps, refinement, figures, closed loop
def test_make_report_on_quick_config(tmp_path):
    out = tmp_path / "reproduction.md"
    res = subprocess.run(["make", "-s", "report", "REPORT_CONFIG=configs/quick.yaml", f"REPORT={out}",
                          "CALIBRATION_SCAN=tests/data/quick_tire_scan.yaml",
                          "CALIBRATED_CONFIG=tests/data/quick_calibrated.yaml"],
                         cwd=ROOT, capture_output=True, text=True, env={**os.environ, "MAKEFLAGS": ""})
    assert res.returncode == 0, res.stdout + res.stderr
    text = out.read_text()
    assert md.malformed_rows(text) == [] and len(md.tables_of(text)) >= 4
    assert text.startswith("<!-- suspsweep: {")
    for heading in ("## Claims and numbers", "## Figures", "## Sensitivity to what the paper does not state",
                    "## Where the grid stops: `suspsweep refine --extend`",
                    "## Second paper: force-controlled semi-active damping (Whitlock, Sect. S)"):
        assert heading in text
    assert "| Type 2 comfort-optimal `zc_iso_rms` vs standard | about -25% |" in text
    # the calibration: before the sensitivity table, its targets, the claims used and predicted, the
    # sensitivity rows of the calibrated tire and its closed-loop block
    cal = text.index("## Calibrated to the published settings")
    assert cal < text.index("## Sensitivity to what the paper does not state")
    assert "| type2 | safety | fc_low = 1.2, Dc_low = 0.7, Dc_high = 0.42 |" in text
    assert "| Standard safety-optimal setting | `fc` = 1.5 Hz, `Dc` = 0.44 (Koch et al. 2011b) |" in text[cal:]
    assert "| used (a target) |" in text and "| predicted |" in text
    assert "quick_calibrated.yaml` runs the car with cw = 450,000 N/m, dw = 600 N s/m" in text
    assert "By that test the tire is plausible for a passenger car" in text  # 13.0 Hz, damping 0.053
    assert "calibrated tire cw = 450,000 N/m, dw = 600 N s/m, d_high refers to c_phys |" in text
    assert "### On the calibrated tire" in text
    for fig in ("calibration.png", "calibrated_carpet_type2.png", "calibrated_fronts.png"):
        assert (tmp_path / "figures" / fig).stat().st_size > 15_000, fig
    assert "asymmetric damper, d_tension/d_compression = 3 (RK4)" in text and "waviness w = 2.5 (RK4)" in text
    assert "| Fig. S-4a: a smoother body velocity as Ba rises | monotone |" in text
    assert "| Hence suspension travel attenuated as Ba rises |" in text
    for fig in ("carpet_type1.png", "fronts.png", "freqresp.png", "whitlock_fig_s4.png"):
        assert (tmp_path / "figures" / fig).stat().st_size > 15_000
        assert f"figures/{fig}" in text
    # the explore page next to the report, linked from it, with every point of the sweep
    from suspsweep.explore import read_page_data

    assert "[explore_fig4.html](explore_fig4.html)" in text
    page = read_page_data(tmp_path / "explore_fig4.html")
    assert len(page["points"]) == 25 and {f["model"] for f in page["fronts"]} == {"standard", "type1", "type2"}


def test_make_run_names_every_output_after_the_config():
    """`make run CONFIG=configs/quick.yaml` post-processes results/quick*, never the Fig. 4 files,
    and replaces a file only through a rule that make found out of date."""
    res = subprocess.run(["make", "-n", "-B", "run", "CONFIG=configs/quick.yaml"], cwd=ROOT, capture_output=True,
                         text=True, env={**os.environ, "MAKEFLAGS": ""})
    assert res.returncode == 0, res.stderr
    cmds = [line for line in res.stdout.splitlines() if "bin/suspsweep" in line]
    assert any("run configs/quick.yaml --out results/quick.parquet" in c for c in cmds)
    for c in cmds:
        if "compare" not in c:
            assert "paper_fig4" not in c, c
    for name in ("results/quick_fronts.parquet", "results/quick_carpet_type2.png", "results/quick_freqresp.png",
                 "results/quick_maps_type2.json"):
        assert any(name in c for c in cmds), name


def test_make_run_on_a_scenario_config_draws_fronts_but_no_single_carpet():
    res = subprocess.run(["make", "-n", "-B", "run", "CONFIG=configs/load_cases.yaml"], cwd=ROOT, capture_output=True,
                         text=True, env={**os.environ, "MAKEFLAGS": ""})
    assert res.returncode == 0, res.stderr
    cmds = [line for line in res.stdout.splitlines() if "bin/suspsweep" in line]
    assert any("pareto results/load_cases.parquet" in c for c in cmds)
    assert not any("plot carpet" in c or " adapt " in c or "freqresp" in c for c in cmds), cmds


def test_report_refuses_a_nonlinear_model_before_any_figure(tmp_path):
    import pytest

    from suspsweep import load_config
    from suspsweep.errors import ConfigError
    from suspsweep.report import build_report

    cfg = load_config(ROOT / "configs/whitlock_semiactive.yaml")  # sa_force, sa_nominal: not linear
    with pytest.raises(ConfigError, match=r"models\[\d\]\.kind: method 'exact' needs a linear model.*the report"):
        build_report(cfg, tmp_path / "r.md", tmp_path / "figures", sensitivity=False)
    assert list(tmp_path.iterdir()) == []


def test_a_report_stopped_half_way_leaves_no_figure_behind(tmp_path, monkeypatch):
    import pytest

    from suspsweep import report, load_config
    from suspsweep.engine.sweep import run_sweep

    cfg = load_config(ROOT / "configs/quick.yaml", ["simulation.method=exact"])
    results = run_sweep(cfg, jobs=1)

    def fail(*args):
        raise RuntimeError("stopped after the first figures")

    monkeypatch.setattr(report, "_extended", fail)
    with pytest.raises(RuntimeError, match="stopped"):
        report.build_report(cfg, tmp_path / "r.md", tmp_path / "figures", sensitivity=False, results=results)
    assert list(tmp_path.iterdir()) == []


def test_report_jobs_reach_every_sweep_refine_and_adaptation_sweep(monkeypatch):
    """`report --jobs 3`: the grid-extension sweep and its refine, the sensitivity sweeps and the
    closed loop's adaptation sweep all get 3 (spies on the engine entries, canned results)."""
    import types

    import pandas as pd
    import pytest

    from suspsweep import load_config, report
    from suspsweep.analysis import refine
    from suspsweep.closedloop import comparison
    from suspsweep.engine import sweep

    cfg = load_config(ROOT / "configs/quick.yaml", ["simulation.method=exact"])
    base = sweep.run_sweep(cfg, jobs=1)
    seen = []

    def fake_sweep(c, **kw):
        seen.append(("sweep", kw.get("jobs")))
        return pd.concat([base.assign(scenario_id=i) for i in range(20)]) if c.scenarios else base

    def fake_refine(*a, **kw):
        seen.append(("refine", kw.get("jobs")))
        return types.SimpleNamespace(frame=base, simulated=0, reports=[])

    class Stop(Exception):
        pass

    def fake_maps(c, kinds, jobs=None):
        seen.append(("maps", jobs))
        raise Stop

    monkeypatch.setattr(report, "run_sweep", fake_sweep)
    monkeypatch.setattr(refine, "refine", fake_refine)
    monkeypatch.setattr(comparison, "maps_from_sweep", fake_maps)
    report._extended(cfg, 3)
    report._sensitivity(cfg, 3)
    with pytest.raises(Stop):
        report._closed_loop(load_config(ROOT / "configs/table1_country_road.yaml"), Path("."), str, 3)
    assert len(seen) >= 5 and set(seen) == {("sweep", 3), ("refine", 3), ("maps", 3)}
    # and the adaptation sweep itself gets them
    monkeypatch.undo()
    def stop_sweep(c, **kw):
        seen.append(("maps sweep", kw.get("jobs")))
        raise Stop

    monkeypatch.setattr(sweep, "run_sweep", stop_sweep)
    with pytest.raises(Stop):
        comparison.maps_from_sweep(load_config(ROOT / "configs/table1_country_road.yaml"), ["type2"], jobs=3)
    assert seen[-1] == ("maps sweep", 3)
