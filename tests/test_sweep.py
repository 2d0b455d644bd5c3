"""Sweep engine: grid expansion, determinism across jobs and chunking, exact vs RK4, parts,
kill-and-resume of a real process, overwrite protection, the dask backend (the executor's own tests:
test_executor.py)."""
import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from suspsweep.physics import linear
from suspsweep.cli import app
from suspsweep.errors import SweepError
from suspsweep.engine.points import expand_points, sweep_size
from suspsweep.engine.parts import parts_dir
from suspsweep.engine.sweep import run_sweep

from conftest import SMALL_MODELS, write_config

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


runner = CliRunner()
SUSPSWEEP = str(Path(sys.executable).with_name("suspsweep"))

pytestmark = pytest.mark.usefixtures("no_workers_left_behind")


def test_grid_expansion_is_a_cartesian_product_per_model(small_cfg):
    cfg = small_cfg()
    pts = expand_points(cfg)
    assert sweep_size(cfg) == {"standard": 6, "type2": 6, "sa_force": 3, "total": 15}
    assert list(pts["point_id"]) == list(range(15))
    assert list(pts.columns) == ["point_id", "model", "fc", "Dc", "fc_low", "Dc_low", "Dc_high",
                                 "Ba", "Ba_ratio", "Bp", "F_max"]
    std = pts[pts.model == "standard"]
    assert sorted(set(zip(std.fc, std.Dc))) == sorted((f, d) for f in (0.9, 1.3) for d in (0.2, 0.4, 0.6))
    assert std["fc_low"].isna().all() and std["Ba"].isna().all()
    t2 = pts[pts.model == "type2"]
    assert sorted(t2["Dc_high"].unique()) == [0.0, 0.2, 0.4] and t2["fc"].isna().all()
    sa = pts[pts.model == "sa_force"]
    np.testing.assert_allclose(sa["Ba"], sa["Ba_ratio"] * sa["Bp"])


def test_left_out_parameters_take_the_passive_values(small_cfg):
    cfg = small_cfg(models=[{"kind": "type1", "grid": {"fc_low": [0.9]}}])
    pts = expand_points(cfg)
    assert pts.loc[0, "Dc_low"] == pytest.approx(0.21) and pts.loc[0, "Dc_high"] == pytest.approx(0.21)


def test_results_do_not_depend_on_jobs_or_chunking(small_cfg):
    base = run_sweep(small_cfg())
    for jobs, chunk in ((2, 1), (2, 5), (1, 64)):
        other = run_sweep(small_cfg(execution={"jobs": jobs, "chunk_size": chunk}))
        pd.testing.assert_frame_equal(base, other, check_exact=True)
    assert (base["status"] == "ok").all()


def test_results_columns_and_provenance(tmp_path, small_cfg):
    out = tmp_path / "r.parquet"
    df = run_sweep(small_cfg(), out=out)
    table = pq.read_table(out)  # plain pyarrow, no suspsweep involved
    meta = json.loads(table.schema.metadata[b"suspsweep"])
    assert meta["config"]["simulation"]["duration"] == 6 and meta["seed"] == 1 and meta["version"]
    assert meta["road"]["kind"] == "white_velocity" and meta["road"]["q"] > 0
    cols = table.column_names
    for c in ("point_id", "model", "fc", "Dc_high", "Ba", "zc_acc_rms", "zc_iso_rms", "zc_acc_max",
              "fdyn_rms", "fdyn_min", "zcw_rms", "zcw_min", "zcw_max", "p_plus", "fa_rms", "fa_max",
              "safety_ok", "travel_ok", "status"):
        assert c in cols, c
    pd.testing.assert_frame_equal(pd.read_parquet(out), df)
    assert not parts_dir(out).exists()


def test_exact_agrees_with_rk4_on_a_linear_sweep(small_cfg):
    """Same small linear sweep, 1500 s of road: RK4 within 4 standard errors (+0.2 %) of Lyapunov."""
    models = [{"kind": "standard", "grid": {"fc": [0.9, 1.4], "Dc": [0.25, 0.6]}},
              {"kind": "type1", "grid": {"fc_low": [1.0], "Dc_low": [0.5], "Dc_high": [0.1]}},
              {"kind": "type2", "grid": {"fc_low": [0.8], "Dc_low": [0.7], "Dc_high": [0.0, 0.3]}}]
    sim = {"dt": 0.001, "duration": 1505, "t_settle": 5}
    rk4 = run_sweep(small_cfg(models=models, simulation={**sim, "method": "rk4"}, execution={"jobs": 2, "chunk_size": 2}))
    exact_cfg = small_cfg(models=models, simulation={**sim, "method": "exact"})
    exact = run_sweep(exact_cfg)
    v = exact_cfg.vehicle_obj
    from suspsweep.physics.models import params_of_row
    from suspsweep.engine.inputs import white_velocity_q
    for i in range(len(rk4)):
        kind = rk4.loc[i, "model"]
        params = params_of_row(rk4.loc[i])
        spread = linear.rms_relative_std(v, kind, params, white_velocity_q(exact_cfg), 1500)
        for key in ("zc_acc_rms", "zc_iso_rms", "fdyn_rms", "zcw_rms"):
            assert rk4.loc[i, key] == pytest.approx(exact.loc[i, key], rel=4 * spread[key] + 0.002), (i, key)
    assert exact["zc_acc_max"].isna().all() and (exact["status"] == "ok").all()


def test_exact_is_refused_for_nonlinear_models_and_other_roads(tmp_path, base_raw):
    base_raw["models"] = SMALL_MODELS
    p = write_config(tmp_path, base_raw, name="sweep.yaml")
    res = runner.invoke(app, ["run", str(p), "--method", "exact", "--out", str(tmp_path / "o.parquet")])
    assert res.exit_code == 2 and "models[2].kind: method 'exact' needs a linear model" in res.output
    base_raw["models"] = SMALL_MODELS[:1]
    base_raw["road"] = {"kind": "sine", "amplitude": 0.01, "frequency": 2.0}
    p = write_config(tmp_path, base_raw, name="sweep.yaml")
    res = runner.invoke(app, ["run", str(p), "--method", "exact", "--out", str(tmp_path / "o.parquet")])
    assert res.exit_code == 2 and "needs road.kind 'white_velocity'" in res.output
    assert not (tmp_path / "o.parquet").exists()


def test_cli_run_refuses_to_overwrite_then_force_replaces(tmp_path, base_raw):
    base_raw["simulation"] = {"dt": 0.001, "duration": 3, "t_settle": 1}
    p = write_config(tmp_path, base_raw, name="sweep.yaml")
    out = tmp_path / "r.parquet"
    res = runner.invoke(app, ["run", str(p), "--out", str(out), "--jobs", "1"])
    assert res.exit_code == 0, res.output
    assert "4 points" in res.output and "━" not in res.output  # no progress bar off a terminal
    before = out.read_bytes()
    res = runner.invoke(app, ["run", str(p), "--out", str(out), "--set", "simulation.duration=4"])
    assert res.exit_code == 2 and "output exists; use --force" in res.output
    assert out.read_bytes() == before
    res = runner.invoke(app, ["run", str(p), "--out", str(out), "--force", "--set", "simulation.duration=4"])
    assert res.exit_code == 0, res.output
    assert out.read_bytes() != before


def test_run_reports_where_its_time_went(tmp_path, small_cfg, base_raw):
    """The phases of a run add up to its time, and the CLI's summary line prints them."""
    from suspsweep.engine.sweep import run_sweep_detailed

    res = run_sweep_detailed(small_cfg(), out=tmp_path / "r.parquet")
    assert list(res.phases) == ["prepare", "simulate", "write"]
    assert all(v >= 0.0 for v in res.phases.values())
    assert sum(res.phases.values()) == pytest.approx(res.seconds, abs=1e-9)
    assert res.phases["simulate"] > 0.0  # 15 points over 6 s of road were simulated
    base_raw["simulation"] = {"dt": 0.001, "duration": 3, "t_settle": 1}
    cli = runner.invoke(app, ["run", str(write_config(tmp_path, base_raw, name="sweep.yaml")), "--out", str(tmp_path / "c.parquet")])
    assert cli.exit_code == 0, cli.output
    line = next(x for x in cli.output.splitlines() if " points (" in x and " in " in x)
    assert re.search(r"in [0-9.]+ s \(prepare [0-9.]+, simulate [0-9.]+, write [0-9.]+ s\)", line), line


def test_cli_run_uses_config_output_relative_to_the_config(tmp_path, base_raw):
    base_raw["simulation"] = {"dt": 0.001, "duration": 3, "t_settle": 1}
    base_raw["output"] = "sub/res.parquet"
    p = write_config(tmp_path, base_raw, name="sweep.yaml")
    res = runner.invoke(app, ["run", str(p), "--jobs", "1"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "sub" / "res.parquet").is_file()


BAD_CONFIGS = [
    ("yaml", "road: {kind: white_velocity\n", "sweep.yaml:2:1: YAML error"),
    ("value", {"models": [{"kind": "standard", "grid": {"Dc": [0.2, -0.1]}}]}, "models[0].grid.Dc: must be >= 0 and <= 20, got -0.1"),
    ("unknown", {"simulation": {"dt": 0.001, "durashun": 3}}, "simulation.durashun: unknown key; did you mean 'duration'?"),
    ("unknown-top", {"modles": []}, "modles: unknown key; did you mean 'models'?"),
    ("param", {"models": [{"kind": "sa_force", "grid": {"fc": [1.0]}}]}, "models[0].grid.fc: model 'sa_force' takes no parameter 'fc'"),
    ("empty", {"models": [{"kind": "standard", "grid": {"fc": []}}]}, "models[0].grid.fc: empty grid axis"),
    ("empty-range", {"models": [{"kind": "standard", "grid": {"fc": {"start": 1.6, "stop": 0.8, "step": 0.1}}}]}, "models[0].grid.fc.stop: 0.8 is below start 1.6"),
    ("no-models", {"models": []}, "models: List should have at least 1 item"),
    ("kind", {"models": [{"kind": "type3"}]}, "models[0].kind: input should be"),
    ("road-file", {"road": {"kind": "profile", "file": "missing.csv", "speed_kmh": 50}}, "road.file: no such file"),
    ("road-kind", {"road": {"kind": "gravel"}}, "road.kind: unknown road kind 'gravel'"),
    ("iso", {"road": {"kind": "white_velocity", "iso_class": "Q", "speed_kmh": 50}}, "road.iso_class: must be one of A, B"),
]


@pytest.mark.parametrize("case, change, message", BAD_CONFIGS, ids=[c[0] for c in BAD_CONFIGS])
def test_bad_configs_exit_2_with_one_line_and_write_nothing(tmp_path, base_raw, case, change, message):
    if isinstance(change, str):
        p = tmp_path / "sweep.yaml"
        p.write_text(change)
    else:
        base_raw.update(change)
        p = write_config(tmp_path, base_raw, name="sweep.yaml")
    out = tmp_path / "out.parquet"
    for cmd in (["run", str(p), "--out", str(out)], ["validate", str(p)]):
        res = runner.invoke(app, cmd)
        assert res.exit_code == 2, res.output
        assert message in res.output, res.output
        assert len(res.output.strip().splitlines()) == 1
    assert sorted(x.name for x in tmp_path.iterdir()) == ["sweep.yaml"]


def test_validate_prints_the_sweep_size(tmp_path):
    res = runner.invoke(app, ["validate", str(CONFIGS / "paper_fig4.yaml")])
    assert res.exit_code == 0, res.output
    assert "3906 points (standard 126, type1 1890, type2 1890)" in res.output


def test_bad_override_exit_2(tmp_path, base_raw):
    p = write_config(tmp_path, base_raw, name="sweep.yaml")
    res = runner.invoke(app, ["run", str(p), "--out", str(tmp_path / "o.parquet"), "--set", "simulation.dt"])
    assert res.exit_code == 2 and "expected KEY=VALUE" in res.output


def test_leftover_parts_need_resume_or_force(tmp_path, small_cfg):
    out = tmp_path / "r.parquet"
    parts_dir(out).mkdir()
    (parts_dir(out) / "manifest.json").write_text(json.dumps({"fingerprint": "x"}))
    with pytest.raises(SweepError, match="use --resume to continue it or --force"):
        run_sweep(small_cfg(), out=out)
    with pytest.raises(SweepError, match="different config or version"):
        run_sweep(small_cfg(), out=out, resume=True)
    run_sweep(small_cfg(), out=out, force=True)
    assert out.is_file() and not parts_dir(out).exists()


def test_kill_and_resume_a_real_run(tmp_path, base_raw):
    """SIGKILL a running `suspsweep run` once some chunks are done; nothing half-written remains,
    --resume computes only the missing points and the result equals an uninterrupted run's."""
    base_raw["models"] = [{"kind": "sa_force", "grid": {"Ba_ratio": {"start": 0.0, "stop": 4.0, "num": 60}}}]
    base_raw["simulation"] = {"dt": 0.001, "duration": 400, "t_settle": 1}
    base_raw["execution"] = {"jobs": 1, "chunk_size": 2}
    p = write_config(tmp_path, base_raw, name="sweep.yaml")
    out = tmp_path / "killed.parquet"
    pdir = parts_dir(out)
    proc = subprocess.Popen([SUSPSWEEP, "run", str(p), "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(pdir.glob("chunk-*.parquet"))) < 3:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()  # also closes its pipes
    assert not out.exists()
    kept = list(pdir.glob("chunk-*.parquet"))
    assert 3 <= len(kept) < 30
    for f in kept:
        pd.read_parquet(f)  # every kept part is whole
    res = runner.invoke(app, ["run", str(p), "--out", str(out), "--resume"])
    assert res.exit_code == 0, res.output
    reused = int(res.output.split("reused ")[1].split(";")[0])
    # a chunk renamed into place just before the kill, before its checksum line, is recomputed
    assert reused in (2 * len(kept), 2 * len(kept) - 2) and f"computed {60 - reused}," in res.output
    full = tmp_path / "full.parquet"
    assert runner.invoke(app, ["run", str(p), "--out", str(full)]).exit_code == 0
    pd.testing.assert_frame_equal(pd.read_parquet(out), pd.read_parquet(full), check_exact=True)
    assert not pdir.exists()


def test_dask_backend_equals_loky(small_cfg):
    """execution.backend: dask on a small local cluster (2 worker processes) gives the loky numbers."""
    pytest.importorskip("dask.distributed")
    loky = run_sweep(small_cfg(execution={"jobs": 2, "chunk_size": 4, "backend": "loky"}))
    dask = run_sweep(small_cfg(execution={"jobs": 2, "chunk_size": 4, "backend": "dask"}))
    pd.testing.assert_frame_equal(loky, dask, check_exact=True)


@pytest.mark.parametrize("method", ["rk4", "exact"])
def test_thread_and_process_backends_give_the_same_bits(small_cfg, method):
    """Two jobs on threads (the default) and on loky processes give one job's frame, value for value."""
    over = {} if method == "rk4" else {"models": SMALL_MODELS[:2],
                                       "simulation": {"method": "exact", "dt": 0.001, "duration": 6}}
    one = run_sweep(small_cfg(**over))
    for backend in ("threads", "loky"):
        other = run_sweep(small_cfg(**over, execution={"jobs": 2, "chunk_size": 2, "backend": backend}))
        pd.testing.assert_frame_equal(one, other, check_exact=True)


def test_the_kernel_releases_the_gil_so_threads_run_chunks_together(small_cfg):
    """While a lane kernel runs on another thread, this thread keeps running Python: the kernel does
    not hold the GIL (``nogil``), which lets the threads backend compute two chunks at once. Held,
    this thread would stall for the whole kernel call (its longest pause = the call's length)."""
    import threading

    from suspsweep.engine.points import model_blocks, preflight, resolved_of
    from suspsweep.engine.evaluation import rk4_columns

    cfg = small_cfg(simulation={"dt": 0.001, "duration": 1500, "t_settle": 1})
    pre = preflight(cfg)
    kind, idx = next(iter(model_blocks(pre.columns["model"])))
    p = resolved_of(pre.columns, kind, idx)

    def kernel():
        rk4_columns(cfg.vehicle_obj, pre.road, 1.0, kind, p, len(idx), pre.stable[idx])

    kernel()  # loaded (or compiled) before the measured run
    t = threading.Thread(target=kernel)
    t0 = last = time.perf_counter()
    longest = 0.0
    t.start()
    while t.is_alive():
        now = time.perf_counter()
        longest, last = max(longest, now - last), now
    call = time.perf_counter() - t0
    assert call > 0.05 and longest < 0.5 * call, f"this thread stalled {longest:.3f} s of a {call:.3f} s kernel call"


def test_workers_get_the_road_once_as_a_file_with_the_same_numbers(tmp_path, small_cfg):
    """A chunk's task carries the road's file name, not its samples (the pickled context is a few
    kB against the road's MBs), and a worker that maps the file computes the same bits."""
    import pickle

    from suspsweep.engine.points import preflight
    from suspsweep.engine.worker import STABLE, make_context, run_chunk, share_road

    cfg = small_cfg(simulation={"dt": 0.001, "duration": 60, "t_settle": 1})
    pre = preflight(cfg)
    ctx = make_context("rk4", cfg.vehicle_obj, 1.0, None, pre.road)
    shared = share_road(ctx, tmp_path)
    assert len(pickle.dumps(shared)) < 20_000 < pre.road.stages.nbytes // 10
    chunk = {**pre.columns, STABLE: pre.stable}
    a, b = run_chunk(ctx, chunk), run_chunk(shared, chunk)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])


@pytest.mark.parametrize("method", ["rk4", "exact"])
def test_a_run_writes_its_results_without_importing_pandas(tmp_path, method):
    """`suspsweep run` keeps and writes its results as Arrow tables: pandas, 0.3-0.4 s of every
    run's start-up, is never imported; the file reads back in pandas as the library's DataFrame."""
    from suspsweep import load_config

    out = tmp_path / "r.parquet"
    over = ["simulation.duration=3", "simulation.t_settle=1", f"simulation.method={method}"]
    argv = ["run", "configs/quick.yaml", "--quiet", "--out", str(out)] + [a for o in over for a in ("--set", o)]
    code = ("import sys; from suspsweep.cli import main; sys.argv = ['suspsweep'] + sys.argv[1:]\n"
            "try:\n    main()\nexcept SystemExit as exc:\n    print('EXIT', exc.code)\n"
            "print('PANDAS', 'pandas' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=CONFIGS.parent)
    assert "EXIT 0" in res.stdout and "PANDAS False" in res.stdout, res.stdout[-300:] + res.stderr[-300:]
    expected = run_sweep(load_config(CONFIGS / "quick.yaml", over), jobs=1)
    pd.testing.assert_frame_equal(pd.read_parquet(out), expected, check_exact=True)


def test_assembly_sorts_by_point_and_keeps_the_first_row_of_a_point_twice():
    from suspsweep.files.storage import arrow_table
    from suspsweep.engine.sweep import assemble

    a = arrow_table({"point_id": np.array([4, 1]), "v": np.array([40.0, 10.0])})
    b = arrow_table({"point_id": np.array([2, 4, 0]), "v": np.array([20.0, -1.0, 0.0])})
    out = assemble([a, b])
    assert out.column("point_id").to_pylist() == [0, 1, 2, 4]
    assert out.column("v").to_pylist() == [0.0, 10.0, 20.0, 40.0]


def test_assembly_of_sorted_runs_copies_nothing():
    """Chunks are sorted runs of ids: put in order of their first id they are the sorted table, and
    the results are then held once (the chunks' own buffers), not twice."""
    from suspsweep.files.storage import arrow_table
    from suspsweep.engine.sweep import assemble

    runs = [arrow_table({"point_id": np.arange(lo, lo + 3), "v": np.arange(lo, lo + 3) * 1.5}) for lo in (6, 0, 3)]
    out = assemble(runs)
    assert out.column("point_id").to_pylist() == list(range(9))
    assert out.column("v").to_pylist() == [1.5 * i for i in range(9)]
    addresses = {c.buffers()[1].address for c in out.column("v").chunks}
    assert addresses == {r.column("v").chunk(0).buffers()[1].address for r in runs}


def test_a_signal_right_after_the_final_rename_leaves_a_complete_run(tmp_path, small_cfg, base_raw, monkeypatch):
    """SIGINT while the results file is being renamed into place: the part folder is removed in the
    same step, the output is whole, and `run` says complete, not "kept ... --resume"."""
    from suspsweep.engine import sweep

    real = sweep.write_tables_atomic  # the results file, written from the parts
    out = tmp_path / "r.parquet"

    def then_signal(tables, path, *args, **kwargs):
        written = real(tables, path, *args, **kwargs)
        if Path(path) == out:
            signal.raise_signal(signal.SIGINT)
        return written

    monkeypatch.setattr(sweep, "write_tables_atomic", then_signal)
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_sweep(small_cfg(), out=out)
        assert out.is_file() and not parts_dir(out).exists()
        assert len(pd.read_parquet(out)) == 15
        base_raw["simulation"] = {"dt": 0.001, "duration": 3, "t_settle": 1}
        out = tmp_path / "cli.parquet"
        res = runner.invoke(app, ["run", str(write_config(tmp_path, base_raw, name="sweep.yaml")), "--out", str(out)])
    finally:
        signal.signal(signal.SIGINT, old)
    assert res.exit_code == 130, res.output
    assert "complete" in res.output and "--resume" not in res.output, res.output
    assert out.is_file() and not parts_dir(out).exists()


@pytest.mark.parametrize("length, ok", [(245, False), (249, False), (241, True)])
def test_an_output_name_too_long_for_the_temporary_file_is_refused_up_front(tmp_path, base_raw, length, ok):
    """Names of 245-249 bytes fit the file system (255) but not a run's temporary name
    ``.<name>.XXXXXXXX.tmp``: refused before any work with one line naming the output, nothing
    created; 241 bytes, the longest that fits, runs."""
    base_raw["simulation"] = {"dt": 0.001, "duration": 3, "t_settle": 1}
    p = write_config(tmp_path, base_raw, name="sweep.yaml")
    out = tmp_path / ("r" * (length - len(".parquet")) + ".parquet")
    res = subprocess.run([SUSPSWEEP, "run", str(p), "--out", str(out), "--quiet"], capture_output=True, text=True)
    if ok:
        assert res.returncode == 0, res.stderr
        assert out.is_file() and not parts_dir(out).exists()
        return
    assert res.returncode == 2, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "output name is" in res.stderr and str(out) in res.stderr
    assert ".tmp:" not in res.stderr and sorted(f.name for f in tmp_path.iterdir()) == ["sweep.yaml"]


def test_a_resume_of_a_finished_output_says_nothing_to_resume(tmp_path, base_raw):
    """`run --resume` on a complete output of the same config: "nothing to resume", exit 0, the file
    untouched; of another config: the usual refusal; `--resume --force`: one line, exit 2."""
    base_raw["simulation"] = {"dt": 0.001, "duration": 3, "t_settle": 1}
    p = write_config(tmp_path, base_raw, name="sweep.yaml")
    out = tmp_path / "r.parquet"
    assert runner.invoke(app, ["run", str(p), "--out", str(out), "--quiet"]).exit_code == 0
    before = out.stat().st_mtime_ns
    res = runner.invoke(app, ["run", str(p), "--out", str(out), "--resume"])
    assert res.exit_code == 0 and "nothing to resume" in res.output and "complete" in res.output, res.output
    assert out.stat().st_mtime_ns == before
    res = runner.invoke(app, ["run", str(p), "--out", str(out), "--resume", "--set", "road.seed=2"])
    assert res.exit_code == 2 and "output exists" in res.output
    res = runner.invoke(app, ["run", str(p), "--out", str(tmp_path / "new.parquet"), "--resume", "--force"])
    assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1 and "--resume and --force" in res.output
    assert not (tmp_path / "new.parquet").exists() and not parts_dir(tmp_path / "new.parquet").exists()


def test_an_edited_manifest_fingerprint_is_named_as_such(tmp_path, small_cfg):
    """Parts whose manifest fingerprint was edited (config, version and inputs unchanged) are refused
    as an edited manifest, not as "different input files"."""
    out = tmp_path / "r.parquet"
    seen = {"n": 0}

    def stop_after_two(done, total):
        seen["n"] += 1
        if seen["n"] > 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(small_cfg(), out=out, progress=stop_after_two)
    manifest = parts_dir(out) / "manifest.json"
    man = json.loads(manifest.read_text())
    manifest.write_text(json.dumps({**man, "fingerprint": "0123456789abcdef"}))
    with pytest.raises(SweepError, match="does not match its own config") as err:
        run_sweep(small_cfg(), out=out, resume=True)
    assert "different input files" not in str(err.value)


def test_the_resume_hint_keeps_the_options_and_escapes_a_newline():
    """The printed resume command keeps --jobs, --set and --quiet, stays on one line for a path with
    a newline, and a shell reads it back as the same words."""
    from suspsweep.cli import resume_command

    cmd = resume_command(Path("c.yaml"), Path("odd\nname.parquet"), ["road.seed=2"], jobs=2, quiet=True)
    assert "\n" not in cmd
    words = subprocess.run(["bash", "-c", "printf '%s\\0' " + cmd], capture_output=True, text=True).stdout.split("\0")[:-1]
    assert words == ["suspsweep", "run", "c.yaml", "--resume", "--out", "odd\nname.parquet", "--jobs", "2",
                     "--set", "road.seed=2", "--quiet"]


def test_replicates_combine_independent_road_seeds_as_mean_squares(small_cfg):
    """`simulation.replicates: 3` equals three one-replicate runs on seeds 1, 2, 3: rms the root
    of the mean of the mean squares, `_se` the delta-method standard error of that root, maxima the
    largest and minima the smallest; the same bits whatever the chunking and the jobs."""
    from suspsweep.physics.metrics import RMS_METRICS

    rep = run_sweep(small_cfg(simulation={"dt": 0.001, "duration": 6, "t_settle": 1, "replicates": 3}))
    singles = [run_sweep(small_cfg(road={"kind": "white_velocity", "iso_class": "B", "speed_kmh": 180, "seed": s}))
               for s in (1, 2, 3)]
    assert list(rep.point_id) == list(singles[0].point_id)
    assert [c for c in rep.columns if c.endswith("_se")] == [f"{m}_se" for m in RMS_METRICS]
    ok = (rep.status == "ok").to_numpy()
    assert ok.sum() >= 10
    for m in ("zc_iso_rms", "fdyn_rms", "zcw_rms"):
        ms = np.stack([s[m].to_numpy() ** 2 for s in singles])[:, ok]
        np.testing.assert_allclose(rep[m].to_numpy()[ok], np.sqrt(ms.mean(axis=0)), rtol=1e-14)
        se = ms.std(axis=0, ddof=1) / np.sqrt(3) / (2 * np.sqrt(ms.mean(axis=0)))
        np.testing.assert_allclose(rep[f"{m}_se"].to_numpy()[ok], se, rtol=1e-12)
        assert (rep[f"{m}_se"].to_numpy()[ok] > 0).all()
    np.testing.assert_array_equal(rep.zcw_max[ok], np.max([s.zcw_max[ok] for s in singles], axis=0))
    np.testing.assert_array_equal(rep.fdyn_min[ok], np.min([s.fdyn_min[ok] for s in singles], axis=0))
    other = run_sweep(small_cfg(simulation={"dt": 0.001, "duration": 6, "t_settle": 1, "replicates": 3},
                                execution={"jobs": 2, "backend": "threads", "chunk_size": 5}))
    pd.testing.assert_frame_equal(rep, other, check_exact=True)


def test_one_replicate_adds_no_column_and_more_change_the_fingerprint(small_cfg):
    """`replicates: 1` (the default) is today's run, without `_se` columns; 2 is another sweep
    (its parts are not resumed into a one-replicate run)."""
    from suspsweep.engine.provenance import fingerprint

    base = small_cfg()
    one = small_cfg(simulation={"dt": 0.001, "duration": 6, "t_settle": 1, "replicates": 1})
    two = small_cfg(simulation={"dt": 0.001, "duration": 6, "t_settle": 1, "replicates": 2})
    assert fingerprint(one) == fingerprint(base) != fingerprint(two)
    assert not [c for c in run_sweep(one).columns if c.endswith("_se")]


def test_workers_get_every_replicate_road_as_a_file_with_the_same_numbers(tmp_path, small_cfg):
    from suspsweep.engine.points import preflight
    from suspsweep.engine.worker import STABLE, make_context, run_chunk, share_road

    cfg = small_cfg(simulation={"dt": 0.001, "duration": 6, "t_settle": 1, "replicates": 3})
    pre = preflight(cfg)
    assert len(pre.replicas) == 2
    ctx = make_context("rk4", cfg.vehicle_obj, 1.0, None, pre.road, pre.replicas)
    shared = share_road(ctx, tmp_path)
    assert len(shared.replica_files) == 2 and all(r.stages.size == 0 for r in shared.replicas)
    chunk = {**pre.columns, STABLE: pre.stable}
    a, b = run_chunk(ctx, chunk), run_chunk(shared, chunk)
    assert "zc_iso_rms_se" in a
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])


def test_the_exact_path_ignores_replicates(small_cfg):
    """The exact rms has no sampling error: `replicates: 3` on the exact path gives the
    one-replicate columns and bits."""
    models = [SMALL_MODELS[0]]
    one = run_sweep(small_cfg(models=models, simulation={"method": "exact"}))
    three = run_sweep(small_cfg(models=models, simulation={"method": "exact", "replicates": 3}))
    pd.testing.assert_frame_equal(one, three, check_exact=True)


def test_exact_rms_lies_within_three_standard_errors_of_the_replicate_mean(small_cfg):
    """Physics check of the `_se` columns on a linear sweep (6 points, 10 s measured per replicate):
    the exact (Lyapunov) rms of 5 metrics lies within 3 standard errors of the mean over 32 road
    replicates for at least 90 % of the 30 (point, metric) pairs (3 SE: a normal replicate mean
    misses it 0.3 % of the time; the points share their roads, so misses come together and the
    bar is a share, not every pair; RK4's own step bias at dt = 1 ms is far below 1 SE), and the
    standard error shrinks as 1/sqrt(N): the median SE(8) / SE(32) over the pairs is sqrt(4) = 2
    within [1.5, 2.7] (an SE from 8 replicates scatters by about 25 %; seeds 1, 5 and 9 gave
    1.6-2.2)."""
    models = [{"kind": "standard", "grid": {"fc": [0.9, 1.3], "Dc": [0.25, 0.5]}},
              {"kind": "type2", "grid": {"fc_low": [0.9], "Dc_low": [0.3], "Dc_high": [0.0, 0.4]}}]
    sim = {"dt": 0.001, "duration": 12, "t_settle": 2}
    exact = run_sweep(small_cfg(models=models, simulation={**sim, "method": "exact"}))
    r8 = run_sweep(small_cfg(models=models, simulation={**sim, "replicates": 8}))
    r32 = run_sweep(small_cfg(models=models, simulation={**sim, "replicates": 32}))
    assert (r32.status == "ok").all()
    metrics = ["zc_iso_rms", "fdyn_rms", "zcw_rms", "zc_acc_rms", "vcw_rms"]
    z = np.concatenate([((r32[m] - exact[m]) / r32[f"{m}_se"]).to_numpy() for m in metrics])
    assert np.mean(np.abs(z) <= 3.0) >= 0.9, np.round(z, 2)
    ratio = np.concatenate([(r8[f"{m}_se"] / r32[f"{m}_se"]).to_numpy() for m in metrics])
    assert 1.5 <= np.median(ratio) <= 2.7, np.round(ratio, 2)


def test_batch_means_keep_the_metric_bits_and_agree_with_replicates(small_cfg):
    """`simulation.batches: 8` on one 40 s road: every metric keeps the bits of a run without it
    (the kernel copies its running sums at the batch ends, the sums themselves are not touched);
    the exact rms lies within 3 batch-means standard errors for at least 90 % of the 30
    (point, metric) pairs (one shared road: the pairs miss together, hence a share; seeds 1, 5, 9
    gave 30, 30 and 29 of 30); and the error equals the replicate error from the same amount of
    road (8 replicates of 5 s) within [0.6, 1.5] in the median (seeds 1, 5, 9: 0.82, 0.88, 1.14;
    batches slightly correlated, so a little below 1)."""
    models = [{"kind": "standard", "grid": {"fc": [0.9, 1.3], "Dc": [0.25, 0.5]}},
              {"kind": "type2", "grid": {"fc_low": [0.9], "Dc_low": [0.3], "Dc_high": [0.0, 0.4]}}]
    sim = {"dt": 0.001, "duration": 42, "t_settle": 2}
    plain = run_sweep(small_cfg(models=models, simulation=sim))
    batched = run_sweep(small_cfg(models=models, simulation={**sim, "batches": 8}))
    pd.testing.assert_frame_equal(batched[plain.columns], plain, check_exact=True)
    exact = run_sweep(small_cfg(models=models, simulation={**sim, "method": "exact"}))
    short = run_sweep(small_cfg(models=models, simulation={**sim, "duration": 7, "replicates": 8}))
    metrics = ["zc_iso_rms", "fdyn_rms", "zcw_rms", "zc_acc_rms", "vcw_rms"]
    assert (batched.status == "ok").all() and all((batched[f"{m}_se"] > 0).all() for m in metrics)
    z = np.concatenate([((batched[m] - exact[m]) / batched[f"{m}_se"]).to_numpy() for m in metrics])
    assert np.mean(np.abs(z) <= 3.0) >= 0.9, np.round(z, 2)
    ratio = np.concatenate([(batched[f"{m}_se"] / short[f"{m}_se"]).to_numpy() for m in metrics])
    assert 0.6 <= np.median(ratio) <= 1.5, np.round(ratio, 2)
