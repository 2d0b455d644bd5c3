"""The command line: output, files written, exit codes."""
import re
import signal
import subprocess
import time
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from suspsweep.cli import app
from suspsweep.storage import read_metadata

from conftest import interruptible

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


# --- one rule for every writer, errors that name the file, progress, interruption, info ----------

ROOT = Path(__file__).resolve().parents[1]
SUSPSWEEP = str(Path(sys.executable).with_name("suspsweep"))


@pytest.fixture(scope="module")
def small_results(tmp_path_factory):
    """A small sweep, its fronts and a time series, written by the CLI itself."""
    d = tmp_path_factory.mktemp("small")
    cfg = d / "c.yaml"
    cfg.write_text(yaml.safe_dump({
        "name": "small", "road": {"kind": "white_velocity", "iso_class": "B", "speed_kmh": 180, "seed": 1},
        "simulation": {"dt": 0.001, "duration": 4, "t_settle": 1},
        "models": [{"kind": "standard", "grid": {"fc": [0.9, 1.2], "Dc": [0.2, 0.4]}},
                   {"kind": "type2", "grid": {"fc_low": [0.8, 1.0], "Dc_low": [0.2, 0.5], "Dc_high": [0.0, 0.3]}}],
        "execution": {"jobs": 1}}))
    res = d / "r.parquet"
    assert runner.invoke(app, ["run", str(cfg), "--out", str(res), "--quiet"]).exit_code == 0
    fronts = d / "f.parquet"
    assert runner.invoke(app, ["pareto", str(res), "--out", str(fronts)]).exit_code == 0
    ts = d / "ts.parquet"
    assert runner.invoke(app, ["simulate", str(cfg), "--model", "type2", "--out", str(ts)]).exit_code == 0
    scen_cfg = d / "s.yaml"
    raw = yaml.safe_load(cfg.read_text())
    scen_cfg.write_text(yaml.safe_dump({**raw, "simulation": {"method": "exact"}, "scenarios": {"vehicle.mc": [400, 600]}}))
    scen = d / "s.parquet"
    assert runner.invoke(app, ["run", str(scen_cfg), "--out", str(scen), "--quiet"]).exit_code == 0
    return {"cfg": cfg, "results": res, "fronts": fronts, "ts": ts, "scen": scen}


WRITERS = {  # command -> (arguments before the output option, output option)
    "simulate --out": (["simulate", "{cfg}", "--model", "standard"], "--out", ".parquet"),
    "simulate --plot": (["simulate", "{cfg}", "--model", "standard"], "--plot", ".png"),
    "pareto --out": (["pareto", "{results}"], "--out", ".parquet"),
    "pareto --plot": (["pareto", "{results}"], "--plot", ".png"),
    "adapt --out": (["adapt", "{fronts}", "--model", "type2", "--results", "{results}"], "--out", ".json"),
    "adapt --table": (["adapt", "{fronts}", "--model", "type2", "--results", "{results}"], "--table", ".csv"),
    "adapt --plot": (["adapt", "{fronts}", "--model", "type2", "--results", "{results}"], "--plot", ".png"),
    "plot carpet": (["plot", "carpet", "{results}", "--model", "type2"], "--out", ".png"),
    "plot fronts": (["plot", "fronts", "{results}"], "--out", ".png"),
    "plot freqresp": (["plot", "freqresp", "{cfg}", "--results", "{results}"], "--out", ".png"),
    "plot timeseries": (["plot", "timeseries", "{ts}"], "--out", ".png"),
    "run": (["run", "{cfg}", "--quiet"], "--out", ".parquet"),
    "refine": (["refine", "{results}", "--levels", "1", "--quiet"], "--out", ".parquet"),
    "robust --out": (["robust", "{scen}", "--model", "standard"], "--out", ".parquet"),
    "robust --plot": (["robust", "{scen}", "--model", "standard"], "--plot", ".png"),
    "report": (["report", "{cfg}", "--no-sensitivity", "--quiet"], "--out", ".md"),
}


@pytest.mark.parametrize("name", list(WRITERS))
def test_every_writer_refuses_to_overwrite_without_force(small_results, tmp_path, name):
    """An existing output is kept (exit 2, one line naming it) unless --force is given."""
    args, option, suffix = WRITERS[name]
    args = [a.format(**small_results) for a in args]
    target = tmp_path / f"existing{suffix}"
    target.write_text("keep me")
    res = runner.invoke(app, args + [option, str(target)])
    assert res.exit_code == 2, res.output
    assert f"{target}: output exists; use --force to replace it" in res.output
    assert target.read_text() == "keep me"
    res = runner.invoke(app, args + [option, str(target), "--force"])
    assert res.exit_code == 0, res.output
    assert target.read_bytes() != b"keep me"
    assert oct(target.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    import os

    m = os.umask(0)
    os.umask(m)
    return m


@pytest.mark.parametrize("name", ["pareto --out", "plot carpet", "simulate --out", "run"])
def test_a_file_where_the_folder_should_be_is_one_line(small_results, tmp_path, name):
    args, option, suffix = WRITERS[name]
    args = [a.format(**small_results) for a in args]
    (tmp_path / "afile").write_text("x")
    res = runner.invoke(app, args + [option, str(tmp_path / "afile" / f"out{suffix}")])
    assert res.exit_code == 2 and "is a file, not a folder" in res.output, res.output
    res = runner.invoke(app, args + [option, str(tmp_path), "--force"])
    assert res.exit_code == 2 and "output is a directory" in res.output, res.output


def test_version_and_help_name_the_version():
    from suspsweep import __version__

    assert runner.invoke(app, ["--version"]).output.strip() == f"suspsweep {__version__}"
    help_text = runner.invoke(app, ["--help"]).output
    assert f"suspsweep {__version__}" in help_text and "--install-completion" in help_text


def test_help_shows_choices_and_flags():
    out = runner.invoke(app, ["run", "--help"], env={"COLUMNS": "120"}).output
    assert "rk4|exact" in out
    force_line = next(line for line in out.splitlines() if "--force" in line)
    assert "<bool>" not in force_line and "Replace existing output files." in force_line


def test_usage_errors_are_one_line_exit_2():
    res = subprocess.run([SUSPSWEEP, "run", "x.yaml", "--method", "euler"], capture_output=True, text=True)
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "'euler' is not one of 'rk4', 'exact'" in res.stderr


def test_a_parquet_file_given_as_config_names_the_file(small_results):
    res = runner.invoke(app, ["run", str(small_results["results"])])
    assert res.exit_code == 2
    assert f"{small_results['results']}: not a UTF-8 text file" in res.output


def test_unknown_objective_lists_the_columns(small_results):
    res = runner.invoke(app, ["pareto", str(small_results["results"]), "--x", "fdyn"])
    assert res.exit_code == 2
    assert f"{small_results['results']}: no column 'fdyn' (columns: point_id, model," in res.output
    assert "fdyn_rms" in res.output


def test_unreachable_dask_scheduler_names_the_key(tmp_path, base_raw):
    pytest.importorskip("dask.distributed")
    base_raw["execution"] = {"backend": "dask", "scheduler": "tcp://127.0.0.1:9", "jobs": 2, "chunk_size": 1}
    base_raw["simulation"] = {"dt": 0.001, "duration": 2, "t_settle": 1}
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(base_raw))
    out = tmp_path / "r.parquet"
    res = runner.invoke(app, ["run", str(p), "--out", str(out), "--quiet"])
    assert res.exit_code == 2, res.output
    assert "execution.scheduler: cannot reach the dask scheduler 'tcp://127.0.0.1:9'" in res.output
    assert sorted(x.name for x in tmp_path.iterdir()) == ["c.yaml"]  # nothing created


def test_progress_lines_in_a_pipe_and_quiet(small_results, tmp_path):
    """Not a terminal: a start line at once and plain progress lines; --quiet: nothing on stderr."""
    out = tmp_path / "r.parquet"
    res = subprocess.run([SUSPSWEEP, "run", str(small_results["cfg"]), "--out", str(out)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    lines = res.stderr.splitlines()
    assert lines[0].startswith("sweep: 12 points (standard 4, type2 8), rk4, 1 job -> ")
    assert "sweep: 12/12 (100%)" in lines
    res = subprocess.run([SUSPSWEEP, "run", str(small_results["cfg"]), "--out", str(out), "--force", "--quiet"],
                         capture_output=True, text=True)
    assert res.returncode == 0 and res.stderr == ""


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_interrupted_run_says_what_is_kept_and_how_to_resume(tmp_path, base_raw, sig, code, word):
    base_raw["models"] = [{"kind": "sa_force", "grid": {"Ba_ratio": {"start": 0.0, "stop": 4.0, "num": 40}}}]
    base_raw["simulation"] = {"dt": 0.001, "duration": 300, "t_settle": 1}
    base_raw["execution"] = {"jobs": 1, "chunk_size": 2}
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(base_raw))
    out = tmp_path / "r.parquet"
    pdir = out.with_name(out.name + ".parts")
    proc = subprocess.Popen(interruptible([SUSPSWEEP, "run", str(p), "--out", str(out)]), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(pdir.glob("chunk-*.parquet"))) < 2:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.005)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    last = err.strip().splitlines()[-1]
    m = re.match(rf"suspsweep: {word}: (\d+) of 40 points are kept in (.+); continue with: (.+)$", last)
    assert m and m.group(2) == str(pdir), last
    assert m.group(3) == f"suspsweep run {p} --resume --out {out}"
    # the promise: the command it prints reuses exactly the points it says are kept
    res = subprocess.run([SUSPSWEEP] + m.group(3).split()[1:], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert f"reused {m.group(1)};" in res.stdout and int(m.group(1)) >= 2


def test_resume_with_a_changed_config_names_the_keys(tmp_path, base_raw):
    base_raw["simulation"] = {"dt": 0.001, "duration": 3, "t_settle": 1}
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(base_raw))
    out = tmp_path / "r.parquet"
    pdir = out.with_name(out.name + ".parts")
    from suspsweep.sweep import _numeric_config, fingerprint
    from suspsweep import __version__, load_config
    import json

    cfg = load_config(p)
    pdir.mkdir()
    (pdir / "manifest.json").write_text(json.dumps({"fingerprint": fingerprint(cfg), "version": __version__,
                                                    "config": _numeric_config(cfg)}))
    res = runner.invoke(app, ["run", str(p), "--out", str(out), "--resume", "--set", "road.seed=2",
                              "--set", "simulation.duration=4"])
    assert res.exit_code == 2
    assert "parts were computed from a config that differs in road.seed, simulation.duration;" in res.output


def test_info_describes_a_results_file_and_its_config_reproduces_it(small_results, tmp_path):
    res = runner.invoke(app, ["info", str(small_results["results"])])
    assert res.exit_code == 0, res.output
    out = res.output
    assert "sweep results, 12 rows" in out and "standard: ok 4" in out and "type2: ok 8" in out
    assert "fingerprint: " in out and "numba" in out and "speed_m_s 50 m/s" in out
    js = runner.invoke(app, ["info", str(small_results["results"]), "--json"])
    import json

    summary = json.loads(js.output)
    prov = summary["provenance"]
    assert summary["kind"] == "sweep_results" and prov["versions"]["numpy"] and prov["road"]["units"]["q"] == "m^2/s"
    assert not Path(prov["source"]).is_absolute()
    # info --config | validate - | run - gives the same points and numbers
    text = subprocess.run([SUSPSWEEP, "info", str(small_results["results"]), "--config"], capture_output=True,
                          text=True, check=True).stdout
    val = subprocess.run([SUSPSWEEP, "validate", "-"], input=text, capture_output=True, text=True)
    assert val.returncode == 0 and "ok: 12 points" in val.stdout, val.stderr
    again = tmp_path / "again.parquet"
    run = subprocess.run([SUSPSWEEP, "run", "-", "--out", str(again), "--quiet"], input=text, capture_output=True,
                         text=True)
    assert run.returncode == 0, run.stderr
    pd.testing.assert_frame_equal(pd.read_parquet(again), pd.read_parquet(small_results["results"]), check_exact=True)
    assert read_metadata(again)["fingerprint"] == prov["fingerprint"]


def test_info_on_fronts_timeseries_maps_and_tables(small_results, tmp_path):
    for key, kind in (("fronts", "fronts file"), ("ts", "time series")):
        res = runner.invoke(app, ["info", str(small_results[key])])
        assert res.exit_code == 0 and f": {kind}," in res.output, res.output
    js, csv = tmp_path / "m.json", tmp_path / "m.csv"
    assert runner.invoke(app, ["adapt", str(small_results["fronts"]), "--results", str(small_results["results"]),
                               "--out", str(js), "--table", str(csv)]).exit_code == 0
    assert "maps" in runner.invoke(app, ["info", str(js)]).output
    assert "maps table" in runner.invoke(app, ["info", str(csv)]).output
    other = tmp_path / "notes.txt"
    other.write_text("not a table\n")
    res = runner.invoke(app, ["info", str(other)])
    assert res.exit_code == 2 and "not a readable Parquet file" in res.output


def test_info_gives_rows_of_tables_runs_of_time_series_a_configs_plan_and_each_scenario(small_results, tmp_path):
    """`info` on a CSV (rows, columns), a maps JSON (knots), a time series (model, parameters of
    each run), a YAML config (what `run` would compute) and a scenario sweep (each scenario's values)."""
    csv, js = tmp_path / "m.csv", tmp_path / "m.json"
    assert runner.invoke(app, ["adapt", str(small_results["fronts"]), "--results", str(small_results["results"]),
                               "--out", str(js), "--table", str(csv)]).exit_code == 0
    out = runner.invoke(app, ["info", str(csv)]).output
    assert f"{csv}: adaptation maps table, 41 rows" in out and "columns: q, qfdyn_fc_low," in out, out
    out = runner.invoke(app, ["info", str(js)]).output
    assert "model: type2; knots per parameter: fc_low " in out, out
    ts = tmp_path / "runs.parquet"
    assert runner.invoke(app, ["simulate", str(small_results["cfg"]), "--model", "type2", "--set", "fc_low=0.9,1.1",
                               "--out", str(ts)]).exit_code == 0
    out = runner.invoke(app, ["info", str(ts)]).output
    assert "model: type2, 2 runs" in out and "fc_low=0.9: fc_low=0.9, Dc_low=" in out, out
    res = runner.invoke(app, ["info", str(small_results["cfg"])])
    assert res.exit_code == 0, res.output
    assert f"{small_results['cfg']}: sweep config, 12 points" in res.output
    assert "points: standard 4, type2 8" in res.output and "rk4, 4000 steps of 0.001 s per point" in res.output
    scen_cfg = small_results["cfg"].with_name("s.yaml")
    out = runner.invoke(app, ["info", str(scen_cfg)]).output
    assert "sweep config, 24 points" in out and "    0: vehicle.mc=400\n    1: vehicle.mc=600" in out, out
    out = runner.invoke(app, ["info", str(small_results["scen"])]).output
    assert "scenarios: 2 over vehicle.mc" in out and "    1: vehicle.mc=600" in out, out


def test_info_on_a_directory_says_it_is_one(tmp_path):
    res = runner.invoke(app, ["info", str(tmp_path)])
    assert res.exit_code == 2 and f"{tmp_path}: is a directory" in res.output, res.output


def test_info_names_a_file_by_its_provenance_kind(small_results, tmp_path):
    """`info` goes by the provenance's kind, not the columns: refined results and `robust --out`
    tables are named as what they are; a table saved from pandas (no provenance) by its columns."""
    refined, regrets = tmp_path / "refined.parquet", tmp_path / "regrets.parquet"
    assert runner.invoke(app, ["refine", str(small_results["results"]), "--levels", "1", "--out", str(refined),
                               "-q"]).exit_code == 0
    assert runner.invoke(app, ["robust", str(small_results["scen"]), "--model", "standard",
                               "--out", str(regrets)]).exit_code == 0
    for path, name in ((refined, "refined sweep results"), (regrets, "robust-settings table")):
        res = runner.invoke(app, ["info", str(path)])
        assert res.exit_code == 0 and f"{path}: {name}, " in res.output, res.output
    plain = tmp_path / "plain.parquet"
    pd.read_parquet(small_results["results"]).to_parquet(plain)
    res = runner.invoke(app, ["info", str(plain)])
    assert res.exit_code == 0 and f"{plain}: sweep results, 12 rows" in res.output, res.output


def test_results_carry_units_in_the_arrow_schema(small_results):
    from suspsweep.storage import read_units

    units = read_units(small_results["results"])
    assert units["fdyn_rms"] == "N" and units["zc_iso_rms"] == "m/s^2" and units["fc"] == "Hz"
    assert units["zcw_min"] == "m" and units["Dc"] == "-"
    assert read_units(small_results["ts"])["t"] == "s"


HEAVY_MODULES = ("numba", "pandas", "pyarrow", "scipy.signal", "scipy.linalg", "matplotlib", "joblib")


#: what ``--help`` and ``--version`` need no more than the rest: the config models (pydantic, about
#: 0.3 s) and the installed package's metadata (importlib.metadata, about 0.05 s)
CONFIG_MODULES = ("pydantic", "importlib.metadata")


@pytest.mark.parametrize("argv, heavy", [(["--help"], HEAVY_MODULES + CONFIG_MODULES),
                                         (["validate", "configs/paper_fig4.yaml"], HEAVY_MODULES),
                                         (["--version"], HEAVY_MODULES + CONFIG_MODULES)])
def test_cli_start_up_imports_no_heavy_module(argv, heavy):
    """`suspsweep --help` and `validate` start without numba, pandas, scipy.signal or matplotlib
    (their import is most of a second), and `--help` without pydantic; the commands that compute
    load them on first use."""
    code = ("import sys; from suspsweep.cli import main; sys.argv = ['suspsweep'] + sys.argv[1:]\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n"
            f"print('LOADED', [m for m in {heavy!r} if m in sys.modules])")
    res = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=ROOT)
    assert "LOADED []" in res.stdout, res.stdout[-300:] + res.stderr[-300:]


@pytest.mark.parametrize("args", [["run", "configs/quick.yaml", "--set", "simulation.duration=3", "--set",
                                   "simulation.t_settle=1"],
                                  ["run", "configs/quick.yaml", "--quiet", "--set", "simulation.duration=3", "--set",
                                   "simulation.t_settle=1"]])
def test_run_started_without_standard_error_writes_its_results(tmp_path, args):
    """A process started with standard error closed (``2>&-``, some service managers: Python's
    ``sys.stderr`` is then None) runs the RK4 sweep, progress and kernel loading included, and
    writes its results."""
    out = tmp_path / "r.parquet"
    # the shell closes the descriptor before exec (no preexec_fn: it is not safe in a threaded parent)
    res = subprocess.run(["sh", "-c", 'exec "$0" "$@" 2>&-', SUSPSWEEP, *args, "--out", str(out)], cwd=ROOT,
                         stdout=subprocess.PIPE, text=True)
    assert res.returncode == 0, res.stdout
    assert f"results: {out}" in res.stdout
    assert len(pd.read_parquet(out)) == 25


def test_config_from_closed_standard_input_is_a_one_line_error():
    """`validate -` in a process started with standard input closed (``<&-``): exit 2 and one line
    saying there is nothing to read, not an internal error."""
    res = subprocess.run(["sh", "-c", 'exec "$0" "$@" <&-', SUSPSWEEP, "validate", "-"], capture_output=True, text=True)
    assert res.returncode == 2, res.stderr
    assert res.stderr == "suspsweep: error: -: no standard input to read the config from\n"
