"""A real dask cluster: `dask scheduler` and two `dask worker` processes started here on 127.0.0.1
(not a LocalCluster), reached through ``execution.scheduler: tcp://HOST:PORT``."""
import os
import pickle
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from suspsweep import load_config
from suspsweep.engine.sweep import run_sweep, run_sweep_detailed

pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parents[1]
DASK = str(Path(sys.executable).with_name("dask"))
pytestmark = pytest.mark.usefixtures("no_workers_left_behind")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``tcp://127.0.0.1:PORT`` of a scheduler with two single-threaded workers, torn down after the module."""
    from distributed import Client

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = tmp_path_factory.mktemp("dask")
    files = [open(logs / name, "w") for name in ("scheduler.log", "worker0.log", "worker1.log")]
    commands = [[DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard", "--no-show"]]
    commands += [[DASK, "worker", address, "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1", "--name", f"w{i}"]
                 for i in range(2)]
    procs = []
    try:
        for argv, log in zip(commands, files):  # own sessions: the teardown signals each whole process group
            procs.append(subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
        deadline = time.monotonic() + 120
        while True:
            try:
                with Client(address, timeout="5s") as client:
                    client.wait_for_workers(2, timeout=max(1, deadline - time.monotonic()))
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline or any(p.poll() is not None for p in procs):
                    raise RuntimeError("the dask cluster did not start: " + " | ".join(  # noqa: B904 (the logs say why)
                        (logs / f).read_text()[-300:] for f in ("scheduler.log", "worker0.log", "worker1.log")))
                time.sleep(0.5)
        yield address
    finally:
        for p in reversed(procs):
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)
        for log in files:
            log.close()


@pytest.mark.parametrize("method", ["rk4", "exact"])
def test_a_config_pointed_at_a_running_cluster_gives_the_threads_numbers(cluster, tmp_path, method):
    """The same config with ``execution.scheduler`` set runs its chunks on the cluster's two workers,
    writes its file through the usual parts, and the file equals the threads backend's bit for bit
    (RK4 on a real road, and the exact path)."""
    sets = ["simulation.duration=3", "simulation.t_settle=1", f"simulation.method={method}",
            "execution.chunk_size=4"]
    threads = run_sweep(load_config(ROOT / "configs" / "quick.yaml", sets + ["execution.backend=threads"]), jobs=2)
    cfg = load_config(ROOT / "configs" / "quick.yaml",
                      sets + ["execution.backend=dask", f"execution.scheduler={cluster}"])
    out = tmp_path / "r.parquet"
    res = run_sweep_detailed(cfg, out=out, jobs=2)
    assert res.computed == 25 and not (tmp_path / "r.parquet.parts").exists()
    pd.testing.assert_frame_equal(pd.read_parquet(out), threads, check_exact=True)

    from distributed import Client

    with Client(cluster, timeout="10s") as client:  # both workers computed chunks
        counts = client.run(lambda dask_worker: dask_worker.state.executed_count)
    assert len(counts) == 2 and all(v > 0 for v in counts.values())


def test_what_travels_per_task_is_an_id_range_not_the_points(tmp_path):
    """A chunk goes to a worker as its id range (a few hundred bytes whatever its size); the road and
    the grid go once, in the context every chunk's task depends on."""
    from suspsweep.engine.points import preflight
    from suspsweep.engine.worker import ChunkSpec, make_context

    cfg = load_config(ROOT / "configs" / "paper_fig4.yaml")
    pre = preflight(cfg)
    spec = ChunkSpec(0, 4096, None, pre.flags[:4096])
    small = ChunkSpec(0, 64, None, pre.flags[:64])
    per_task = len(pickle.dumps(spec))
    assert len(pickle.dumps(small)) < 400 and per_task < 4096 + 400  # a byte per point: its stability flag
    exact = ChunkSpec(0, 10**6)
    assert len(pickle.dumps(exact)) < 300
    ctx = make_context("rk4", cfg.vehicle_obj, cfg.simulation.t_settle, None, pre.road, (), 0, pre.grid)
    assert len(pickle.dumps(ctx)) > 100 * per_task  # the road: 105 000 steps
