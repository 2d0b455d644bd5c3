"""The command line: output, files written, exit codes."""
import os
import re
import signal
import subprocess
import time
import sys
from pathlib import Path

import pandas as pd
import pytest
import typer
import yaml
from typer.testing import CliRunner

from suspsweep.cli import app
from suspsweep.errors import StorageError
from suspsweep.files.storage import read_metadata

from conftest import interruptible, wait_for_parts, write_config

runner = CliRunner()


@pytest.fixture
def cfg_file(tmp_path, base_raw):
    base_raw["simulation"] = {"dt": 0.001, "duration": 6, "t_settle": 1}
    p = write_config(tmp_path, base_raw, sort_keys=True)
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
    res = runner.invoke(app, ["simulate", str(cfg_file), "--set", "simulation.duration=3", "--set", "simulation.t_settle=1"])
    assert res.exit_code == 0, res.output
    assert "2 s measured after 1 s settling" in res.output  # duration includes the settling


@pytest.mark.parametrize("args, message", [
    (["--model", "type9"], "'type9' is not one of"),
    (["--model", "type2", "--set", "fc=1.0"], "takes no parameter 'fc'"),
    (["--model", "type2", "--set", "foo=1"], "c.yaml: --set foo=1: model 'type2' takes no parameter 'foo' (it takes: "
                                           "fc_low, Dc_low, Dc_high)"),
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


@pytest.mark.parametrize("outputs", [[], ["--out", "ts.parquet"], ["--out", "ts.parquet", "--plot", "ts.png"]])
def test_simulate_of_an_unstable_setting_exits_2_in_one_line(cfg_file, tmp_path, outputs):
    """Dc = 0 on an undamped tire has no stationary response: one line naming the setting, exit 2,
    no file, with or without --out (it was exit 0 with NaN metrics, and an AttributeError with
    --out)."""
    args = [a if not a.startswith("ts.") else str(tmp_path / a) for a in outputs]
    res = runner.invoke(app, ["simulate", str(cfg_file), "--model", "standard", "--set", "Dc=0"] + args)
    assert res.exit_code == 2, res.output
    assert res.output.count("\n") == 1 and "Traceback" not in res.output
    assert "standard (fc=1.1, Dc=0) is unstable: a mode does not decay" in res.output
    assert not list(tmp_path.glob("ts*"))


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
    cfg = write_config(tmp_path, base_raw, sort_keys=True)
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
    cfg = write_config(d, {
        "name": "small", "road": {"kind": "white_velocity", "iso_class": "B", "speed_kmh": 180, "seed": 1},
        "simulation": {"dt": 0.001, "duration": 4, "t_settle": 1},
        "models": [{"kind": "standard", "grid": {"fc": [0.9, 1.2], "Dc": [0.2, 0.4]}},
                   {"kind": "type2", "grid": {"fc_low": [0.8, 1.0], "Dc_low": [0.2, 0.5], "Dc_high": [0.0, 0.3]}}],
        "execution": {"jobs": 1}}, sort_keys=True)
    res = d / "r.parquet"
    assert runner.invoke(app, ["run", str(cfg), "--out", str(res), "--quiet"]).exit_code == 0
    fronts = d / "f.parquet"
    assert runner.invoke(app, ["pareto", str(res), "--out", str(fronts)]).exit_code == 0
    ts = d / "ts.parquet"
    assert runner.invoke(app, ["simulate", str(cfg), "--model", "type2", "--out", str(ts)]).exit_code == 0
    raw = yaml.safe_load(cfg.read_text())
    scen_cfg = write_config(d, {**raw, "simulation": {"method": "exact"}, "scenarios": {"vehicle.mc": [400, 600]}}, "s.yaml",
                            sort_keys=True)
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
    assert f"{small_results['results']}: no column 'fdyn'; did you mean 'fdyn_rms'? (columns: point_id, model," in res.output
    assert "fdyn_rms" in res.output


def test_pareto_says_how_many_unsettled_points_it_left_out(tmp_path, base_raw):
    """Dc = 1e-3 on a 10 s run has not settled (status `unsettled`, metrics kept); `run` counts
    it, and `pareto` builds its fronts from the settled points and says how many it left out."""
    base_raw["simulation"] = {"dt": 0.001, "duration": 10, "t_settle": 2}
    base_raw["models"] = [{"kind": "standard", "grid": {"fc": [1.0, 1.2], "Dc": [0.001, 0.3, 0.5]}}]
    p = write_config(tmp_path, base_raw, sort_keys=True)
    out = tmp_path / "r.parquet"
    res = runner.invoke(app, ["run", str(p), "--out", str(out)])
    assert res.exit_code == 0, res.output
    df = pd.read_parquet(out)
    assert (df["status"] == "unsettled").tolist() == [d == 0.001 for d in df["Dc"]]
    assert df.loc[df["status"] == "unsettled", "zc_iso_rms"].notna().all()
    res = runner.invoke(app, ["pareto", str(out)])
    assert res.exit_code == 0, res.output
    assert "2 unsettled points left out" in res.output


def test_unreachable_dask_scheduler_names_the_key(tmp_path, base_raw):
    pytest.importorskip("dask.distributed")
    base_raw["execution"] = {"backend": "dask", "scheduler": "tcp://127.0.0.1:9", "jobs": 2, "chunk_size": 1}
    base_raw["simulation"] = {"dt": 0.001, "duration": 2, "t_settle": 1}
    p = write_config(tmp_path, base_raw, sort_keys=True)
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
    p = write_config(tmp_path, base_raw, sort_keys=True)
    out = tmp_path / "r.parquet"
    pdir = out.with_name(out.name + ".parts")
    proc = subprocess.Popen(interruptible([SUSPSWEEP, "run", str(p), "--out", str(out)]), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    wait_for_parts(proc, pdir, "chunk-*.parquet", 2)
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


#: a chunk thread holds descriptor 2 piped (as while the lane kernel first loads), the main thread
#: writes a line through sys.stderr and exits at once (the path of a threads run stopped by a signal)
_EXIT_WHILE_PIPED = """
import sys, threading
from suspsweep.physics import compiler
from suspsweep.cli import _exit_now

piped, never = threading.Event(), threading.Event()
def loading():
    with compiler.lane_vector_width():
        piped.set()
        never.wait()
threading.Thread(target=loading, name="suspsweep-chunk-0", daemon=True).start()
piped.wait()
sys.stderr.write("suspsweep: terminated: the last line\\n" * 50)
_exit_now(143)
"""


def test_a_line_written_just_before_exit_now_reaches_stderr_while_a_chunk_pipes_it():
    """``_exit_now`` leaves a threads run with ``os._exit`` while a chunk may hold fd 2 piped through
    the LLVM-remark filter: the pipe is drained first, so every line written before reaches the
    real stderr (it was lost at random: repeated)."""
    for _ in range(5):
        res = subprocess.run([sys.executable, "-c", _EXIT_WHILE_PIPED], capture_output=True, text=True, timeout=120)
        assert res.returncode == 143, res.stderr
        assert res.stderr == "suspsweep: terminated: the last line\n" * 50


def test_resume_with_a_changed_config_names_the_keys(tmp_path, base_raw):
    base_raw["simulation"] = {"dt": 0.001, "duration": 3, "t_settle": 1}
    p = write_config(tmp_path, base_raw, sort_keys=True)
    out = tmp_path / "r.parquet"
    pdir = out.with_name(out.name + ".parts")
    from suspsweep.engine.provenance import numeric_config, fingerprint
    from suspsweep import __version__, load_config
    import json

    cfg = load_config(p)
    pdir.mkdir()
    (pdir / "manifest.json").write_text(json.dumps({"fingerprint": fingerprint(cfg), "version": __version__,
                                                    "config": numeric_config(cfg)}))
    res = runner.invoke(app, ["run", str(p), "--out", str(out), "--resume", "--set", "road.seed=2",
                              "--set", "simulation.duration=4"])
    assert res.exit_code == 2
    seed = cfg.road.seed
    # the way to resume them is named, not only --force (which throws the finished points away)
    assert ("parts were computed from a config that differs in road.seed, simulation.duration (the parts: "
            f"road.seed={seed}, simulation.duration=3.0); resume them with the same command and --set road.seed={seed} "
            "--set simulation.duration=3.0, or run with --force to start over") in " ".join(res.output.split()), res.output
    res = runner.invoke(app, ["run", str(p), "--out", str(out), "--resume", "--set", f"road.seed={seed}",
                              "--set", "simulation.duration=3"])
    assert res.exit_code == 0, res.output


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
    assert "model: type2, 2 runs" in out and "fc_low=0.9: fc_low=0.9 Hz, Dc_low=" in out, out
    res = runner.invoke(app, ["info", str(small_results["cfg"])])
    assert res.exit_code == 0, res.output
    assert f"{small_results['cfg']}: sweep config, 12 points" in res.output
    assert "points: standard 4, type2 8" in res.output and "rk4, 4000 steps of 0.001 s per point" in res.output
    scen_cfg = small_results["cfg"].with_name("s.yaml")
    out = runner.invoke(app, ["info", str(scen_cfg)]).output
    assert "sweep config, 24 points" in out and "    0: vehicle.mc=400 kg\n    1: vehicle.mc=600 kg" in out, out
    out = runner.invoke(app, ["info", str(small_results["scen"])]).output
    assert "scenarios: 2 over vehicle.mc" in out and "    1: vehicle.mc=600" in out, out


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
    from suspsweep.files.storage import read_units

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


def test_progress_eta_leaves_out_the_time_before_the_first_chunk(monkeypatch, capsys):
    import suspsweep.cli as cli

    clock = iter([0.0, 120.0, 121.0])  # 2 minutes of compiling, then 10 points a second
    monkeypatch.setattr(cli.time, "monotonic", lambda: next(clock))
    progress = cli.Progress("sweep", every=0.0)
    progress(0, 100)
    progress(10, 100)
    progress(20, 100)
    lines = capsys.readouterr().err.splitlines()
    assert lines[-1] == "sweep: 20/100 (20%), ETA 8 s"
    assert "ETA" not in lines[1]  # one chunk gives no rate yet


def test_run_says_it_compiles_the_kernels_with_a_cold_cache(tmp_path):
    """Stopped as soon as it has said so: the compile itself (minutes) is not waited for."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cold-cache")}
    lines = []
    with subprocess.Popen([SUSPSWEEP, "run", "configs/quick.yaml", "--jobs", "1", "--out", str(tmp_path / "q.parquet")],
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
                          cwd=Path(__file__).resolve().parents[1]) as proc:
        try:
            for line in proc.stderr:
                lines.append(line)
                if "compiling" in line:
                    break
        finally:
            proc.kill()
    assert any(line.startswith("suspsweep: compiling kernels (once, about ") for line in lines), lines
    assert str(tmp_path / "cold-cache") in lines[-1]


def test_readme_starts_with_make_run_and_make_test_and_its_examples_write_new_files():
    """The Use lines run in order after `make run`: none names a file that `make run` or an
    earlier line wrote (they would fail with "output exists")."""
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    first = re.search(r"```sh\n(.*?)```", text, re.S).group(1)
    assert [line.split("#")[0].strip() for line in first.splitlines()] == ["make run", "make test"]
    use = text[text.index("## Use"):]
    lines = " ".join(re.findall(r"```sh\n(.*?)```", use, re.S)).replace("\\\n", " ")
    written = re.findall(r"--(?:out|plot|table) (\S+)", lines)
    assert len(written) == len(set(written)), written
    assert not [w for w in written if w.startswith(("results/paper_fig4", "results/table1."))]
    assert "other.parquet" not in text and 'AdaptationMaps.load("results/maps_type2.json")' in text
    assert "--out results/maps_type2.json" in lines


def _command_paths(group, prefix=""):
    for name, cmd in group.commands.items():
        yield from _command_paths(cmd, f"{prefix}{name} ") if hasattr(cmd, "commands") else [prefix + name]


COMMANDS = sorted(_command_paths(typer.main.get_command(app)))


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_help_lists_quiet_and_debug_and_shows_an_example(command):
    out = runner.invoke(app, command.split() + ["--help"], env={"COLUMNS": "200"}).output
    assert "--quiet" in out and "--debug" in out, out
    assert re.search(rf"Example: suspsweep {command} \S", out), out
    assert "<bool>" not in out and "<list[" not in out, out


def test_root_help_shows_no_bool_metavar():
    out = runner.invoke(app, ["--help"], env={"COLUMNS": "200"}).output
    assert "--quiet" in out and "--debug" in out and "<bool>" not in out


def test_quiet_and_debug_are_taken_before_or_after_the_command(cfg_file, tmp_path):
    for args in (["validate", str(cfg_file), "--quiet", "--debug"], ["--quiet", "--debug", "validate", str(cfg_file)],
                 ["plot", "timeseries", "--help", "--quiet"]):
        res = runner.invoke(app, args)
        assert res.exit_code == 0, (args, res.output)
    # --quiet before the command silences the progress of a command that has its own --quiet
    res = subprocess.run([SUSPSWEEP, "--quiet", "run", str(cfg_file), "--method", "exact", "--out", str(tmp_path / "r.parquet")],
                         capture_output=True, text=True)
    assert res.returncode == 0 and res.stderr == "" and "results:" in res.stdout, res.stderr
    res = subprocess.run([SUSPSWEEP, "run", str(cfg_file), "--method", "exact", "--out", str(tmp_path / "s.parquet")],
                         capture_output=True, text=True)
    assert res.returncode == 0 and "sweep: 4 points" in res.stderr, res.stderr


@pytest.mark.parametrize("command", ["simulate", "pareto", "adapt"])
def test_json_prints_the_table_as_one_document_on_stdout_and_the_text_on_stderr(small_results, command, tmp_path):
    import json

    args = {"simulate": ["simulate", str(small_results["cfg"]), "--model", "type2", "--out", str(tmp_path / "t.parquet")],
            "pareto": ["pareto", str(small_results["results"])],
            "adapt": ["adapt", str(small_results["fronts"]), "--model", "type2", "--table", str(tmp_path / "m.csv")]}[command]
    res = subprocess.run([SUSPSWEEP, *args, "--json"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    if command == "simulate":
        assert doc["runs"][0]["metrics"]["status"] == "ok" and doc["runs"][0]["metrics"]["zc_rms"] is None  # NaN: null
        assert "time series:" in res.stderr and "fdyn_rms" in res.stderr
    elif command == "pareto":
        assert {f["group"] for f in doc["fronts"]} == {"standard", "type2"} and "hypervolume" in res.stderr
        assert set(doc["fronts"][0]["comfort_optimal"]) >= {"fc", "Dc", "fdyn_rms", "zc_iso_rms"}
        plain = subprocess.run([SUSPSWEEP, *args], capture_output=True, text=True)
        assert "front points of" in plain.stdout and "{" not in plain.stdout  # no JSON without --json
    else:
        assert doc["model"] == "type2" and len(doc["table"]) == 9 and "table:" in res.stderr


# --- a closed standard output, signals --------------------------------------------------------------

SHORT_COMPARE = ["compare", str(ROOT / "configs/table1_country_road.yaml"), "--set", "simulation.duration=4",
                 "--set", "simulation.t_settle=1", "--set", "hybrid.adaptation.sweep=quick.yaml",
                 "--set", "compare.speeds_kmh=[50]"]


@pytest.mark.parametrize("name", ["pareto", "adapt", "compare"])
def test_a_closed_standard_output_never_costs_a_file(small_results, tmp_path, name):
    """`pareto R --out F | head -1` and the like with the reader gone before the first line: every
    file is still written, exit 0, nothing on standard error."""
    import os

    r, t = str(small_results["results"]), tmp_path
    args, files = {
        "pareto": (["pareto", r, "--out", t / "f.parquet", "--plot", t / "f.png"], ["f.parquet", "f.png"]),
        "adapt": (["adapt", str(small_results["fronts"]), "--model", "type2", "--results", r, "--out", t / "m.json",
                   "--plot", t / "m.png"], ["m.json", "m.png"]),
        "compare": (SHORT_COMPARE + ["--out", t / "p", "-q"], ["p.md", "p.csv", "p_fig6.png"]),
    }[name]
    read_end, write_end = os.pipe()
    os.close(read_end)  # a real pipe whose reader has already gone
    try:
        res = subprocess.run([SUSPSWEEP, *map(str, args)], stdout=write_end, stderr=subprocess.PIPE, text=True,
                             timeout=600)
    finally:
        os.close(write_end)
    assert (res.returncode, res.stderr) == (0, "")
    assert all((t / f).stat().st_size > 0 for f in files)


def _wait_for_handlers(proc, timeout: float = 60) -> None:
    """Until ``proc`` has its SIGTERM handler (caught signals in /proc), i.e. suspsweep's code runs."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        assert proc.poll() is None, proc.communicate()
        try:
            status = Path(f"/proc/{proc.pid}/status").read_text()
        except FileNotFoundError:
            continue
        caught = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:")), 16)
        if caught & (1 << (signal.SIGTERM - 1)):
            return
        time.sleep(0.002)
    raise AssertionError("no SIGTERM handler after 60 s")


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads caught signals from /proc")
@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
@pytest.mark.parametrize("command", ["pareto", "simulate"])
def test_a_stopped_short_command_exits_130_or_143_with_one_line(small_results, command, sig, code, word):
    """Ctrl-C / SIGTERM as soon as suspsweep's code runs (the CLI still loading, about a second):
    one line and 130 / 143, never a traceback or death by the raw signal (-2 / -15)."""
    args = {"pareto": ["pareto", str(small_results["results"])],
            "simulate": ["simulate", str(small_results["cfg"]), "--set", "simulation.duration=300"]}[command]
    proc = subprocess.Popen(interruptible([sys.executable, "-m", "suspsweep", *args]), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    _wait_for_handlers(proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert (proc.returncode, err) == (code, f"suspsweep: {word}\n")


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_a_stopped_refine_says_what_is_kept_and_how_to_continue(small_results, tmp_path, sig, code, word):
    out = tmp_path / "ref.parquet"
    pdir = out.with_name(out.name + ".parts")
    proc = subprocess.Popen(interruptible([SUSPSWEEP, "refine", str(small_results["results"]), "--out", str(out),
                                           "--levels", "6", "--tol", "0", "--jobs", "1"]),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_parts(proc, pdir, "batch-*.parquet", 1, timeout=300, poll=0.01)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    last = err.strip().splitlines()[-1]
    m = re.match(rf"suspsweep: {word}: (\d+) new points in (\d+) finished batch(es)? are kept in (.+); "
                 r"continue with: (.+)$", last)
    assert m and m.group(4) == str(pdir), last
    assert m.group(5) == (f"suspsweep refine {small_results['results']} --out {out} --resume --levels 6 --tol 0.0 "
                          "--jobs 1")
    res = subprocess.run([SUSPSWEEP] + m.group(5).split()[1:], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert out.exists() and not pdir.exists()


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_a_stopped_compare_says_nothing_is_kept_and_how_to_start_again(tmp_path, sig, code, word):
    prefix = tmp_path / "p"
    proc = subprocess.Popen(interruptible([SUSPSWEEP, *SHORT_COMPARE, "--out", str(prefix)]), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    for line in proc.stderr:  # the first progress line: the closed-loop runs have started
        if line.startswith("closed loop: 0/"):
            break
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    last = err.strip().splitlines()[-1]
    m = re.match(rf"suspsweep: {word}: (\d) of 5 closed-loop runs were done; nothing is kept \(.+\); "
                 r"start again with: (.+)$", last)
    assert m, last
    import shlex

    assert m.group(2) == shlex.join(["suspsweep", *SHORT_COMPARE[:2], "--out", str(prefix), *SHORT_COMPARE[2:]])
    assert list(tmp_path.iterdir()) == []


def test_compare_stopped_while_writing_its_files_keeps_none_and_says_how_to_start_again(tmp_path, monkeypatch):
    """SIGTERM after the tables are printed, while the figure is drawn (the Markdown and CSV files
    already written): those are removed again, never half a set, and the line says so and gives
    the command; that command then writes all three."""
    import shlex

    import suspsweep.plots as plots
    from suspsweep.errors import Terminated

    def stopped(*args, **kwargs):
        assert (tmp_path / "p.md").is_file() and (tmp_path / "p.csv").is_file()
        raise Terminated()

    monkeypatch.setattr(plots, "plot_damper_forces", stopped)
    prefix = tmp_path / "p"
    res = runner.invoke(app, [*SHORT_COMPARE, "--out", str(prefix)])
    assert res.exit_code == 143, res.output
    assert "| passive |" in res.output or "passive" in res.output  # the tables were printed first
    last = res.output.strip().splitlines()[-1]
    m = re.match(r"suspsweep: terminated: stopped while writing its files, all 5 closed-loop runs done; none of "
                 rf"{re.escape(str(prefix))}\.md, \.csv, _fig6\.png is kept \(they are written all or none\); "
                 r"start again with: (.+)$", last)
    assert m, last
    assert m.group(1) == shlex.join(["suspsweep", *SHORT_COMPARE[:2], "--out", str(prefix), *SHORT_COMPARE[2:]])
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    res = runner.invoke(app, shlex.split(m.group(1))[1:])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.csv", "p.csv.json", "p.md", "p_fig6.png"]


@pytest.mark.parametrize("how", ["swallowed", "rewrapped"])
def test_a_ctrl_c_that_compares_figure_code_swallows_or_rewraps_still_stops_it_keeping_none(tmp_path, monkeypatch, how):
    """A Ctrl-C can land inside matplotlib where Python only reports it and goes on ("swallowed"),
    or inside an import that re-raises it as a RuntimeError ("rewrapped"; seen in a tour: an
    internal error, exit 1). The recorded signal still stops compare: exit 130, none of its files."""
    import signal

    import suspsweep.interrupt as interrupt
    import suspsweep.plots as plots

    def drawn(panels, band, path):
        interrupt._received.append(signal.SIGINT)  # the handler ran; its KeyboardInterrupt went nowhere
        if how == "rewrapped":
            raise RuntimeError("Error calling __set_name__ on 'deprecate_privatize_attribute' instance")
        Path(path).write_bytes(b"png")

    monkeypatch.setattr(plots, "plot_damper_forces", drawn)
    monkeypatch.setattr(interrupt, "_received", [])
    prefix = tmp_path / "p"
    res = runner.invoke(app, [*SHORT_COMPARE, "--out", str(prefix)])
    assert res.exit_code == 130, res.output
    assert res.output.strip().splitlines()[-1].startswith("suspsweep: interrupted: stopped while writing its files")
    assert list(tmp_path.iterdir()) == []

# --- every writer locks its outputs; formats and clashes checked before any work ----------------------

HOLD_LOCK = ("import sys, time\nfrom suspsweep.files.storage import OutputLock\nlock = OutputLock(sys.argv[1])\n"
             "lock.__enter__()\nprint('held', flush=True)\ntime.sleep(600)")


@pytest.fixture
def held(tmp_path):
    """``held(path)``: a separate process holds ``path``'s output lock, as a running `run` does."""
    procs = []

    def hold(path: Path) -> int:
        proc = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(path)], stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline() == "held\n"
        procs.append(proc)
        return proc.pid
    yield hold
    for proc in procs:
        proc.kill()
        proc.wait()
        proc.stdout.close()


@pytest.mark.parametrize("name", list(WRITERS) + ["compare"])
def test_every_writer_is_refused_an_output_another_process_is_writing(small_results, tmp_path, held, name):
    """`pareto --out X` (and every other writer) while `run --out X` holds X: exit 2, one line naming
    the holder's PID, nothing written."""
    if name == "compare":
        args, option, suffix = SHORT_COMPARE, "--out", ""
    else:
        args, option, suffix = WRITERS[name]
        args = [a.format(**small_results) for a in args]
    target = tmp_path / f"busy{suffix}"
    pid = held(target.with_name("busy.md") if name == "compare" else target)
    res = runner.invoke(app, args + [option, str(target), "--force"])
    assert res.exit_code == 2, res.output
    shown = target.with_name("busy.md") if name == "compare" else target
    assert res.output.endswith(f"suspsweep: error: {shown}: another suspsweep run (pid {pid}) is writing this output; "
                               "wait for it to finish or stop it\n"), res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["busy.md.lock" if name == "compare" else f"busy{suffix}.lock"]


def test_two_pareto_writers_of_one_file_at_once_one_wins(small_results, tmp_path):
    """Two `pareto --out f.parquet` started together: one writes it, the other exits 2 with one line."""
    out = tmp_path / "f.parquet"
    procs = [subprocess.Popen([SUSPSWEEP, "pareto", str(small_results["results"]), "--out", str(out)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    done = sorted(((p.wait(timeout=300), p.communicate()[1], p.pid) for p in procs), key=lambda r: r[0])
    assert [d[0] for d in done] == [0, 2], done
    err = done[1][1]
    assert err.count("\n") == 1 and (f"{out}: another suspsweep pareto (pid {done[0][2]}) is writing" in err
                                     or f"{out}: output exists" in err), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.parquet"]


@pytest.mark.parametrize("args, message", [
    (["pareto", "{missing}", "--plot", "{t}/f.html"], "{t}/f.html: --plot writes an image (PNG, SVG or PDF); give a "
                                                     "name ending in .png or .svg or .pdf"),
    (["pareto", "{missing}", "--plot", "{t}/p.xyz"], "{t}/p.xyz: --plot writes an image"),
    (["pareto", "{missing}", "--out", "{t}/x.parquet", "--plot", "{t}/x.parquet"], "{t}/x.parquet: --plot writes an image"),
    (["pareto", "{missing}", "--out", "{t}/f.csv"], "{t}/f.csv: --out writes Parquet; give a name ending in .parquet or .pq"),
    (["run", "configs/quick.yaml", "--out", "{t}/q.csv"], "{t}/q.csv: --out writes Parquet"),
    (["refine", "{missing}", "--out", "{t}/q.csv"], "{t}/q.csv: --out writes Parquet"),
    (["simulate", "configs/quick.yaml", "--out", "{t}/ts.csv"], "{t}/ts.csv: --out writes Parquet"),
    (["simulate", "configs/quick.yaml", "--out", "{t}/a.parquet", "--plot", "{t}/a.png", "--plot", "{t}/a.parquet"],
     "{t}/a.parquet: --plot writes an image"),
    (["adapt", "{missing}", "--out", "{t}/m.json", "--table", "{t}/m.json"], "{t}/m.json: --table writes CSV"),
    (["adapt", "{missing}", "--out", "{t}/m.png", "--plot", "{t}/m.png"], "{t}/m.png: --out writes JSON"),
    (["adapt", "{missing}", "--plot", "{t}/m.png", "--out", "{t}/m.json", "--table", "{t}/./m.csv", "--force"], None),
    (["robust", "{missing}", "--out", "{t}/r.png"], "{t}/r.png: --out writes Parquet or CSV"),
    (["plot", "carpet", "{missing}", "--out", "{t}/c.html"], "{t}/c.html: --out writes an image"),
    (["report", "configs/quick.yaml", "--out", "{t}/r.html"], "{t}/r.html: --out writes Markdown"),
    (["pareto", "{missing}", "--out", "{t}/same.parquet", "--plot", "{t}/same.png", "--force"], None),
])
def test_output_formats_and_clashes_are_refused_before_any_work(tmp_path, args, message):
    """A suffix the command does not write, or one file for two options: exit 2, one line, before
    the input is even read (here it does not exist), nothing written."""
    fill = {"t": str(tmp_path), "missing": str(tmp_path / "missing.parquet")}
    res = subprocess.run([SUSPSWEEP, *(a.format(**fill) for a in args)], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "Traceback" not in res.stderr, res.stderr
    if message is None:  # the outputs are fine: the missing input is what is refused
        assert "missing.parquet" in res.stderr
    else:
        assert res.stderr.startswith(f"suspsweep: error: {message.format(**fill)}"), res.stderr
    assert list(tmp_path.iterdir()) == []


def test_one_file_for_two_outputs_is_refused(tmp_path):
    """Two options naming one file (however spelt) are refused before any work."""
    from suspsweep.cli import outputs

    with pytest.raises(StorageError, match=r"m.json: given to both --out and --table; give each its own file"):
        outputs(False, ("--out", tmp_path / "m.json", None), ("--table", tmp_path / "d" / ".." / "m.json", None))
    assert list(tmp_path.iterdir()) == []


def test_simulate_refuses_a_parameter_outside_the_bounds_a_grid_axis_has(tmp_path):
    """`simulate --set fc_low=-1` ran as fc_low = 1 and exited 0; `run` refuses the same value."""
    res = runner.invoke(app, ["simulate", QUICK, "--model", "type2", "--set", "fc_low=-1", *SHORT])
    assert res.exit_code == 2 and res.output.count("\n") == 1, res.output
    assert f"{QUICK}: --set fc_low=-1: must be > 0 and <= " in res.output and "got -1" in res.output


def test_compare_refuses_an_output_prefix_with_a_file_suffix(tmp_path):
    """`compare --out t.csv` wrote t.csv.csv, t.csv.md and t.csv_fig6.png; a prefix has no suffix."""
    res = runner.invoke(app, ["compare", str(ROOT / "configs/table1_country_road.yaml"), "--out", str(tmp_path / "t.csv")])
    assert res.exit_code == 2 and res.output.count("\n") == 1, res.output
    assert "compare writes PREFIX.md, PREFIX.csv and PREFIX_fig6.png" in res.output
    assert list(tmp_path.iterdir()) == []


def test_the_plot_group_takes_quiet_and_debug_and_shows_an_example():
    res = runner.invoke(app, ["plot", "--help"])
    assert res.exit_code == 0 and "--quiet" in res.output and "Example: suspsweep plot carpet" in res.output
    res = runner.invoke(app, ["plot", "--quiet", "carpet", "missing.parquet", "--model", "type1"])
    assert res.exit_code == 2 and "No such option" not in res.output, res.output


def test_info_on_a_directory_says_it_is_one(tmp_path):
    res = runner.invoke(app, ["info", str(tmp_path)])
    assert res.exit_code == 2
    assert res.output == f"suspsweep: error: {tmp_path}: is a directory, not a file suspsweep wrote\n"


@pytest.fixture
def all_unstable(small_results, tmp_path_factory):
    """The small sweep's results with every point marked unstable (as a sweep of unstable settings)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pq.read_table(small_results["results"])
    df = table.to_pandas().assign(status="unstable")
    path = tmp_path_factory.mktemp("unstable") / "u.parquet"
    pq.write_table(pa.Table.from_pandas(df, preserve_index=False).replace_schema_metadata(table.schema.metadata), path)
    empty = path.with_name("empty.parquet")
    pq.write_table(table.slice(0, 0), empty)
    return {"unstable": path, "empty": empty}


QUICK = str(ROOT / "configs/quick.yaml")
SHORT = ["--set", "simulation.duration=3", "--set", "simulation.t_settle=1"]


@pytest.mark.parametrize("args, message", [
    (["validate", QUICK, "--set", "road.seed=-5"], "road.seed: must be greater than or equal to 0, got -5"),
    (["refine", "{results}", "--out", "x.parquet", "--objective", "status"], "column 'status' is not numeric"),
    (["refine", "{results}", "--out", "x.parquet", "--x", "model"], "column 'model' is not numeric"),
    (["pareto", "{results}", "--by", ""], "--by '': give one or more column names"),
    (["pareto", "{results}", "--plot", "p.xyz"], "p.xyz: --plot writes an image"),
    (["plot", "freqresp", QUICK, "--set", "type2.fc_low=abc", "--out", "f.png"],
     "--set type2.fc_low: expected a number or numbers (0.8, 0.8,1.2 or [0.8, 1.2]), got 'abc'"),
    (["simulate", QUICK, "--model", "type2", "--set", "fc_low=inf", *SHORT], "--set fc_low=inf: must be a finite number, got inf"),
    (["simulate", QUICK, "--model", "standard", "--set", "Dc=-0.5", "--out", "u.parquet", *SHORT],
     "--set Dc=-0.5: must be >= 0 and <= "),
    (["report", QUICK, "--results", "{empty}", "--out", "rep/r.md", "--no-sensitivity"],
     "empty.parquet: no ok points to work on (0 rows)"),
    (["report", QUICK, "--results", "{unstable}", "--out", "rep/r.md", "--no-sensitivity"],
     "u.parquet: no ok points to work on (12 rows: unstable 12)"),
])
def test_bad_arguments_are_one_line_exit_2_and_write_nothing(small_results, all_unstable, tmp_path, args, message):
    """Each of these was an internal error (exit 1); now exit 2, one line naming the value, no
    traceback, no file or folder left (report's figures/ included)."""
    fill = {"results": small_results["results"], **all_unstable}
    res = subprocess.run([SUSPSWEEP, *(a.format(**fill) for a in args)], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr and message in res.stderr, res.stderr
    assert list(tmp_path.iterdir()) == []


def test_pareto_shows_and_keeps_the_standard_errors_of_a_replicated_run(tmp_path):
    """A `simulation.replicates: 3` run: `pareto` prints each front end's objectives as
    `value ± se unit`, its JSON and its fronts file carry the `_se` columns; a one-replicate run's
    lines have no `±`."""
    import json as _json

    raw = {"name": "rep", "road": {"kind": "white_velocity", "iso_class": "B", "speed_kmh": 180, "seed": 1},
           "simulation": {"dt": 0.001, "duration": 4, "t_settle": 1, "replicates": 3},
           "models": [{"kind": "standard", "grid": {"fc": [0.9, 1.2], "Dc": [0.2, 0.4]}}], "execution": {"jobs": 1}}
    cfg = write_config(tmp_path, raw, sort_keys=True)
    res, fronts = tmp_path / "r.parquet", tmp_path / "f.parquet"
    assert runner.invoke(app, ["run", str(cfg), "--out", str(res), "--quiet"]).exit_code == 0
    out = runner.invoke(app, ["pareto", str(res), "--out", str(fronts)])
    assert out.exit_code == 0, out.output
    assert re.search(r"comfort-optimal  zc_iso_rms=[\d.]+ ± [\d.e-]+ m/s\^2  fdyn_rms=[\d.]+ ± [\d.e-]+ N", out.output)
    f = pd.read_parquet(fronts)
    assert {"zc_iso_rms_se", "fdyn_rms_se"} <= set(f.columns) and (f["zc_iso_rms_se"] > 0).all()
    js = runner.invoke(app, ["pareto", str(res), "--json"])
    assert js.exit_code == 0, js.output
    assert _json.loads(js.stdout)["fronts"][0]["comfort_optimal"]["zc_iso_rms_se"] > 0
    raw["simulation"]["replicates"] = 1
    write_config(tmp_path, raw, sort_keys=True)
    assert runner.invoke(app, ["run", str(cfg), "--out", str(res), "--quiet", "--force"]).exit_code == 0
    assert "±" not in runner.invoke(app, ["pareto", str(res)]).output


def test_scenario_keys_print_as_names_values_and_units_not_tuples(small_results):
    """pareto and robust name a scenario `scenario 1 (vehicle.mc=600 kg)`, never a Python tuple
    (`('standard', 1)`) or a float repr (`400.0`)."""
    for args in (["pareto", str(small_results["scen"])], ["robust", str(small_results["scen"]), "--model", "standard"]):
        res = runner.invoke(app, args)
        assert res.exit_code == 0, res.output
        assert "vehicle.mc=600 kg" in res.stdout, res.stdout
        assert "('" not in res.output and "400.0" not in res.output and "scenario_id=" not in res.output, res.output
    res = runner.invoke(app, ["pareto", str(small_results["scen"])])
    assert "standard, scenario 1 (vehicle.mc=600 kg): " in res.stdout, res.stdout


def test_every_printed_metric_value_carries_its_unit(small_results, tmp_path):
    """simulate, pareto, robust, adapt and refine print each metric with its unit from
    suspsweep.files.nomenclature (in the value or the table's header), never a bare number."""
    from suspsweep.files.nomenclature import COLUMNS

    sim = runner.invoke(app, ["simulate", str(small_results["cfg"]), "--model", "type2"])
    for metric in ("zc_iso_rms", "fdyn_rms", "zcw_rms", "p_plus"):
        assert re.search(rf"^  {metric} +\S+ {re.escape(COLUMNS[metric][0])}$", sim.stdout, re.M), sim.stdout
    assert re.search(r"^  fc_low +\S+ Hz$", sim.stdout, re.M), sim.stdout
    par = runner.invoke(app, ["pareto", str(small_results["results"])]).stdout
    assert re.search(r"comfort-optimal +zc_iso_rms=[\d.]+ m/s\^2 +fdyn_rms=[\d.]+ N +\(fc=[\d.]+ Hz, Dc=[\d.]+\)", par), par
    assert "hypervolume [N*m/s^2]: standard " in par, par
    rob = runner.invoke(app, ["robust", str(small_results["scen"]), "--model", "standard"]).stdout
    assert re.search(r"Hz, Dc=[\d.]+: worst regret [\d.]+ \[-\]", rob), rob
    ada = runner.invoke(app, ["adapt", str(small_results["fronts"]), "--model", "type2",
                              "--results", str(small_results["results"])]).stdout
    assert "q [-]" in ada and "qfdyn_fc_low [Hz]" in ada and "fc_low=0.8 Hz" in ada and "{" not in ada, ada
    ref = runner.invoke(app, ["refine", str(small_results["results"]), "--out", str(tmp_path / "r.parquet"),
                              "--levels", "1", "-q"]).stdout
    assert "hypervolume [N*m/s^2]" in ref and re.search(r"fdyn_rms=\S+ N, zc_iso_rms=\S+ m/s\^2", ref), ref


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc (a folder that takes no new file)")
@pytest.mark.parametrize("name", ["pareto --out", "pareto --plot", "simulate --out", "run", "refine", "robust --out"])
def test_an_unwritable_output_folder_names_the_output_given(small_results, name):
    """`--out /proc/x.parquet` named the lock's temporary file; now the output, exit 1 (the machine
    refuses the file: an environment failure, the command itself is well-formed), one line."""
    args, option, suffix = WRITERS[name]
    args = [a.format(**small_results) for a in args]
    res = subprocess.run([SUSPSWEEP, *args, option, f"/proc/x{suffix}"], capture_output=True, text=True)
    assert res.returncode == 1, res.stderr
    assert res.stderr.startswith(f"suspsweep: error: cannot write /proc/x{suffix}: "), res.stderr
    assert res.stderr.count("\n") == 1 and ".suspsweep-lock" not in res.stderr, res.stderr
    assert not Path(f"/proc/x{suffix}").exists()


def test_info_on_a_closed_loop_config_says_it_is_one_with_its_controllers_plant_and_road():
    """configs/table1_country_road.yaml is what `compare` runs, not a sweep: info names its
    controllers, plant, road and speeds, the maps' sweep and the output prefix."""
    res = runner.invoke(app, ["info", str(ROOT / "configs/table1_country_road.yaml")])
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert lines[0].endswith("closed-loop comparison config (suspsweep compare), 10 closed-loop runs"), lines[0]
    assert "sweep config" not in res.stdout and "points" not in res.stdout
    assert "  controllers: passive, standard, type1, type2, sa_force (Ba_ratio=1)" in lines
    assert any(ln.startswith("  plant: quarter car vehicle.mc=500 kg") and "actuator 5 Hz" in ln for ln in lines)
    assert any(ln.startswith("  road: profile roads/country_road_iso_c.csv at 50, 75 km/h") for ln in lines)
    assert "  adaptation maps: from the fronts of the sweep paper_fig4.yaml (exact)" in lines
    assert any(ln.startswith("  output: ") and ln.endswith("results/table1 (.md, .csv, _fig6.png)") for ln in lines)
    sweep = runner.invoke(app, ["info", str(ROOT / "configs/quick.yaml")]).stdout
    assert "sweep config, 25 points" in sweep and "controllers" not in sweep


@pytest.mark.parametrize("group", [[], ["plot"]])
def test_every_command_short_help_in_the_listing_is_one_whole_sentence(group):
    """The listing of `suspsweep --help` and `suspsweep plot --help` shows each command's first
    docstring paragraph: it must be one sentence ending in a full stop, on one line when the terminal
    is wide enough (a line break in it was printed mid-sentence), and never truncated ("...")."""
    root = typer.main.get_command(app)
    cmd = root.commands["plot"] if group else root
    out = runner.invoke(app, group + ["--help"], env={"COLUMNS": "400"}).stdout
    box = out[out.index("Commands"):]
    rows = [ln.strip("│ ").rstrip() for ln in box.splitlines()[1:] if ln.startswith("│")]
    shown = {}
    for row in rows:
        name, _, text = row.partition(" ")
        assert name, f"a continuation line: a short help broke mid-sentence: {row!r}"
        shown[name] = text.strip()
    assert set(shown) == set(cmd.commands), shown
    for name, sub in cmd.commands.items():
        first = (sub.help or "").strip().split("\n\n")[0]
        assert "\n" not in first, f"{name}: the first paragraph spans lines: {first!r}"
        assert shown[name] == first and first.endswith(".") and not first.endswith("..."), (name, shown[name])
        assert first[0].isupper() or first[0] == "|", (name, first)
        # without rich, click would cut the short help at its limit: the whole sentence fits it
        assert sub.get_short_help_str(limit=len(first)) == first


def test_the_plot_group_takes_the_common_options_from_the_one_wrapper():
    """`suspsweep plot --quiet/--debug` come from `_with_common_options`, the wrapper of every
    command (one definition): the group's callback takes no options of its own, and its options are
    exactly the wrapper's, with the same help."""
    import inspect

    from suspsweep import cli

    assert inspect.signature(cli._plot_group).parameters == {}
    callback = cli.plot_app.registered_callback.callback
    assert callback.__wrapped__ is cli._plot_group
    group = typer.main.get_command(app).commands["plot"]
    reference = typer.main.get_command(typer.Typer(callback=cli._with_common_options(lambda: None, False),
                                                   add_completion=False))
    opts = lambda cmd: sorted((tuple(p.opts), p.help) for p in cmd.params if p.name != "help")  # noqa: E731
    assert opts(group) == opts(reference) and len(opts(group)) == 2, opts(group)
    res = runner.invoke(app, ["plot", "--quiet", "--debug", "carpet", "missing.parquet"])
    assert res.exit_code == 2 and cli.COMMON["quiet"] and cli.COMMON["debug"], (res.output, cli.COMMON)


def _entry_point_stopped(setup: str) -> None:
    """Run the entry point after ``setup`` (code that makes a SIGTERM land at one moment): one
    line and 143, not a traceback."""
    code = setup + "sys.argv = ['suspsweep', 'info', 'x.parquet']\nentry.main()\n"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert (res.returncode, res.stderr) == (143, "suspsweep: terminated\n"), res.stderr


def test_a_stop_while_the_cli_builds_its_command_is_one_line_not_a_traceback():
    """SIGTERM landing after the CLI module loaded but before its own handler's try (typer building
    the command tree, about a second on a busy machine): one line and 143, not a traceback and 1
    (seen once under two test workers). The stop is raised there deterministically."""
    _entry_point_stopped("import sys, typer.main, suspsweep.__main__ as entry\n"
                         "from suspsweep.errors import Terminated\n"
                         "def stop(app): raise Terminated()\n"
                         "typer.main.get_command = stop\n")


def test_a_stop_the_moment_its_handler_is_installed_is_one_line_not_a_traceback():
    """SIGTERM delivered as soon as the handler is in place, before ``install`` returns (the test
    that waits for the handlers caught it so once in CI): one line and 143, not a traceback."""
    _entry_point_stopped("import signal, sys, suspsweep.__main__ as entry\n"
                         "plain = signal.signal\n"
                         "def install_then_signal(num, handler):\n"
                         "    old = plain(num, handler)\n"
                         "    if num == signal.SIGTERM: signal.raise_signal(signal.SIGTERM)\n"
                         "    return old\n"
                         "signal.signal = install_then_signal\n")
