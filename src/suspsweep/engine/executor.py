"""Executors: fan chunks of points out over threads, loky processes or dask, with bounded waits, health checks and held signals."""
from __future__ import annotations

import os
import signal
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Callable, Mapping

import numpy as np

from suspsweep.config import StudyConfig
from suspsweep.errors import SweepError
from suspsweep.engine.worker import (ChunkContext, chunk_first, chunk_ids, run_chunk, run_chunk_marked,
                                     share_road, warm_up)
from suspsweep.errors import EnvironmentFailure
from suspsweep.errors import WorkerLost


#: rough cost of one point [s] (RK4: per step), for sizing chunks and deciding whether workers pay
#: (measured values: docs/performance.md, "Executor")
COST_RK4_STEP = 10e-9
COST_EXACT_POINT = 15e-6
#: below this much estimated work [s] a sweep runs in this process: starting workers (imports,
#: numba cache) costs about a second, so two jobs cannot beat one on less
MIN_PARALLEL_WORK = 3.0
#: below this much estimated work [s] a threads sweep stays on one thread: it has few chunks of at
#: least :data:`MIN_CHUNK_SECONDS`, and each chunk's glue holds the GIL for about a millisecond
#: (where two threads start to pay: docs/performance.md, "Executor")
MIN_THREAD_WORK = 0.3
CHUNK_SECONDS = 0.25  # target work per chunk [s]: often enough to show progress, balance the workers and lose little on a kill
#: least work per chunk [s]: each chunk also costs its part file and glue (docs/performance.md)
MIN_CHUNK_SECONDS = 0.1


def sweep_work(cfg: StudyConfig, n_points: int) -> float:
    """Estimated single-core work of ``n_points`` points of ``cfg`` [s]."""
    if cfg.simulation.method == "exact":
        return n_points * COST_EXACT_POINT
    return (n_points * cfg.simulation.road_replicates * round(cfg.simulation.duration / cfg.simulation.dt)
            * COST_RK4_STEP)


def chunk_size_for(cfg: StudyConfig, n_points: int, n_workers: int) -> int:
    """Points per chunk: ``execution.chunk_size`` if the config gives it, else about
    :data:`CHUNK_SECONDS` of work and at least eight chunks per worker (load balance), but no
    less than :data:`MIN_CHUNK_SECONDS` of work (a chunk's own cost) and never fewer than 64
    points (one whole tile of the lane kernel, :data:`suspsweep.physics.kernel.LANE_TILE`)."""
    if cfg.execution.chunk_size is not None:
        return cfg.execution.chunk_size
    per_point = sweep_work(cfg, 1)
    by_time = max(1, round(CHUNK_SECONDS / per_point))
    by_balance = max(1, -(-n_points // (8 * max(n_workers, 1))), round(MIN_CHUNK_SECONDS / per_point))
    return max(64, min(by_time, by_balance))


def runs_in_process(cfg: StudyConfig, n_workers: int, n_points: int) -> bool:
    """Whether a local sweep of ``n_points`` runs on this process's own thread although
    ``n_workers`` are asked for: one worker, one chunk, or, unless the config fixes the chunk size,
    less estimated work than pays for the fan-out (:data:`MIN_THREAD_WORK` on threads,
    :data:`MIN_PARALLEL_WORK` on loky, whose worker processes cost about a second to start)."""
    backend = cfg.execution.backend
    if backend == "dask":
        return False
    n_chunks = -(-n_points // chunk_size_for(cfg, n_points, n_workers))
    if n_workers == 1 or n_chunks <= 1:
        return True
    least = MIN_THREAD_WORK if backend == "threads" else MIN_PARALLEL_WORK
    return sweep_work(cfg, n_points) < least and cfg.execution.chunk_size is None


@dataclass(frozen=True)
class WorkerPlan:
    """How a sweep of a config and a point count is computed: what the run header says and what
    :class:`Executor` does, decided once by :func:`worker_plan`."""

    n_workers: int  #: workers computing chunks at once (1 when in process)
    asked: int  #: ``jobs``, else ``execution.jobs``, else all cores
    backend: str  #: ``execution.backend``
    in_process: bool  #: on this process's own thread, no pool
    chunk_size: int  #: points per chunk


def worker_plan(cfg: StudyConfig, jobs: int | None, n_points: int) -> WorkerPlan:
    """The effective workers of a sweep of ``n_points`` points of ``cfg``: ``jobs``, else
    ``execution.jobs``, else all cores; one when the sweep runs in process
    (:func:`runs_in_process`), and never more than there are chunks."""
    asked = jobs or cfg.execution.jobs or os.cpu_count() or 1
    in_process = runs_in_process(cfg, asked, n_points)
    # on one thread there is nothing to balance: the chunks of one job, not of n (fewer part files)
    size = chunk_size_for(cfg, n_points, 1 if in_process else asked)
    n_chunks = -(-n_points // size)
    n_workers = 1 if in_process else min(asked, max(n_chunks, 1))
    return WorkerPlan(n_workers, asked, cfg.execution.backend, in_process, size)


def chunks(points: Mapping[str, np.ndarray], size: int) -> list[dict[str, np.ndarray]]:
    """Point columns cut into chunks of ``size`` rows (views, not copies)."""
    n = len(points["point_id"])
    return [{c: v[i:i + size] for c, v in points.items()} for i in range(0, n, size)]


#: longest single wait on workers [s]: between two waits a held signal is acted on and the pool's health checked
POLL_SECONDS = 0.25
#: a pool this long [s] without its manager thread, or with a dead worker that loky has not noticed, is broken
STUCK_SECONDS = 3.0
#: fresh pools one run may start after losing workers; a chunk lost twice stops the run before that
MAX_FRESH_POOLS = 3
#: a dask cluster this long [s] without a worker cannot finish the run
DASK_NO_WORKER_SECONDS = 30.0
#: default stall limit [s] (``execution.stall_timeout``): no chunk finished for the larger of this and
#: STALL_FACTOR x the longest wait for one so far; STALL_FIRST_SECONDS before the first (it may compile)
STALL_SECONDS = 600.0
STALL_FACTOR = 50.0
STALL_FIRST_SECONDS = 1800.0


class _StallWatch:
    """When no chunk has finished for too long although every worker is alive (a SIGSTOPped worker,
    a kernel that never returns): ``execution.stall_timeout`` seconds, or by default a limit that a
    busy machine does not reach (:data:`STALL_SECONDS`, :data:`STALL_FACTOR`); before the first chunk
    of a pool has finished, at least :data:`STALL_FIRST_SECONDS`."""

    def __init__(self, timeout: float | None):
        self.timeout = timeout
        self.last = time.monotonic()
        self.longest: float | None = None  # the longest wait for a chunk so far [s]

    def finished(self) -> None:
        now = time.monotonic()
        self.longest = max(self.longest or 0.0, now - self.last)
        self.last = now

    def limit(self) -> float:
        if self.longest is None:  # the first chunk may compile the kernels: minutes on a busy machine
            return max(self.timeout or 0.0, STALL_FIRST_SECONDS)
        if self.timeout is not None:
            return self.timeout
        return max(STALL_SECONDS, STALL_FACTOR * self.longest)

    def stalled(self) -> float | None:
        """Seconds without a finished chunk, once past the limit; else None."""
        waited = time.monotonic() - self.last
        return waited if waited >= self.limit() else None


class HeldSignals:
    """SIGINT and SIGTERM held while workers run, then acted on at a safe point (:meth:`check`):
    between two bounded waits, never inside loky's bookkeeping or between a part file and its
    log line. Acting means calling the handler that was installed before (Ctrl-C's
    KeyboardInterrupt, the command line's SIGTERM handler), or the default action."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.old: dict[int, object] = {}
        self.held: tuple | None = None

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                old = signal.getsignal(sig)
                if old in (signal.SIG_IGN, None):  # ignored stays ignored; None: set outside Python
                    continue
                self.old[sig] = old
                signal.signal(sig, self._hold)
        return self

    def _hold(self, signum, frame):
        if self.held is None:
            self.held = (signum, frame)

    def restore(self) -> None:
        for sig, old in self.old.items():
            signal.signal(sig, old)
        self.old = {}

    def check(self) -> None:
        """Act now on a signal held since the last check."""
        if self.held is None:
            return
        old = dict(self.old)
        self.restore()
        (signum, frame), self.held = self.held, None
        handler = old.get(signum, signal.SIG_DFL)
        if callable(handler):
            handler(signum, frame)
        else:  # the default action: Python's SIGINT raises, SIGTERM ends the process
            signal.raise_signal(signum)

    def __exit__(self, exc_type, *exc):
        if exc_type is None:
            self.check()
        self.restore()
        return False


_LOKY: dict = {"pool": None}  # this process's loky pool, reused by the next sweep while it is healthy


def loky_trouble(pool) -> str | None:
    """Why a loky pool cannot finish its work (broken, shut down, its manager thread gone, a worker
    dead), or None."""
    if pool._flags.broken is not None:
        return "broken"
    if pool._flags.shutdown:
        return "shut down"
    thread = pool._executor_manager_thread
    if thread is not None and not thread.is_alive():
        return "its manager thread stopped"
    dead = [pid for pid, p in list(pool._processes.items()) if p.exitcode is not None]
    return f"worker process {dead[0]} died" if dead else None


#: a ``-W`` filter for loky's child processes: its resource tracker's leaked-semaphore warnings
_TRACKER_QUIET = "ignore:resource_tracker:UserWarning"


def loky_pool(n_workers: int):
    """A healthy loky pool of ``n_workers`` processes: the last one when it is, else a new one
    (a pool in doubt is killed, never waited for)."""
    from joblib.externals.loky import ProcessPoolExecutor

    from suspsweep.engine.worker import watch_parent

    pool = _LOKY["pool"]
    if pool is not None and (pool._max_workers != n_workers or loky_trouble(pool)):
        kill_pool(pool)
        pool = None
    if pool is None:
        # loky's resource tracker outlives this process and warns about the semaphores of a worker
        # killed in a stop, after the stop's one line; it unlinks them anyway. The tracker is started
        # with this interpreter's -W flags (multiprocessing passes sys.warnoptions on); the workers
        # are not (loky builds their command line), and this process's own filters are unchanged
        if _TRACKER_QUIET not in sys.warnoptions:
            sys.warnoptions.append(_TRACKER_QUIET)
        # idle workers exit after 10 s (as joblib's reusable pool does)
        pool = ProcessPoolExecutor(max_workers=n_workers, timeout=10, initializer=watch_parent, initargs=(os.getpid(),))
        _LOKY["pool"] = pool
    return pool


#: how long [s] the workers of a pool killed after a loss may take to be reaped, all together
REAP_SECONDS = 10.0


def kill_pool(pool) -> None:
    """Stop a loky pool now, its queued chunks dropped. loky's own ``shutdown(kill_workers=True)``
    forgets the queued work items but not their ids, and its manager thread then dies on a
    ``KeyError`` with a traceback on stderr (seen after a Ctrl-C on a busy machine): the ids go
    first. Every submit and kill of this module runs on the thread that runs the sweep, so none
    lands between the two."""
    import queue

    ids = getattr(pool, "_work_ids", None)
    if ids is not None:
        try:
            while True:
                ids.get_nowait()
        except queue.Empty:
            pass
    pool.shutdown(wait=False, kill_workers=True)


def shutdown_workers() -> None:
    """Stop this process's loky workers now (a test's clean-up; the next sweep starts new ones)."""
    pool, _LOKY["pool"] = _LOKY["pool"], None
    if pool is not None:
        kill_pool(pool)


def _died(exitcode: int | None) -> str:
    if exitcode is None:
        return "stopped responding"
    return f"died (signal {-exitcode})" if exitcode < 0 else f"died (exit code {exitcode})"


def _points_of(chunk) -> str:
    ids = chunk_ids(chunk)
    return f"points {int(ids[0])}-{int(ids[-1])}" if len(ids) > 1 else f"point {int(ids[0])}"


class Executor:
    """Where chunks run: on threads of this process, on loky worker processes, or on a dask cluster.

    Threads (the default; a ``concurrent.futures.ThreadPoolExecutor``, which starts in milliseconds,
    docs/performance.md): the kernels release the GIL (``nogil``) and the exact
    path's batched linear algebra runs mostly in numpy's GIL-free loops, so two threads compute two
    chunks at once with no worker to start, no imports or numba cache to load twice, and the road
    and context shared, not copied. Only the per-chunk glue holds the GIL, a few milliseconds per
    chunk.

    loky: the workers are started and warmed up (imports, numba cache) when the executor is opened,
    so that this start-up overlaps with the parent building the points and the road; the road's
    samples go to them once, as a file (:func:`suspsweep.engine.worker.share_road`). The parent
    computes no chunks beside the workers: it would load the kernel itself and compete with the
    starting worker (docs/performance.md). A dask cluster is connected
    when the executor is opened, before the sweep creates any file.

    No wait on workers is longer than :data:`POLL_SECONDS`: between waits a held SIGINT/SIGTERM
    is acted on and the pool's health is checked. A worker that dies (SIGKILL, the OOM killer)
    costs the chunks in flight, which are computed again on a fresh pool; a chunk lost twice (or
    more than :data:`MAX_FRESH_POOLS` fresh pools) stops the run with :class:`WorkerLost`. On dask
    the scheduler retries a lost worker's task once itself (``allowed-failures: 1`` on a local
    cluster).
    """

    def __init__(self, cfg: StudyConfig, jobs: int | None, n_points: int):
        self.cfg = cfg
        self.plan = worker_plan(cfg, jobs, n_points)
        self.n_workers = self.plan.n_workers
        self.backend = self.plan.backend
        self.in_process = self.plan.in_process
        self.chunk_size = self.plan.chunk_size
        self.client = self.cluster = self.pool = None
        self.tmp = None
        self.signals = HeldSignals()
        self.fresh_pools = 0
        self.lost_once: set[int] = set()  # first point ids of chunks already lost with a worker
        self.workers: dict = {}  # pid -> loky worker process, every one this executor has seen

    def __enter__(self):
        if self.backend == "dask":
            self._connect_dask()
        elif self.backend == "loky" and not self.in_process:
            self.pool = loky_pool(self.n_workers)
        elif not self.in_process:
            self.pool = self._thread_pool()
        self.signals.__enter__()
        return self

    def _thread_pool(self):
        from concurrent.futures import ThreadPoolExecutor

        return ThreadPoolExecutor(max_workers=self.n_workers, thread_name_prefix="suspsweep-chunk")

    def warm_up(self, ctx: ChunkContext) -> None:
        """Let every worker process import and load its kernel while the parent still prepares."""
        if self.pool is not None and self.backend == "loky":
            for _ in range(self.n_workers):
                self.pool.submit(warm_up, ctx)

    def _connect_dask(self) -> None:
        try:
            import dask
            from dask.distributed import Client, LocalCluster
        except ImportError:  # depends on the installation
            raise SweepError(f"{self.cfg.source}: execution.backend: 'dask' needs dask.distributed "
                             "(pip install 'suspsweep[dask]')") from None
        scheduler = self.cfg.execution.scheduler
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise SweepError(f"{self.cfg.source}: execution.scheduler: cannot reach the dask scheduler "
                                 f"{scheduler!r} ({exc.__class__.__name__}: {exc})") from None
        else:
            # a task whose worker dies runs once more on another; a second death is KilledWorker
            with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
                # no dashboard, and the scheduler's HTTP endpoint on a free port: a user's other
                # cluster (or Jupyter's proxy) on 8787 must not make this one warn or fail
                self.cluster = LocalCluster(n_workers=self.n_workers, threads_per_worker=1, processes=True,
                                            dashboard_address=":0", scheduler_kwargs={"dashboard": False})
            self.client = Client(self.cluster)

    def __exit__(self, exc_type, *exc):
        try:
            if self.pool is not None and self.backend == "threads":
                # interrupted or failed: drop the queued chunks (a running kernel cannot be stopped)
                self.pool.shutdown(wait=exc_type is None, cancel_futures=True)
            elif self.pool is not None and exc_type is not None:
                # interrupted or failed: stop the workers now rather than after their current chunk
                kill_pool(self.pool)
            if self.tmp is not None:
                self.tmp.cleanup()
            if self.client is not None:
                self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            self.signals.__exit__(exc_type, *exc)
        return False

    def run(self, ctx: ChunkContext, chunks: list[dict], on_chunk: Callable[[dict], None]) -> None:
        self.signals.check()
        if not chunks:
            return
        if self.in_process:  # no worker start-up for small or single-job sweeps
            for c in chunks:
                on_chunk(run_chunk(ctx, c))
                self.signals.check()
            return
        if self.backend == "dask":
            self._run_dask(ctx, chunks, on_chunk)
        else:
            self._run_pool(ctx, chunks, on_chunk)

    def _run_pool(self, ctx: ChunkContext, chunks: list[dict], on_chunk: Callable[[dict], None]) -> None:
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        shared = ctx
        if self.backend == "loky":
            if self.tmp is None:  # one folder for every road of the sweep (one per scenario), and the chunk markers
                self.tmp = tempfile.TemporaryDirectory(prefix="suspsweep-")
            shared = share_road(ctx, self.tmp.name)
        pending: dict = {}
        queue = list(reversed(chunks))
        trouble_since = None
        watch = _StallWatch(self.cfg.execution.stall_timeout)
        while queue or pending:
            # a bounded number in flight: the parent holds few pickled chunks at a time
            while queue and len(pending) < 2 * self.n_workers:
                c = queue.pop()
                fut = (self.pool.submit(run_chunk_marked, shared, c, self.tmp.name) if self.backend == "loky"
                       else self.pool.submit(run_chunk, shared, c))
                pending[fut] = c
            if self.backend == "loky":  # loky forgets its workers when it kills them: who they were, for the message
                self.workers.update(self.pool._processes)
            done, _ = wait(list(pending), timeout=POLL_SECONDS, return_when=FIRST_COMPLETED)
            broken = None
            for fut in done:
                c = pending.pop(fut)
                exc = fut.exception()
                if exc is None:
                    watch.finished()
                    on_chunk(fut.result())
                elif isinstance(exc, BrokenProcessPool):
                    broken = "a worker process died"
                    queue.append(c)
                else:
                    raise exc
            self.signals.check()
            if broken is None and pending:
                why = loky_trouble(self.pool) if self.backend == "loky" else self._threads_trouble()
                now = time.monotonic()
                trouble_since = (trouble_since or now) if why else None
                if why and now - trouble_since >= STUCK_SECONDS:
                    broken = why
            if broken is not None:
                queue.extend(pending.values())
                pending.clear()
                trouble_since = None
                self._fresh_pool({chunk_first(c): c for c in queue})
                watch = _StallWatch(self.cfg.execution.stall_timeout)  # a fresh pool starts, and loads, afresh
            elif pending:
                waited = watch.stalled()
                if waited is not None:
                    raise self._stalled(waited, pending)

    def _stalled(self, waited: float, pending: dict) -> WorkerLost:
        """The one line of a stalled run: the chunk that has been running longest and its worker."""
        chunks = {chunk_first(c): c for c in pending.values()}
        pid, first = (None if self.backend == "loky" else os.getpid()), None
        if self.backend == "loky":  # the oldest marker: the chunk a worker has held longest
            markers = []
            for marker in Path(self.tmp.name).glob("running-*"):
                try:
                    markers.append((marker.stat().st_mtime, int(marker.name.split("-")[1]),
                                    int(marker.read_text(encoding="ascii"))))
                except (OSError, ValueError):  # finished meanwhile, or half written
                    continue
            if markers:
                _, pid, first = min(markers)
        else:
            running = [chunk_first(c) for f, c in pending.items() if f.running()]
            first = min(running) if running else None
        if first is None:
            first = min(chunks)
        where = f" ({_points_of(chunks[first])})" if first in chunks else ""
        if self.backend != "loky":
            who = f"a thread of process {pid}"
        elif pid is not None:
            who = f"worker process {pid}"
        else:  # taken from the queue but not yet marked (a worker stopped right then): its candidates
            alive = sorted(p for p, proc in {**self.workers, **self.pool._processes}.items() if proc.exitcode is None)
            who = (f"worker process {alive[0]}" if len(alive) == 1 else
                   f"one of worker processes {', '.join(map(str, alive))}" if alive else "a worker process")
        return WorkerLost(f"no chunk finished for {waited:.0f} s (execution.stall_timeout): chunk {first}{where} "
                          f"on {who} is stuck", first)

    def _threads_trouble(self) -> str | None:
        return None if any(t.is_alive() for t in self.pool._threads) else "its threads stopped"

    def _fresh_pool(self, lost: dict[int, dict]) -> None:
        """After workers were lost: blame the chunks they were computing (a second loss, or too
        many fresh pools, stops the run) and start a fresh pool for the lost chunks."""
        victims = []  # (pid, exit code, first point id) of the workers that were computing a chunk
        if self.backend == "loky":
            procs = {**self.workers, **self.pool._processes}
            kill_pool(self.pool)
            # killed: reaped within milliseconds on an idle machine, seconds on a loaded one; its exit
            # code (the signal that killed it) is what the message names
            deadline = time.monotonic() + REAP_SECONDS
            for p in procs.values():
                p.join(timeout=max(0.05, deadline - time.monotonic()))
            for marker in Path(self.tmp.name).glob("running-*"):
                pid = int(marker.name.split("-")[1])
                try:
                    first = int(marker.read_text(encoding="ascii"))
                except (OSError, ValueError):
                    first = None
                marker.unlink(missing_ok=True)
                p = procs.get(pid)
                if first in lost:
                    victims.append((pid, p.exitcode if p is not None else None, first))
            if not victims:
                dead = [(pid, p.exitcode) for pid, p in procs.items() if p.exitcode not in (None, 0)]
                victims = [(pid, code, None) for pid, code in dead[:1]] or [(None, None, None)]
        else:
            self.pool.shutdown(wait=False, cancel_futures=True)
            victims = [(None, None, None)]
        victims.sort(key=lambda v: (v[2] not in self.lost_once, v[2] is None, v[2] or 0))
        pid, code, first = victims[0]
        self.fresh_pools += 1
        if (first is not None and first in self.lost_once) or self.fresh_pools > MAX_FRESH_POOLS:
            who = f"worker process {pid}" if pid is not None else f"a {self.backend} worker"
            where = f" while computing chunk {first} ({_points_of(lost[first])})" if first is not None else ""
            raise WorkerLost(f"{who} {_died(code)}{where}", first)
        self.lost_once.update(v[2] for v in victims if v[2] is not None)
        self.pool = loky_pool(self.n_workers) if self.backend == "loky" else self._thread_pool()

    def _run_dask(self, ctx: ChunkContext, chunks: list[dict], on_chunk: Callable[[dict], None]) -> None:
        from distributed import KilledWorker, wait

        from suspsweep.engine.worker import same

        client = self.client
        # the context as a task's result, not scattered data: a worker that dies with it costs a
        # recomputation from the task, where lost scattered data cannot be recovered
        shared = client.submit(same, ctx, pure=False)
        pending: dict = {}
        queue = list(reversed(chunks))
        no_workers_since = None
        while queue or pending:
            # at most two per worker ahead of on_chunk: the parent holds few results at a time
            while queue and len(pending) < 2 * self.n_workers:
                c = queue.pop()
                pending[client.submit(run_chunk, shared, c, pure=False)] = c
            try:
                wait(list(pending), timeout=POLL_SECONDS, return_when="FIRST_COMPLETED")
            except TimeoutError:
                pass
            lost = False
            for fut in [f for f in pending if f.done()]:
                c = pending.pop(fut)
                first = chunk_first(c)
                try:
                    columns = fut.result()
                except KilledWorker as exc:
                    ws = exc.last_worker
                    pid = getattr(ws, "pid", None)
                    raise WorkerLost(f"dask worker {getattr(ws, 'address', ws)}" + (f" (process {pid})" if pid else "")
                                     + f" died while computing chunk {first} ({_points_of(c)}), as did the one before it",
                                     first) from None
                except Exception as exc:
                    if "Cancelled" not in type(exc).__name__:
                        raise
                    # forgotten with a lost worker's data: once more, on a context submitted again
                    if first in self.lost_once:
                        raise WorkerLost(f"dask lost chunk {first} ({_points_of(c)}) twice with its workers", first) from None
                    self.lost_once.add(first)
                    queue.append(c)
                    lost = True
                    continue
                on_chunk(columns)
            if lost:
                shared = client.submit(same, ctx, pure=False)
            self.signals.check()
            if client.status != "running":
                raise EnvironmentFailure(f"the dask client lost its scheduler ({client.status})")
            now = time.monotonic()
            workers = client.scheduler_info().get("workers") or {}
            no_workers_since = None if workers else (no_workers_since or now)
            if no_workers_since is not None and now - no_workers_since >= DASK_NO_WORKER_SECONDS:
                raise EnvironmentFailure(f"the dask cluster has had no worker for {DASK_NO_WORKER_SECONDS:.0f} s")
