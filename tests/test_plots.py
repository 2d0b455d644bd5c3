"""Every plot kind and the conflict-diagram commands on a small sweep (rendered, non-empty images)."""
import pandas as pd
import pytest
from typer.testing import CliRunner

from suspsweep import load_config
from suspsweep.cli import app
from suspsweep.storage import read_metadata
from suspsweep.sweep import run_sweep

runner = CliRunner()


@pytest.fixture(scope="module")
def quick_results(tmp_path_factory):
    d = tmp_path_factory.mktemp("quick")
    cfg = load_config("configs/quick.yaml", ["simulation.duration=6", "simulation.t_settle=1"])
    out = d / "quick.parquet"
    run_sweep(cfg, out=out, jobs=1)
    return out


def _png_ok(path):
    assert path.is_file() and path.stat().st_size > 15_000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_pareto_cli_prints_optima_and_writes_fronts(quick_results, tmp_path):
    fr, png = tmp_path / "fronts.parquet", tmp_path / "fronts.png"
    res = runner.invoke(app, ["pareto", str(quick_results), "--out", str(fr), "--plot", str(png)])
    assert res.exit_code == 0, res.output
    for text in ("standard:", "type2:", "comfort-optimal", "safety-optimal", "vs standard: comfort-optimal zc_iso_rms"):
        assert text in res.output
    fronts = pd.read_parquet(fr)
    assert set(fronts["model"]) == {"standard", "type1", "type2"} and "front_index" in fronts
    meta = read_metadata(fr)
    assert meta["objectives"] == ["fdyn_rms", "zc_iso_rms"] and meta["source"].endswith("quick.parquet")
    _png_ok(png)


def test_pareto_cli_options(quick_results):
    res = runner.invoke(app, ["pareto", str(quick_results), "--objective", "zcw_rms", "--feasible-only"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["pareto", str(quick_results), "--x", "nope"])
    assert res.exit_code == 2 and "no column 'nope'" in res.output
    res = runner.invoke(app, ["pareto", "missing.parquet"])
    assert res.exit_code == 2 and "no such results file" in res.output


@pytest.mark.parametrize("model", ["type1", "type2", "standard"])
def test_plot_carpet(quick_results, tmp_path, model):
    png = tmp_path / f"carpet_{model}.png"
    res = runner.invoke(app, ["plot", "carpet", str(quick_results), "--model", model, "--out", str(png)])
    assert res.exit_code == 0, res.output
    _png_ok(png)


def test_plot_carpet_unknown_model(quick_results, tmp_path):
    res = runner.invoke(app, ["plot", "carpet", str(quick_results), "--model", "sa_force", "--out", str(tmp_path / "x.png")])
    assert res.exit_code == 2 and "'sa_force' is not one of" in res.output


def test_plot_fronts_of_two_files(quick_results, tmp_path):
    png = tmp_path / "f.png"
    res = runner.invoke(app, ["plot", "fronts", str(quick_results), str(quick_results), "--model", "type2", "--out", str(png)])
    assert res.exit_code == 0, res.output
    _png_ok(png)


def test_plot_freqresp_from_results_and_from_settings(quick_results, tmp_path):
    png = tmp_path / "fr.png"
    res = runner.invoke(app, ["plot", "freqresp", "configs/quick.yaml", "--results", str(quick_results), "--out", str(png)])
    assert res.exit_code == 0, res.output
    _png_ok(png)
    png2 = tmp_path / "fr2.svg"
    res = runner.invoke(app, ["plot", "freqresp", "configs/quick.yaml", "--set", "type2.fc_low=0.8",
                              "--set", "type2.Dc_high=0.0", "--out", str(png2)])
    assert res.exit_code == 0, res.output
    assert png2.read_text().lstrip().startswith("<?xml")
    res = runner.invoke(app, ["plot", "freqresp", "configs/quick.yaml", "--set", "sa_force.Ba=1"])
    assert res.exit_code == 2 and "need a linear model" in res.output


def test_plot_timeseries(tmp_path):
    ts = tmp_path / "ts.parquet"
    res = runner.invoke(app, ["simulate", "configs/quick.yaml", "--model", "type1", "--set", "simulation.duration=4",
                              "--out", str(ts)])
    assert res.exit_code == 0, res.output
    png = tmp_path / "ts.png"
    res = runner.invoke(app, ["plot", "timeseries", str(ts), "--out", str(png)])
    assert res.exit_code == 0, res.output
    _png_ok(png)
