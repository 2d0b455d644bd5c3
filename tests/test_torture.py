"""Results that cannot be silently mixed or corrupted, and early exits that leave no debris.

`make test` runs one case of each kind; `make torture` also runs the ``torture``-marked loops
(kills at random moments with every signal, more damaged chunks). Each case says what it does to a
real `suspsweep run` and what must hold afterwards.
"""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from suspsweep import load_config
from suspsweep.cli import app
from suspsweep.engine.parts import CHUNK_LOG, parts_dir
from suspsweep.engine.sweep import run_sweep

from conftest import interrupted_parts, interruptible, wait_for_parts, write_config

SUSPSWEEP = str(Path(sys.executable).with_name("suspsweep"))
runner = CliRunner()


def sweep_raw(n: int = 40, duration: float = 400.0, jobs: int = 1, chunk: int = 2, road=None) -> dict:
    return {
        "name": "torture",
        "road": road or {"kind": "white_velocity", "iso_class": "B", "speed_kmh": 180, "seed": 1},
        "simulation": {"dt": 0.001, "duration": duration, "t_settle": 1},
        "models": [{"kind": "sa_force", "grid": {"Ba_ratio": {"start": 0.0, "stop": 4.0, "num": n}}}],
        "execution": {"jobs": jobs, "chunk_size": chunk},
    }


def start(cfg: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(interruptible([SUSPSWEEP, "run", str(cfg), "--out", str(out), *extra]),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_chunks(proc: subprocess.Popen, out: Path, n: int, timeout: float = 120.0) -> None:
    wait_for_parts(proc, parts_dir(out), "chunk-*.parquet", n, timeout)


def reference(tmp_path: Path, cfg: Path) -> bytes:
    full = tmp_path / "reference.parquet"
    if not full.exists():
        res = runner.invoke(app, ["run", str(cfg), "--out", str(full), "--quiet"])
        assert res.exit_code == 0, res.output
    return full.read_bytes()


# --- kills ---------------------------------------------------------------------------------------

def kill_and_resume(tmp_path: Path, sig: int, chunks_before: int) -> None:
    cfg = write_config(tmp_path, sweep_raw())
    out = tmp_path / "r.parquet"
    proc = start(cfg, out)
    wait_for_chunks(proc, out, chunks_before)
    proc.send_signal(sig)
    proc.communicate(timeout=60)
    assert proc.returncode == {signal.SIGKILL: -9, signal.SIGTERM: 143, signal.SIGINT: 130}[sig]
    assert not out.exists()
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out), "--resume", "--quiet"])
    assert res.exit_code == 0, res.output
    assert out.read_bytes() == reference(tmp_path, cfg)
    assert not parts_dir(out).exists() and not out.with_name(out.name + ".lock").exists()


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
def test_kill_with_each_signal_then_resume_gives_the_same_bytes(tmp_path, sig):
    kill_and_resume(tmp_path, sig, 3)


@pytest.mark.torture
@pytest.mark.parametrize("case", range(12))
def test_kill_at_random_moments_then_resume(tmp_path, case):
    rng = random.Random(case)
    kill_and_resume(tmp_path, rng.choice([signal.SIGKILL, signal.SIGTERM, signal.SIGINT]), rng.randint(1, 15))


@pytest.mark.parametrize("backend", ["threads", "loky"])
def test_a_doubled_sigterm_from_timeout_still_prints_the_resume_line(tmp_path, backend):
    """SIGTERM to the run's whole process group, twice (GNU ``timeout`` signals the child, then its
    group, so the run and its loky workers are hit): exit 143, the resume line last, no traceback
    and no lost-worker retry; the kept chunks resume to the bytes of an uninterrupted run."""
    raw = sweep_raw(n=12, duration=200, jobs=2)
    raw["execution"]["backend"] = backend
    cfg = write_config(tmp_path, raw)
    out = tmp_path / "r.parquet"
    proc = subprocess.Popen(interruptible([SUSPSWEEP, "run", str(cfg), "--out", str(out)]), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        wait_for_chunks(proc, out, 1)
        os.killpg(proc.pid, signal.SIGTERM)
        os.killpg(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "died" not in err, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("suspsweep: terminated: ") and "points are kept in" in last, err
    assert last.endswith(f"continue with: suspsweep run {cfg} --resume --out {out}"), err
    assert list(parts_dir(out).glob("chunk-*.parquet"))
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out), "--resume", "--quiet"])
    assert res.exit_code == 0, res.output
    assert out.read_bytes() == reference(tmp_path, cfg)


def test_a_second_sigterm_while_the_run_says_what_it_keeps_is_harmless(tmp_path):
    """A second SIGTERM that lands while the stopped run counts its kept points (where a doubled
    signal used to escape as a bare "suspsweep: terminated", exit 143 without the resume line):
    the resume line is still said, exit 143, and the kept chunks resume to the same bytes."""
    cfg = write_config(tmp_path, sweep_raw(n=12, duration=200, jobs=2))
    out = tmp_path / "r.parquet"
    code = ("import os, signal, sys\nimport suspsweep.engine.parts as parts\nreal = parts.kept_points\n"
            "def signalled_again(pdir):\n    os.kill(os.getpid(), signal.SIGTERM)\n    return real(pdir)\n"
            "parts.kept_points = signalled_again\nfrom suspsweep.__main__ import main\n"
            "sys.argv = ['suspsweep'] + sys.argv[1:]\nmain()")
    proc = subprocess.Popen([sys.executable, "-c", code, "run", str(cfg), "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        wait_for_chunks(proc, out, 1)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("suspsweep: terminated: ") and "points are kept in" in last, err
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out), "--resume", "--quiet"])
    assert res.exit_code == 0, res.output
    assert out.read_bytes() == reference(tmp_path, cfg)


def _descendants(pid: int) -> set[int]:
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = (task / "children").read_text().split()
            except OSError:
                continue
            for k in map(int, kids):
                if k not in out:
                    out.add(k)
                    todo.append(k)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc to find the workers")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_workers_exit_soon_after_their_parent_dies(tmp_path, sig):
    """2 loky workers (and loky's resource tracker) must be gone within 10 s of the parent's death,
    so that `suspsweep run ... | tee log` ends."""
    raw = sweep_raw(n=60, duration=600, jobs=2)
    raw["execution"]["backend"] = "loky"
    cfg = write_config(tmp_path, raw)
    out = tmp_path / "r.parquet"
    proc = start(cfg, out)
    wait_for_chunks(proc, out, 2)
    kids = _descendants(proc.pid)
    assert len(kids) >= 2, kids
    proc.send_signal(sig)
    proc.communicate(timeout=60)
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(k) for k in kids):
        time.sleep(0.1)
    assert not [k for k in kids if _alive(k)], "workers outlived their parent by 10 s"


# --- concurrent writers ------------------------------------------------------------------------------

def test_a_second_writer_of_the_same_output_is_refused(tmp_path):
    """While a seed-1 run writes, a seed-2 --force run on the same output exits 2 naming the holder;
    the first run then finishes with only its own rows."""
    cfg1 = write_config(tmp_path, sweep_raw(n=240, duration=1000), "c1.yaml")  # runs for about 10 s
    raw2 = sweep_raw(n=240, duration=1000)
    raw2["road"]["seed"] = 2
    cfg2 = write_config(tmp_path, raw2, "c2.yaml")
    out = tmp_path / "r.parquet"
    proc = start(cfg1, out)
    wait_for_chunks(proc, out, 1)
    res = subprocess.run([SUSPSWEEP, "run", str(cfg2), "--out", str(out), "--force"], capture_output=True, text=True)
    assert res.returncode == 2, res.stderr
    assert f"{out}: another suspsweep run (pid {proc.pid}) is writing this output" in res.stderr
    assert res.stderr.count("\n") == 1
    res = subprocess.run([SUSPSWEEP, "run", str(cfg2), "--out", str(out), "--resume"], capture_output=True, text=True)
    assert res.returncode == 2 and "another suspsweep run" in res.stderr
    proc.communicate(timeout=120)
    assert proc.returncode == 0
    assert out.read_bytes() == reference(tmp_path, cfg1)


def test_a_stale_lock_of_a_dead_process_is_taken_over(tmp_path):
    cfg = write_config(tmp_path, sweep_raw(n=4, duration=5))
    out = tmp_path / "r.parquet"
    out.with_name(out.name + ".lock").write_text("999999\n")  # nobody holds it
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    assert not out.with_name(out.name + ".lock").exists()


# --- changed inputs and damaged parts ------------------------------------------------------------------

def test_a_changed_road_file_is_not_resumed(tmp_path):
    import numpy as np

    x = np.linspace(0, 2000, 20001)
    z = 0.01 * np.sin(2 * np.pi * 0.05 * x) + 0.003 * np.sin(2 * np.pi * 0.4 * x)
    road = tmp_path / "road.csv"
    pd.DataFrame({"x": x, "z": z}).to_csv(road, index=False)
    cfg = write_config(tmp_path, sweep_raw(n=12, duration=10, road={"kind": "profile", "file": "road.csv", "speed_kmh": 72}))
    out = tmp_path / "r.parquet"
    interrupted_parts(load_config(cfg), out)
    pd.DataFrame({"x": x, "z": 1.01 * z}).to_csv(road, index=False)  # same shape, other bytes
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out), "--resume"])
    assert res.exit_code == 2, res.output
    assert "road.file " in res.output and "road.csv changed since the parts were computed" in res.output


def _damage(chunk: Path, how: str) -> None:
    if how == "flipped byte":
        data = bytearray(chunk.read_bytes())
        data[len(data) // 2] ^= 0x01
        chunk.write_bytes(bytes(data))
    elif how == "missing column":
        pd.read_parquet(chunk).drop(columns=["zcw_rms"]).to_parquet(chunk)
    elif how == "wrong ids":
        df = pd.read_parquet(chunk)
        df["point_id"] = df["point_id"] + 1000
        df.to_parquet(chunk)
    elif how == "no point_id":
        pd.read_parquet(chunk).drop(columns=["point_id"]).to_parquet(chunk)
    elif how == "not parquet":
        chunk.write_bytes(b"PAR1 garbage")


@pytest.mark.parametrize("how", ["flipped byte", "missing column", "wrong ids", "no point_id", "not parquet"])
def test_a_damaged_chunk_is_recomputed_and_said(tmp_path, how):
    cfg = write_config(tmp_path, sweep_raw(n=12, duration=8))
    out = tmp_path / "r.parquet"
    interrupted_parts(load_config(cfg), out)
    chunks = sorted(parts_dir(out).glob("chunk-*.parquet"))
    _damage(chunks[1], how)
    # a rewritten chunk whose checksum was re-recorded must still be caught by its columns and ids
    if how in ("missing column", "wrong ids", "no point_id"):
        log = parts_dir(out) / CHUNK_LOG
        recs = [json.loads(line) for line in log.read_text().splitlines()]
        from suspsweep.files.storage import sha256_of

        for r in recs:
            if r["file"] == chunks[1].name:
                r["sha256"] = sha256_of(chunks[1])
        log.write_text("".join(json.dumps(r) + "\n" for r in recs))
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out), "--resume"])
    assert res.exit_code == 0, res.output
    assert f"{chunks[1]}: damaged chunk:" in res.output and "its 2 points are recomputed" in res.output
    assert "reused 4;" in res.output or "reused 6;" in res.output  # the 3 chunks less the damaged one
    assert out.read_bytes() == reference(tmp_path, cfg)


@pytest.mark.parametrize("content", ["[]", "{}", "not json", ""])
def test_a_garbage_manifest_is_one_line_exit_2(tmp_path, content):
    cfg = write_config(tmp_path, sweep_raw(n=6, duration=5))
    out = tmp_path / "r.parquet"
    interrupted_parts(load_config(cfg), out, 1)
    (parts_dir(out) / "manifest.json").write_text(content)
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out), "--resume"])
    assert res.exit_code == 2, res.output
    assert "manifest.json: not a suspsweep manifest" in res.output and len(res.output.strip().splitlines()) == 1


def test_a_torn_chunk_log_line_costs_only_that_chunk(tmp_path):
    cfg = write_config(tmp_path, sweep_raw(n=12, duration=8))
    out = tmp_path / "r.parquet"
    interrupted_parts(load_config(cfg), out)
    log = parts_dir(out) / CHUNK_LOG
    text = log.read_text()
    log.write_text(text[: len(text) - 20])  # the last line cut mid-way, as a kill while appending
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out), "--resume"])
    assert res.exit_code == 0, res.output
    assert "were not recorded; recomputed" in res.output
    assert out.read_bytes() == reference(tmp_path, cfg)


@pytest.mark.torture
@pytest.mark.parametrize("case", range(20))
def test_random_damage_never_reaches_the_results(tmp_path, case):
    rng = random.Random(1000 + case)
    cfg = write_config(tmp_path, sweep_raw(n=12, duration=6))
    out = tmp_path / "r.parquet"
    interrupted_parts(load_config(cfg), out, rng.randint(1, 5))
    chunks = sorted(parts_dir(out).glob("chunk-*.parquet"))
    for c in rng.sample(chunks, rng.randint(1, len(chunks))):
        _damage(c, rng.choice(["flipped byte", "missing column", "wrong ids", "no point_id", "not parquet"]))
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out), "--resume", "--quiet"])
    assert res.exit_code == 0, res.output
    assert out.read_bytes() == reference(tmp_path, cfg)


# --- full disk ---------------------------------------------------------------------------------------

@pytest.fixture
def small_tmpfs(tmp_path):
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if os.geteuid() != 0 or not sys.platform.startswith("linux"):
        pytest.skip("mounting a small tmpfs needs root on Linux")
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=160k", "tmpfs", str(mnt)], capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({res.stderr.strip()})")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_a_full_disk_keeps_the_chunks_and_resumes(tmp_path, small_tmpfs):
    cfg = write_config(tmp_path, sweep_raw(n=120, duration=3, chunk=1))
    out = small_tmpfs / "r.parquet"
    res = subprocess.run([SUSPSWEEP, "run", str(cfg), "--out", str(out), "--quiet"], capture_output=True, text=True)
    assert res.returncode == 1, res.stderr
    line = res.stderr.strip()
    assert line.startswith("suspsweep: error: no space left on device while writing ") and len(line.splitlines()) == 1
    assert f"the finished chunks are kept in {parts_dir(out)}, rerun with --resume" in line
    kept = list(parts_dir(out).glob("chunk-*.parquet"))
    assert kept and not out.exists()
    subprocess.run(["mount", "-o", "remount,size=20m", str(small_tmpfs)], check=True)
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out), "--resume", "--quiet"])
    assert res.exit_code == 0, res.output
    assert f"reused {len(kept)};" in res.output
    assert out.read_bytes() == reference(tmp_path, cfg)


def test_disk_full_while_writing_a_plot_is_exit_1_naming_the_file(tmp_path, monkeypatch):
    import errno

    import suspsweep.files.storage as storage
    from suspsweep.cli import main

    cfg = write_config(tmp_path, sweep_raw(n=2, duration=3))
    target = tmp_path / "ts.png"

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(storage.os, "replace", full)
    monkeypatch.setattr(sys, "argv", ["suspsweep", "simulate", str(cfg), "--plot", str(target)])
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code == 1
    assert not target.exists() and not list(tmp_path.glob(".ts.png.*"))


# --- nothing created when run refuses -------------------------------------------------------------

@pytest.mark.parametrize("edit, message", [
    (lambda raw: raw["simulation"].update(dt=0.09, duration=20),
     "simulation.dt = 0.09 s is too large for sa_force"),
    (lambda raw: raw["models"].append({"kind": "type2", "grid": {"fc_low": [5.0], "Dc_low": [0.3],
                                                                 "Dc_high": [0.2, 20.0]}}),
     "too large for type2"),
    (lambda raw: raw["execution"].update(backend="dask", scheduler="tcp://127.0.0.1:9"),
     "execution.scheduler: cannot reach"),
])
def test_errors_found_by_run_leave_nothing_behind(tmp_path, edit, message):
    raw = sweep_raw(n=4, duration=5)
    edit(raw)
    if raw["execution"].get("backend") == "dask":
        pytest.importorskip("dask.distributed")
    cfg = write_config(tmp_path, raw)
    out = tmp_path / "out" / "r.parquet"
    val = runner.invoke(app, ["validate", str(cfg)])
    if "dask" not in message and "scheduler" not in message:
        assert val.exit_code == 2 and message in val.output, val.output
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out)])
    assert res.exit_code == 2 and message in res.output, res.output
    assert not (tmp_path / "out").exists()  # not even the folder the run would have made
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out)])  # and the next plain run is not told of parts
    assert "interrupted run left parts" not in res.output


def test_determinism_survives_the_new_bookkeeping(tmp_path):
    """Results still do not depend on jobs or chunking (same bytes through the CLI)."""
    cfg = write_config(tmp_path, sweep_raw(n=10, duration=4))
    a, b = tmp_path / "a.parquet", tmp_path / "b.parquet"
    assert runner.invoke(app, ["run", str(cfg), "--out", str(a), "--quiet", "--jobs", "1"]).exit_code == 0
    assert runner.invoke(app, ["run", str(cfg), "--out", str(b), "--quiet", "--jobs", "2",
                               "--set", "execution.chunk_size=3"]).exit_code == 0
    pd.testing.assert_frame_equal(pd.read_parquet(a), pd.read_parquet(b), check_exact=True)
    assert run_sweep(load_config(cfg)).shape[0] == 10


# --- what a resume may reuse: the order of the grid axes ----------------------------------------

def test_a_kill_then_a_resume_with_the_grid_axes_swapped_is_refused(tmp_path):
    """Same values, axes in the other order: other point ids for the same settings. The resume is
    refused (exit 2, naming the axis order); the config that wrote the parts resumes to the same bytes."""
    raw = sweep_raw()
    raw["models"] = [{"kind": "standard", "grid": {"fc": {"start": 0.8, "stop": 1.5, "num": 8},
                                                   "Dc": {"start": 0.2, "stop": 0.6, "num": 5}}}]
    cfg = write_config(tmp_path, raw)
    raw["models"][0]["grid"] = dict(reversed(list(raw["models"][0]["grid"].items())))
    swapped = write_config(tmp_path, raw, "swapped.yaml")
    out = tmp_path / "r.parquet"
    proc = start(cfg, out)
    wait_for_chunks(proc, out, 3)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    res = runner.invoke(app, ["run", str(swapped), "--out", str(out), "--resume", "--quiet"])
    assert res.exit_code == 2 and "differs in axis_order.models[0]" in res.output, res.output
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out), "--resume", "--quiet"])
    assert res.exit_code == 0, res.output
    assert out.read_bytes() == reference(tmp_path, cfg)


# --- memory and time bombs: refused up front, within a memory limit --------------------------------

BOMBS = {
    "redfield_karnopp step_length 1e-9": ("road", {"kind": "redfield_karnopp", "iso_class": "B", "speed_kmh": 100,
                                                   "step_length": 1e-9}),
    "scenario step 1e-9": ("scenarios", {"vehicle.mc": {"start": 400, "stop": 600, "step": 1e-9}}),
    "scenario num 1e6": ("scenarios", {"vehicle.mc": {"start": 400, "stop": 600, "num": 1000000}}),
    "200^3 scenarios": ("scenarios", {k: {"start": 1.0, "stop": 2.0, "num": 200}
                                      for k in ("vehicle.mc", "vehicle.mw", "road.speed_kmh")}),
    "list-valued scenario axis": ("scenarios", {"models[0].bounds.Ba_ratio": [[0.0, 4.0], [0.5, 3.0]]}),
}


def _bomb(tmp_path, name):
    raw = sweep_raw(n=4, duration=5)
    key, value = BOMBS[name]
    raw[key] = value
    return write_config(tmp_path, raw)


def _refused_within_limits(args):
    import resource

    def limit():  # 1 GiB of address space: a bomb that allocates first dies here instead
        resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))

    res = subprocess.run(args, capture_output=True, text=True, timeout=60, preexec_fn=limit)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and lines[0].startswith("suspsweep: error: "), res.stderr
    return lines[0]


def test_a_scenario_bomb_is_refused_by_validate_within_a_memory_limit(tmp_path):
    assert "more than 1,000" in _refused_within_limits([SUSPSWEEP, "validate", str(_bomb(tmp_path, "200^3 scenarios"))])


@pytest.mark.torture
@pytest.mark.parametrize("name", list(BOMBS))
@pytest.mark.parametrize("command", ["validate", "run"])
def test_memory_and_time_bombs_are_refused_up_front(tmp_path, name, command):
    cfg = _bomb(tmp_path, name)
    extra = ["--out", str(tmp_path / "out" / "r.parquet")] if command == "run" else []
    _refused_within_limits([SUSPSWEEP, command, str(cfg), *extra])
    assert not (tmp_path / "out").exists()


# --- a signal near the end -----------------------------------------------------------------------

def signal_near_the_end(tmp_path: Path, sig: int, chunks_before: int) -> None:
    """A signal once ``chunks_before`` of the 20 chunks are done (up to the final rename): the run is
    either whole and says so, or resumable and says that; never both, never debris."""
    cfg = write_config(tmp_path, sweep_raw(duration=200))
    out = tmp_path / "r.parquet"
    proc = start(cfg, out)
    deadline = time.time() + 120
    while proc.poll() is None and time.time() < deadline and not out.exists() \
            and len(list(parts_dir(out).glob("chunk-*.parquet"))) < chunks_before:
        time.sleep(0.002)
    if proc.poll() is None:  # (with 20 chunks the run may be over already)
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    last = (err.strip().splitlines() or [""])[-1]
    assert proc.returncode in ({signal.SIGTERM: 143, signal.SIGINT: 130}[sig], 0), err
    assert "Traceback" not in err, err
    if out.exists():
        assert not parts_dir(out).exists(), "a complete output with its parts left beside it"
        assert "--resume" not in err and (proc.returncode == 0 or "complete" in last), err
    else:
        assert "continue with:" in last, err
        res = runner.invoke(app, ["run", str(cfg), "--out", str(out), "--resume", "--quiet"])
        assert res.exit_code == 0, res.output
    assert out.read_bytes() == reference(tmp_path, cfg)
    assert not parts_dir(out).exists() and not out.with_name(out.name + ".lock").exists()


def test_a_signal_at_the_last_chunk_leaves_a_whole_output_or_a_resumable_one(tmp_path):
    signal_near_the_end(tmp_path, signal.SIGTERM, 19)


@pytest.mark.torture
@pytest.mark.parametrize("case", range(8))
def test_signals_near_the_end_never_leave_parts_beside_a_complete_output(tmp_path, case):
    rng = random.Random(100 + case)
    signal_near_the_end(tmp_path, rng.choice([signal.SIGTERM, signal.SIGINT]), rng.randint(17, 20))


# --- issue-32 cases: refine batches damaged between kill and resume; threads runs that must stop ---

@pytest.mark.torture
@pytest.mark.parametrize("case", range(6))
def test_refine_resume_after_random_damage_equals_an_uninterrupted_refine(tmp_path, make_config, monkeypatch, case):
    """A refinement stopped at a random batch, a random kept batch damaged in a random way (its
    checksum forged or not): the resume recomputes it, says so, and gives the clean result."""
    from test_refine import OBJ, TYPE2, _damage_batch, _interrupted_refinement, _rerecord, _source

    from suspsweep.analysis.refine import refine

    rng = random.Random(case)
    cfg = make_config(models=[TYPE2], simulation={"method": "exact", "dt": 0.001, "duration": 10}, execution={"jobs": 1})
    src = _source(tmp_path, cfg)
    options = {"objectives": OBJ, "levels": 3, "tol": 0}
    clean = refine(src, **options)
    out = tmp_path / "rr.parquet"
    _interrupted_refinement(tmp_path, src, out, monkeypatch, rng.choice([2, 3]), **options)  # 3 levels: 3 batches
    pdir = tmp_path / "rr.parquet.parts"
    batch = rng.choice(sorted(pdir.glob("batch-*.parquet")))
    how = rng.choice(["halved metric", "unstable statuses", "shifted ids", "dropped column"])
    _damage_batch(batch, how)
    if how in ("shifted ids", "dropped column") and rng.random() < 0.5:
        _rerecord(pdir, batch)  # a forged checksum: only a structural check can catch these (values cannot be)
    said = []
    refine(src, out=out, resume=True, log=said.append, **options)
    pd.testing.assert_frame_equal(pd.read_parquet(out), clean.frame, check_exact=True)
    assert any("damaged batch" in m and str(batch) in m for m in said), said


@pytest.mark.torture
@pytest.mark.parametrize("case", range(4))
def test_a_threads_run_stops_within_seconds_of_a_signal_at_a_random_moment(tmp_path, case):
    """SIGINT or SIGTERM at a random moment of a threads run whose chunks hold long kernels: the
    process ends within 10 s with 130/143 and the resume line, and the resume gives the same bytes."""
    rng = random.Random(case)
    raw = sweep_raw(n=40, duration=10000, jobs=2, chunk=20)  # about 2 s of kernel per chunk
    raw["execution"]["backend"] = "threads"
    cfg = write_config(tmp_path, raw)
    out = tmp_path / "r.parquet"
    proc = start(cfg, out)
    wait_for_chunks(proc, out, 0)
    time.sleep(rng.uniform(0.0, 1.5))
    sig = rng.choice([signal.SIGINT, signal.SIGTERM])
    proc.send_signal(sig)
    t0 = time.time()
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert time.time() - t0 < 10, err
    if proc.returncode == 0:  # finished before the signal
        return
    assert proc.returncode == 128 + sig, err
    assert "continue with: " in err.strip().splitlines()[-1] or "complete" in err.strip().splitlines()[-1], err
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out), "--resume", "--quiet"])
    assert res.exit_code == 0, res.output
    assert out.read_bytes() == reference(tmp_path, cfg)
