"""Every plot kind and the conflict-diagram commands on a small sweep (rendered, non-empty images)."""
from pathlib import Path
import pandas as pd
import pytest
from typer.testing import CliRunner

from suspsweep import load_config
from suspsweep.cli import app
from suspsweep.storage import read_metadata
from suspsweep.sweep import run_sweep

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

runner = CliRunner()


@pytest.fixture(scope="module")
def quick_results(tmp_path_factory):
    d = tmp_path_factory.mktemp("quick")
    cfg = load_config(str(CONFIGS / "quick.yaml"), ["simulation.duration=6", "simulation.t_settle=1"])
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
    res = runner.invoke(app, ["plot", "freqresp", str(CONFIGS / "quick.yaml"), "--results", str(quick_results), "--out", str(png)])
    assert res.exit_code == 0, res.output
    _png_ok(png)
    png2 = tmp_path / "fr2.svg"
    res = runner.invoke(app, ["plot", "freqresp", str(CONFIGS / "quick.yaml"), "--set", "type2.fc_low=0.8",
                              "--set", "type2.Dc_high=0.0", "--out", str(png2)])
    assert res.exit_code == 0, res.output
    assert png2.read_text().lstrip().startswith("<?xml")
    res = runner.invoke(app, ["plot", "freqresp", str(CONFIGS / "quick.yaml"), "--set", "sa_force.Ba=1"])
    assert res.exit_code == 2 and "need a linear model" in res.output


def test_plot_timeseries(tmp_path):
    ts = tmp_path / "ts.parquet"
    res = runner.invoke(app, ["simulate", str(CONFIGS / "quick.yaml"), "--model", "type1", "--set", "simulation.duration=4",
                              "--out", str(ts)])
    assert res.exit_code == 0, res.output
    png = tmp_path / "ts.png"
    res = runner.invoke(app, ["plot", "timeseries", str(ts), "--out", str(png)])
    assert res.exit_code == 0, res.output
    _png_ok(png)


@pytest.fixture
def figures(monkeypatch):
    """Every figure the plot functions save, kept open for inspection (texts, axes)."""
    import suspsweep.storage as storage

    saved = []
    original = storage.save_figure_atomic

    def keep(fig, path, **kw):
        saved.append(fig)
        fig.canvas.draw()
        return original(fig, path, **kw)

    monkeypatch.setattr(storage, "save_figure_atomic", keep)
    return saved


def _texts(fig):
    import matplotlib.text

    return [t.get_text() for t in fig.findobj(matplotlib.text.Text) if t.get_visible() and t.get_text()]


@pytest.mark.parametrize("args", [
    ["plot", "carpet", "{r}", "--model", "type2"], ["plot", "carpet", "{r}", "--model", "standard"],
    ["plot", "fronts", "{r}"], ["plot", "freqresp", str(CONFIGS / "quick.yaml"), "--results", "{r}"],
    ["pareto", "{r}", "--plot", "{out}"],
])
def test_plots_have_no_overlapping_text(quick_results, tmp_path, figures, args):
    from suspsweep.plots import overlapping_texts

    out = tmp_path / "p.png"
    args = [a.format(r=quick_results, out=out) for a in args]
    if "--plot" not in args:
        args += ["--out", str(out)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert len(figures) == 1
    assert overlapping_texts(figures[0]) == []


def test_carpet_labels_lines_and_spells_out_cohd(quick_results, tmp_path, figures):
    assert runner.invoke(app, ["plot", "carpet", str(quick_results), "--model", "type2", "--out",
                               str(tmp_path / "c.png")]).exit_code == 0
    texts = _texts(figures[0])
    assert "0.8 Hz" in texts and "1.2 Hz" in texts  # fc_low at the lines' ends
    assert any("COHD: its high-frequency damping" in t for t in texts)
    assert "Pareto front" in texts
    assert any("white velocity road" in t and "180 km/h" in t for t in texts)  # caption names road and car


def test_freqresp_log_axis_kn_and_coinciding_curves(quick_results, tmp_path, figures):
    """Log frequency axis, Fdyn in kN/m without an offset, and a curve that another hides says so."""
    sets = [f"{m}.{k}" for m in ("type1", "type2") for k in ("fc_low=1.0", "Dc_low=0.7", "Dc_high=0.35")]
    res = runner.invoke(app, ["plot", "freqresp", str(CONFIGS / "quick.yaml"), "--out", str(tmp_path / "f.png")]
                        + [a for s in sets for a in ("--set", s)])
    assert res.exit_code == 0, res.output
    fig = figures[0]
    top, bottom = fig.axes[:2]
    assert top.get_xscale() == "log" and "kN/m" in bottom.get_ylabel()
    assert bottom.yaxis.get_major_formatter().get_offset() == ""
    # the Fig. 4 safety setting of Type 1 and Type 2 (fc_low 1.0 Hz, Dc_low 0.7, Dc_high 0.35) nearly coincide
    labels = [line.get_label() for line in top.get_lines()]
    assert any("lies on" in lab for lab in labels), labels


def test_maps_put_hertz_and_ratios_on_separate_axes(tmp_path, figures):
    from suspsweep.adapt import AdaptationMaps, Map1D
    from suspsweep.plots import plot_maps
    import numpy as np

    q = np.array([0.0, 2.0])
    knots = {"fc_low": (q, np.array([0.8, 1.2])), "Dc_low": (q, np.array([0.2, 0.7])), "Dc_high": (q, np.array([0.0, 0.4]))}
    m = AdaptationMaps("type2", Map1D(knots), Map1D(knots), {}, {}, {k: (0, 1) for k in knots}, {})
    plot_maps(m, tmp_path / "m.png")
    fig = figures[0]
    assert fig.axes[0].get_ylabel() == "natural frequency (Hz)" and fig.axes[2].get_ylabel() == "damping ratio (-)"
    assert [line.get_label() for line in fig.axes[0].get_lines()] == ["fc_low (Hz)"]
    assert any("floors: the least value" in t for t in _texts(fig))


def test_post_processors_check_the_schema_of_what_they_read(quick_results, tmp_path):
    df = pd.read_parquet(quick_results)
    no_params = tmp_path / "noparams.parquet"
    df.drop(columns=["fc_low", "fc"]).to_parquet(no_params)
    res = runner.invoke(app, ["plot", "carpet", str(no_params), "--model", "type2", "--out", str(tmp_path / "c.png")])
    assert res.exit_code == 2 and f"{no_params}: no column 'fc_low' (columns: point_id, model," in res.output
    strings = tmp_path / "strings.parquet"
    df.assign(fdyn_rms=df["fdyn_rms"].astype(str)).to_parquet(strings)
    res = runner.invoke(app, ["pareto", str(strings)])
    assert res.exit_code == 2 and f"{strings}: column 'fdyn_rms' must be numeric" in res.output
    res = runner.invoke(app, ["adapt", str(quick_results)])
    assert res.exit_code == 2 and "not a fronts file" in res.output
    res = runner.invoke(app, ["plot", "timeseries", str(quick_results)])
    assert res.exit_code == 2 and "not a suspsweep time series" in res.output
    assert not list(tmp_path.glob("*.png"))


def test_several_runs_overlaid_like_fig_s4(tmp_path, figures):
    """`simulate --set Ba_ratio=0,1,2` writes one time series with a run column; `plot timeseries`
    overlays the runs (body and wheel position and velocity), also from several files."""
    ts = tmp_path / "runs.parquet"
    res = runner.invoke(app, ["simulate", str(CONFIGS / "whitlock_semiactive.yaml"), "--model", "sa_force",
                              "--set", "Ba_ratio=0,1,2", "--set", "simulation.duration=14", "--set", "simulation.t_settle=2",
                              "--out", str(ts)])
    assert res.exit_code == 0, res.output
    assert res.output.count("Ba_ratio=") == 3
    df = pd.read_parquet(ts)
    assert list(dict.fromkeys(df["run"])) == ["Ba_ratio=0", "Ba_ratio=1", "Ba_ratio=2"]
    assert {"zc", "vc", "zw", "vw", "zg"} <= set(df.columns)
    assert [r["params"]["Ba_ratio"] for r in read_metadata(ts)["runs"]] == [0.0, 1.0, 2.0]
    png = tmp_path / "s4.png"
    assert runner.invoke(app, ["plot", "timeseries", str(ts), "--out", str(png)]).exit_code == 0
    fig = figures[-1]
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    # random-slope road: its height high-passed (roads.displayed_height), the positions above it
    assert labels == ["Ba_ratio=0", "Ba_ratio=1", "Ba_ratio=2", "road height"]
    assert "body position (cm)" == fig.axes[0].get_ylabel()
    one = tmp_path / "one.parquet"
    assert runner.invoke(app, ["simulate", str(CONFIGS / "whitlock_semiactive.yaml"), "--model", "sa_force",
                               "--set", "simulation.duration=14", "--set", "simulation.t_settle=2",
                               "--out", str(one)]).exit_code == 0
    res = runner.invoke(app, ["plot", "timeseries", str(one), str(ts), "--out", str(tmp_path / "two.png"),
                              "--window", "5"])
    assert res.exit_code == 0, res.output
    assert len(figures[-1].axes[0].get_lines()) == 5  # four runs and the road
