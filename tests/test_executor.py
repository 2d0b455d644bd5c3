"""The executor (engine/executor.py): chunk sizes, in-process or on workers, a failing chunk, bounded
waits, lost workers and signals."""
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from suspsweep import load_config
from suspsweep.engine.parts import parts_dir
from suspsweep.engine.sweep import run_sweep
from suspsweep.engine.worker import chunk_first

from conftest import SMALL_MODELS, interruptible, write_config

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


runner = CliRunner()
SUSPSWEEP = str(Path(sys.executable).with_name("suspsweep"))
pytestmark = pytest.mark.usefixtures("no_workers_left_behind")


def test_a_failing_chunk_on_a_thread_stops_the_sweep_with_its_error(tmp_path, small_cfg, monkeypatch):
    """An error raised in a chunk on a worker thread reaches the caller; no results file appears."""
    from suspsweep.engine import executor

    real = executor.run_chunk

    def third_fails(ctx, chunk):
        if chunk_first(chunk) == 4:
            raise RuntimeError("chunk 4 failed")
        return real(ctx, chunk)

    monkeypatch.setattr(executor, "run_chunk", third_fails)
    out = tmp_path / "r.parquet"
    with pytest.raises(RuntimeError, match="chunk 4 failed"):
        run_sweep(small_cfg(execution={"jobs": 2, "chunk_size": 2}), out=out)
    assert not out.exists()


def test_chunk_size_follows_the_sweep_size_and_road_length(small_cfg):
    """About 0.25 s of estimated work per chunk, at least eight chunks per worker, never under 64
    points; a chunk_size in the config wins."""
    from suspsweep.engine.executor import chunk_size_for

    fig4 = small_cfg(simulation={"dt": 0.001, "duration": 105, "t_settle": 5}, execution={"jobs": 2})
    assert chunk_size_for(fig4, 3906, 2) == 238                         # 0.25 s of 105 000-step points
    assert chunk_size_for(fig4, 2400, 2) == 150                         # balance: 16 chunks
    short = small_cfg(simulation={"dt": 0.001, "duration": 10, "t_settle": 1}, execution={"jobs": 2})
    assert chunk_size_for(short, 10**5, 2) == 2500                      # 0.25 s of 10^4-step points
    assert chunk_size_for(short, 100, 2) == 1000                        # at least 0.1 s of work: one chunk
    assert chunk_size_for(short, 3000, 2) == 1000                       # 0.3 s: three chunks, not 16
    long = small_cfg(simulation={"dt": 0.001, "duration": 1000, "t_settle": 1}, execution={"jobs": 2})
    assert chunk_size_for(long, 100, 2) == 64                           # 10 ms a point: never under 64
    exact = small_cfg(models=SMALL_MODELS[:2], simulation={"method": "exact", "dt": 0.001, "duration": 10},
                      execution={"jobs": 2})
    assert chunk_size_for(exact, 10**6, 2) == 16667                      # 0.25 s of 15 us points
    assert chunk_size_for(small_cfg(execution={"jobs": 2, "chunk_size": 7}), 10**6, 2) == 7


def test_a_small_sweep_runs_in_this_process_and_a_large_one_on_workers(small_cfg):
    from suspsweep.engine.executor import Executor

    assert Executor(small_cfg(execution={"jobs": 2}), None, 15).in_process        # ~0.1 s of work
    big = small_cfg(simulation={"dt": 0.001, "duration": 105, "t_settle": 5}, execution={"jobs": 2})
    assert not Executor(big, None, 3906).in_process
    assert Executor(big, 1, 3906).in_process
    # 0.4 s of work in 5 chunks: two threads pay, two loky processes (a second to start) do not
    assert not Executor(big, None, 400).in_process
    assert Executor(big, None, 200).in_process                                    # 0.2 s: below the fan-out threshold
    loky = small_cfg(simulation={"dt": 0.001, "duration": 105, "t_settle": 5}, execution={"jobs": 2, "backend": "loky"})
    assert Executor(loky, None, 400).in_process and not Executor(loky, None, 3906).in_process
    assert Executor(big, None, 50).in_process                                     # 0.05 s of work
    # on one thread, a job's chunks: two jobs asked for must not mean twice the part files
    from suspsweep.engine.executor import chunk_size_for

    exact = small_cfg(models=SMALL_MODELS[:2], simulation={"method": "exact", "dt": 0.001, "duration": 6},
                      execution={"jobs": 2})
    one_thread = Executor(exact, None, 1500)
    assert one_thread.in_process and one_thread.chunk_size == chunk_size_for(exact, 1500, 1)


# --- the executor: bounded waits, lost workers, signals ------------------------------------------

class _HungPool:
    """A pool whose futures never finish and whose health check says why."""

    _max_workers = 2
    _processes: dict = {}
    _threads: tuple = ()

    def __init__(self):
        self.submitted = 0

    def submit(self, fn, *args):
        from concurrent.futures import Future

        self.submitted += 1
        return Future()

    def shutdown(self, *args, **kwargs):
        pass


@pytest.mark.parametrize("backend", ["threads", "loky"])
def test_a_pool_that_stops_delivering_is_replaced_and_the_sweep_completes(small_cfg, monkeypatch, backend):
    """A pool that never returns its chunks (manager thread gone, threads gone) is noticed within
    STUCK_SECONDS, its chunks go to a fresh pool, and the numbers are those of one job."""
    from suspsweep.engine import executor

    one = run_sweep(small_cfg())
    hung = _HungPool()
    monkeypatch.setattr(executor, "STUCK_SECONDS", 0.5)
    if backend == "loky":
        real_pool, real_trouble = executor.loky_pool, executor.loky_trouble
        pools = iter([hung])
        monkeypatch.setattr(executor, "loky_pool", lambda n: next(pools, None) or real_pool(n))
        monkeypatch.setattr(executor, "loky_trouble", lambda p: "its manager thread stopped" if p is hung else real_trouble(p))
    else:
        real_threads = executor.Executor._thread_pool
        pools = iter([hung])
        monkeypatch.setattr(executor.Executor, "_thread_pool", lambda self: next(pools, None) or real_threads(self))
    other = run_sweep(small_cfg(execution={"jobs": 2, "chunk_size": 2, "backend": backend}))
    assert hung.submitted > 0
    pd.testing.assert_frame_equal(one, other, check_exact=True)


def _loky_workers(pid: int) -> list[int]:
    """PIDs of the loky worker processes under ``pid`` (not its resource tracker)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = [int(k) for k in (task / "children").read_text().split()]
            except OSError:
                continue
            todo += kids
            for k in kids:
                try:
                    if b"popen_loky_posix" in Path(f"/proc/{k}/cmdline").read_bytes():
                        out.append(k)
                except OSError:
                    pass
    return out


def _busy_loky_worker(pid: int) -> int | None:
    """A loky worker of ``pid`` that is computing a chunk now (its marker file exists)."""
    for w in _loky_workers(pid):
        if list(Path(tempfile.gettempdir()).glob(f"suspsweep-*/running-{w}")):
            return w
    return None


def _loky_run(tmp_path, base_raw, name="r.parquet"):
    base_raw["models"] = [{"kind": "sa_force", "grid": {"Ba_ratio": {"start": 0.0, "stop": 4.0, "num": 24}}}]
    base_raw["simulation"] = {"dt": 0.001, "duration": 400, "t_settle": 1}
    base_raw["execution"] = {"jobs": 2, "chunk_size": 2, "backend": "loky"}
    p = write_config(tmp_path, base_raw, name="sweep.yaml")
    out = tmp_path / name
    proc = subprocess.Popen(interruptible([SUSPSWEEP, "run", str(p), "--out", str(out)]), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    return p, out, proc


def _wait_for(proc, what, timeout=120.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        got = what()
        if got:
            return got
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.01)
    raise AssertionError("timed out")


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc to find the workers")
def test_a_sigkilled_loky_worker_costs_a_retry_not_the_run(tmp_path, base_raw):
    """SIGKILL one loky worker while it computes a chunk: its chunks run again on a fresh pool,
    the run ends 0 and its numbers are those of one job."""
    p, out, proc = _loky_run(tmp_path, base_raw)
    _wait_for(proc, lambda: len(list(parts_dir(out).glob("chunk-*.parquet"))) >= 2)
    victim = _wait_for(proc, lambda: _busy_loky_worker(proc.pid))
    os.kill(victim, signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    one = run_sweep(load_config(p, ["execution.jobs=1", "execution.backend=threads"]))
    pd.testing.assert_frame_equal(pd.read_parquet(out), one, check_exact=True)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc to find the workers")
def test_a_chunk_whose_worker_dies_twice_stops_with_one_line_that_resumes(tmp_path, base_raw):
    """Every worker SIGKILLed while it computes: a chunk lost twice stops the run, exit 1, with one
    line naming the worker, the signal and the chunk, the points kept and the --resume command."""
    p, out, proc = _loky_run(tmp_path, base_raw)
    _wait_for(proc, lambda: len(list(parts_dir(out).glob("chunk-*.parquet"))) >= 2)
    deadline = time.time() + 120
    while proc.poll() is None and time.time() < deadline:
        victim = _busy_loky_worker(proc.pid)
        if victim:
            os.kill(victim, signal.SIGKILL)
        time.sleep(0.01)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    lines = err.strip().splitlines()
    m = re.match(r"suspsweep: error: worker process (\d+) died \(signal 9\) while computing chunk (\d+) \(points \d+-\d+\); "
                 r"(\d+) of 24 points are kept in (.+); continue with: (.+ --resume .+)$", lines[-1])
    assert m, err
    assert "Traceback" not in err and "TerminatedWorkerError" not in err
    assert m.group(4) == str(parts_dir(out)) and "--jobs" not in m.group(5)
    res = subprocess.run([SUSPSWEEP] + m.group(5).split()[1:], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert f"reused {m.group(3)};" in res.stdout


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc to find the workers")
def test_a_stopped_loky_worker_stalls_the_run_into_one_line_that_resumes(tmp_path, base_raw):
    """A worker that is alive but never returns (SIGSTOP): once no chunk has finished for
    execution.stall_timeout seconds the run stops, exit 1, with one line naming the stuck chunk and
    the worker's PID (or its candidates), the points kept and the --resume command, which then completes."""
    base_raw["models"] = [{"kind": "sa_force", "grid": {"Ba_ratio": {"start": 0.0, "stop": 4.0, "num": 12}}}]
    base_raw["simulation"] = {"dt": 0.001, "duration": 100, "t_settle": 1}
    base_raw["execution"] = {"jobs": 2, "chunk_size": 2, "backend": "loky", "stall_timeout": 8}
    p = write_config(tmp_path, base_raw, name="sweep.yaml")
    out = tmp_path / "r.parquet"
    proc = subprocess.Popen(interruptible([SUSPSWEEP, "run", str(p), "--out", str(out)]), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    stopped = []
    try:
        _wait_for(proc, lambda: len(list(parts_dir(out).glob("chunk-*.parquet"))) >= 1)
        for w in _loky_workers(proc.pid):  # both: whichever holds a chunk never returns it
            os.kill(w, signal.SIGSTOP)
            stopped.append(w)
        _, err = proc.communicate(timeout=120)
    finally:
        for w in stopped:
            for sig in (signal.SIGCONT, signal.SIGKILL):
                try:
                    os.kill(w, sig)
                except OSError:  # already killed by the run
                    pass
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, err
    assert "Traceback" not in err, err
    m = re.match(r"suspsweep: error: no chunk finished for (\d+) s \(execution.stall_timeout\): chunk (\d+) "
                 r"\(points \d+-\d+\) on (?:worker process|one of worker processes) ([\d, ]+) is stuck; (\d+) of 12 "
                 r"points are kept in (.+); continue with: (.+ --resume .+)$", err.strip().splitlines()[-1])
    assert m, err
    # the worker that holds the chunk, or (stopped before it marked the chunk as its own) the candidates
    assert int(m.group(1)) >= 8 and {int(w) for w in m.group(3).split(", ")} <= set(stopped)
    assert m.group(5) == str(parts_dir(out))
    res = subprocess.run([SUSPSWEEP] + m.group(6).split()[1:], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert f"reused {m.group(4)};" in res.stdout


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc to find the workers")
def test_a_sigkilled_dask_worker_costs_a_retry_not_the_run(tmp_path, base_raw):
    """SIGKILL one worker process of the local dask cluster mid-run: its nanny starts a new one, the
    scheduler runs the lost chunk again, the run ends 0 with the numbers of one job."""
    pytest.importorskip("dask.distributed")
    base_raw["models"] = [{"kind": "sa_force", "grid": {"Ba_ratio": {"start": 0.0, "stop": 4.0, "num": 24}}}]
    base_raw["simulation"] = {"dt": 0.001, "duration": 400, "t_settle": 1}
    base_raw["execution"] = {"jobs": 2, "chunk_size": 2, "backend": "dask"}
    p = write_config(tmp_path, base_raw, name="sweep.yaml")
    out = tmp_path / "r.parquet"
    proc = subprocess.Popen(interruptible([SUSPSWEEP, "run", str(p), "--out", str(out)]), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    _wait_for(proc, lambda: len(list(parts_dir(out).glob("chunk-*.parquet"))) >= 2)

    def dask_worker():
        kids = [k for task in Path(f"/proc/{proc.pid}/task").glob("*") for k in (task / "children").read_text().split()]
        for k in kids:  # the nannies (threads of the parent) start the workers
            try:
                if b"spawn_main" in Path(f"/proc/{k}/cmdline").read_bytes():
                    return int(k)
            except OSError:
                pass
        return None

    os.kill(_wait_for(proc, dask_worker), signal.SIGKILL)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    one = run_sweep(load_config(p, ["execution.jobs=1", "execution.backend=threads"]))
    pd.testing.assert_frame_equal(pd.read_parquet(out), one, check_exact=True)


@pytest.mark.parametrize("backend, sig, code, word", [("loky", signal.SIGTERM, 143, "terminated"),
                                                      ("loky", signal.SIGINT, 130, "interrupted"),
                                                      ("threads", signal.SIGTERM, 143, "terminated")])
def test_a_signal_to_a_two_job_run_prints_the_resume_line_and_no_traceback(tmp_path, base_raw, backend, sig, code, word):
    """SIGTERM/SIGINT to `run --jobs 2` (loky or threads) once chunks are done: exit 143/130, no
    traceback (KeyError, KeyboardInterrupt) and, last, the resume line, which keeps --jobs."""
    base_raw["models"] = [{"kind": "sa_force", "grid": {"Ba_ratio": {"start": 0.0, "stop": 4.0, "num": 40}}}]
    base_raw["simulation"] = {"dt": 0.001, "duration": 400, "t_settle": 1}
    base_raw["execution"] = {"chunk_size": 2, "backend": backend}
    p = write_config(tmp_path, base_raw, name="sweep.yaml")
    out = tmp_path / "r.parquet"
    proc = subprocess.Popen(interruptible([SUSPSWEEP, "run", str(p), "--out", str(out), "--jobs", "2"]),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(proc, lambda: len(list(parts_dir(out).glob("chunk-*.parquet"))) >= 3)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "Traceback" not in err and "Error" not in err, err
    m = re.match(rf"suspsweep: {word}: (\d+) of 40 points are kept in (.+); continue with: (.+)$", err.strip().splitlines()[-1])
    assert m and m.group(3) == f"suspsweep run {p} --resume --out {out} --jobs 2", err


def test_an_interrupted_threads_run_ends_without_waiting_for_its_chunks(tmp_path, base_raw):
    """SIGTERM to a threads run whose two chunks each hold tens of seconds of work: the process ends
    within seconds (exit 143, the resume line), long before a chunk could finish."""
    base_raw["models"] = [{"kind": "standard", "grid": {"fc": {"start": 0.8, "stop": 1.6, "num": 40},
                                                       "Dc": {"start": 0.1, "stop": 0.6, "num": 50}}}]
    base_raw["simulation"] = {"dt": 0.001, "duration": 1000, "t_settle": 1}
    base_raw["execution"] = {"jobs": 2, "chunk_size": 1000, "backend": "threads"}  # ~10 s of kernel per chunk at best
    p = write_config(tmp_path, base_raw, name="sweep.yaml")
    out = tmp_path / "r.parquet"
    proc = subprocess.Popen(interruptible([SUSPSWEEP, "run", str(p), "--out", str(out)]), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    header = proc.stderr.readline()  # said once the sweep is set up, as its chunks go out
    assert header.startswith("sweep: 2000 points"), header
    time.sleep(0.5)  # let both threads enter their kernels
    proc.send_signal(signal.SIGTERM)
    t0 = time.time()
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()  # a failed test leaves no process computing
        raise
    waited = time.time() - t0
    assert proc.returncode == 143, err
    assert "0 of 2000 points are kept" in err.splitlines()[-1], err
    assert waited < 5, f"the process waited {waited:.1f} s for its chunks"


@pytest.mark.parametrize("execution, said", [({"jobs": 2}, "1 job (in process: too little work for 2)"),
                                              ({"jobs": 2, "chunk_size": 4}, "2 jobs")])
def test_the_run_header_says_the_jobs_the_sweep_used(tmp_path, base_raw, monkeypatch, execution, said):
    """Two jobs asked for: a small sweep runs in process and its header says one job; with chunks
    fixed it fans out on two threads and says two (one decision, :func:`worker_plan`)."""
    from suspsweep.cli import app
    from suspsweep.engine import sweep

    used = []
    real = sweep.run_sweep_detailed
    monkeypatch.setattr(sweep, "run_sweep_detailed", lambda *a, **kw: used.append(real(*a, **kw)) or used[-1])
    base_raw.update(models=SMALL_MODELS, execution=execution,
                    simulation={"dt": 0.001, "duration": 6, "t_settle": 1})
    res = runner.invoke(app, ["run", str(write_config(tmp_path, base_raw)), "--out", str(tmp_path / "o.parquet")])
    assert res.exit_code == 0, res.output
    header = re.search(r"rk4, (\d+) jobs?(.*?) -> ", res.output)
    assert header and header.group(0) == f"rk4, {said} -> "
    plan = used[0].plan
    assert int(header.group(1)) == plan.n_workers and plan.in_process == (plan.n_workers == 1)


def test_killing_a_loky_pool_with_queued_chunks_leaves_its_manager_thread_no_traceback():
    """loky forgets queued work items on shutdown(kill_workers=True) but not their ids; its manager
    thread then died on a KeyError with a traceback after a run's stop line (a Ctrl-C on a busy
    machine). kill_pool drops the ids first; without it this loop caught the KeyError 2 times in 10."""
    import threading

    from joblib.externals.loky import ProcessPoolExecutor

    from suspsweep.engine.executor import kill_pool

    caught, before = [], threading.excepthook
    threading.excepthook = lambda args: caught.append(args.exc_type.__name__)
    try:
        for trial in range(10):
            pool = ProcessPoolExecutor(max_workers=2)
            for k in range(400):
                pool.submit(time.sleep, 0.02 * (k % 7))
            time.sleep(0.1 + 0.05 * trial)  # some running, many queued
            assert pool._work_ids.qsize() > 0  # the private queue kill_pool drains is there, and holds ids
            kill_pool(pool)
            if pool._executor_manager_thread is not None:
                pool._executor_manager_thread.join(10)
    finally:
        threading.excepthook = before
    assert caught == []
