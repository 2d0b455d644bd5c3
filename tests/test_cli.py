"""The command line: output, files written, exit codes."""
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from suspsweep.cli import app
from suspsweep.storage import read_metadata

runner = CliRunner()


@pytest.fixture
def cfg_file(tmp_path, base_raw):
    base_raw["simulation"] = {"dt": 0.001, "duration": 6, "t_settle": 1}
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(base_raw))
    return p


def test_simulate_prints_metrics_and_writes_timeseries(cfg_file, tmp_path):
    out, png = tmp_path / "ts.parquet", tmp_path / "ts.png"
    res = runner.invoke(app, ["simulate", str(cfg_file), "--model", "type2", "--set", "fc_low=0.8",
                              "--set", "Dc_high=0.1", "--out", str(out), "--plot", str(png)])
    assert res.exit_code == 0, res.output
    assert "fdyn_rms" in res.output and "fc_low" in res.output and "0.8" in res.output
    ts = pd.read_parquet(out)
    assert list(ts.columns[:5]) == ["t", "zc_acc", "zc_iso", "fdyn", "zcw"]
    assert len(ts) == 6000
    meta = read_metadata(out)
    assert meta["model"] == "type2" and meta["params"]["fc_low"] == 0.8 and meta["seed"] == 1
    assert png.stat().st_size > 10_000


def test_simulate_config_override(cfg_file):
    res = runner.invoke(app, ["simulate", str(cfg_file), "--set", "simulation.duration=3"])
    assert res.exit_code == 0, res.output
    assert "3 s" in res.output


@pytest.mark.parametrize("args, message", [
    (["--model", "type9"], "'type9' is not one of"),
    (["--model", "type2", "--set", "fc=1.0"], "takes no parameter 'fc'"),
    (["--set", "simulation.dt=0.05"], "simulation.dt = 0.05 s is too large"),
    (["--set", "simulation.dt=0.2"], "simulation.dt: must be less than or equal to 0.1"),
    (["--set", "simulation.dtt=0.2"], "simulation.dtt: unknown key; did you mean 'dt'?"),
    (["--set", "fc=abc", "--model", "standard"], "expected a number"),
])
def test_simulate_bad_input_exit_2(cfg_file, args, message):
    res = runner.invoke(app, ["simulate", str(cfg_file)] + args)
    assert res.exit_code == 2, res.output
    assert message in res.output
    assert "Traceback" not in res.output


def test_missing_config_exit_2(tmp_path):
    res = runner.invoke(app, ["simulate", str(tmp_path / "nope.yaml")])
    assert res.exit_code == 2 and "no such config file" in res.output


def test_console_script_runs():
    """The installed entry point works as a process (what `make run` calls)."""
    exe = Path(sys.executable).with_name("suspsweep")
    res = subprocess.run([str(exe), "--help"], capture_output=True, text=True)
    assert res.returncode == 0 and "simulate" in res.stdout


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_simulate_on_a_profile_road_file_relative_to_the_config(tmp_path, base_raw, fmt):
    """road.kind: profile reads x,z from CSV or Parquet next to the config; a too-short file is a
    one-line error naming it."""
    import numpy as np

    x = np.linspace(0, 400, 8001)
    z = 0.005 * np.sin(2 * np.pi * 0.1 * x) + 0.002 * np.sin(2 * np.pi * 0.7 * x)
    df = pd.DataFrame({"x": x, "z": z})
    (tmp_path / "roads").mkdir()
    path = tmp_path / "roads" / f"road.{fmt}"
    df.to_csv(path, index=False) if fmt == "csv" else df.to_parquet(path)
    base_raw["road"] = {"kind": "profile", "file": f"roads/road.{fmt}", "speed_kmh": 72}
    base_raw["simulation"] = {"dt": 0.001, "duration": 15, "t_settle": 2}
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(base_raw))
    res = runner.invoke(app, ["simulate", str(cfg), "--model", "standard"])
    assert res.exit_code == 0, res.output
    assert "profile road" in res.output and "status      ok" in res.output
    res = runner.invoke(app, ["simulate", str(cfg), "--set", "simulation.duration=30"])
    assert res.exit_code == 2 and "covers 400.000 m but the run needs 600.000 m" in res.output
