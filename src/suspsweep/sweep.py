"""Sweeps: expand a config's grids into points, fan them out (threads, loky, dask), keep finished chunks.

Orchestration only. Every point of a sweep sees the same road realisation (common random
numbers), and a point's metrics do not depend on ``jobs``, ``chunk_size`` or the backend: the
kernels compute each point independently (see ``test_lane_kernel_equals_scalar_kernel_bit_for_bit``).

Writing to a file (``out=...``) goes through a part directory ``<out>.parts/``: each finished
chunk is written there atomically as it arrives, the final file appears by an atomic rename, and
the part directory is removed. A killed run loses at most the chunks in flight; ``resume=True``
computes only the missing points.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
import uuid
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

import numpy as np

from . import __version__
from .config import SweepConfig
from .roads import Road, iso8608_gd, white_velocity_intensity
from .points import SweepError, expand_points, preflight, sweep_size  # noqa: F401  (expand_points: re-exported)
from .simulate import METRICS
from .worker import STABLE, ChunkContext, empty_metrics, make_context, run_chunk, share_road, warm_up
from .nomenclature import units_of
from .parts import CHUNK_LOG, append_record, part_records, verify_part  # noqa: F401  (CHUNK_LOG: re-exported)
from .storage import (EnvironmentFailure, OutputLock, check_output, display_path, provenance_stamp, sha256_of,
                      arrow_table, write_table_atomic, write_text_atomic)

if TYPE_CHECKING:  # a run builds Arrow tables; pandas loads only when a DataFrame is asked for
    import pandas as pd
    import pyarrow as pa

Progress = Callable[[int, int], None]


# --- provenance and parts ----------------------------------------------------------------------

def white_velocity_q(cfg: SweepConfig) -> float:
    """Two-sided intensity [m^2/s] of a config's white road velocity."""
    rc = cfg.road
    gd = rc.gd_n0 if rc.gd_n0 is not None else iso8608_gd(rc.iso_class)
    return white_velocity_intensity(gd, rc.speed)


ROAD_INFO_UNITS = {"q": "m^2/s", "speed_m_s": "m/s", "gd_n0": "m^3", "step_length": "m", "n_min": "1/m",
                   "n_max": "1/m", "f_flat": "Hz"}


def provenance(cfg: SweepConfig, road: Road | None, digests: dict | None = None) -> dict:
    """What a results file says about where it came from (no timestamps: reruns stay identical).
    ``digests``: the input files' digests taken when the run started (default: hash them now)."""
    info = dict(road.info) if road is not None else {"q": white_velocity_q(cfg), "speed_m_s": cfg.road.speed}
    digests = input_digests(cfg) if digests is None else digests
    return {**provenance_stamp("sweep_results", cfg), "fingerprint": fingerprint(cfg, digests), "inputs": digests,
            "road": {"kind": cfg.road.kind, **info,
                     "units": {k: u for k, u in ROAD_INFO_UNITS.items() if k in info}}}


def _numeric_config(cfg: SweepConfig) -> dict:
    """The part of a config that changes a point's numbers (no execution, output, name, closed loop)."""
    d = cfg.to_dict()
    for key in ("execution", "output", "name", "hybrid", "compare"):
        d.pop(key, None)
    return d


def input_files(cfg: SweepConfig) -> dict[str, Path]:
    """The files a sweep config reads, by config key (their bytes change the numbers)."""
    out = {}
    if getattr(cfg.road, "file", None):
        out["road.file"] = cfg.resolve_path(cfg.road.file)
    return out


def input_digests(cfg: SweepConfig) -> dict[str, dict]:
    """``key -> {"path", "sha256"}`` of every input file (a missing one is a config error)."""
    out = {}
    for key, path in input_files(cfg).items():
        try:
            out[key] = {"path": display_path(path), "sha256": sha256_of(path)}
        except OSError as exc:
            raise SweepError(f"{cfg.source}: {key}: cannot read {path} ({exc.strerror})") from None
    return out


def fingerprint(cfg: SweepConfig, digests: dict | None = None) -> str:
    """Hash of everything that changes a point's numbers: the config without execution/output,
    the package version and the bytes of every input file."""
    digests = input_digests(cfg) if digests is None else digests
    inputs = {k: v["sha256"] for k, v in digests.items()}
    blob = json.dumps({"config": _numeric_config(cfg), "version": __version__, **({"inputs": inputs} if inputs else {})},
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _flatten(d, prefix: str = "") -> dict:
    out = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(d, list) and any(isinstance(v, (dict, list)) for v in d):
        for i, v in enumerate(d):
            out.update(_flatten(v, f"{prefix}[{i}]"))
    else:
        out[prefix] = d
    return out


def changed_keys(old: dict, new: dict) -> list[str]:
    """Dotted key paths whose values differ between two plain configs."""
    a, b = _flatten(old), _flatten(new)
    return sorted(k for k in set(a) | set(b) if a.get(k, "<absent>") != b.get(k, "<absent>"))


def parts_dir(out: Path) -> Path:
    return out.with_name(out.name + ".parts")


MANIFEST = "manifest.json"


def _load_manifest(pdir: Path) -> dict:
    manifest = pdir / MANIFEST
    if not manifest.is_file():
        raise SweepError(f"{pdir}: part directory without {MANIFEST}; remove it or run with --force")
    try:
        man = json.loads(manifest.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise SweepError(f"{manifest}: not a suspsweep manifest ({exc.__class__.__name__}); "
                         "run with --force to start over") from None
    if not isinstance(man, dict) or "fingerprint" not in man:
        raise SweepError(f"{manifest}: not a suspsweep manifest (no fingerprint); run with --force to start over")
    return man


def _chunk_records(pdir: Path) -> dict[str, dict]:
    """The chunk log; a torn or garbled line (a kill while appending) is skipped."""
    return part_records(pdir)


def _read_parts(pdir: Path, fp: str, cfg: SweepConfig | None = None, points: Mapping[str, np.ndarray] | None = None,
                digests: dict | None = None, log: Callable[[str], None] | None = None) -> list[pa.Table]:
    """The finished chunks of an interrupted run that can be trusted.

    A chunk is reused only when its bytes match the checksum recorded when it was written, its
    columns are the sweep's, and its point ids are the recorded ones and points of this sweep;
    any other chunk is deleted (its points are recomputed) and ``log`` is told why.
    """
    man = _load_manifest(pdir)
    found = man.get("fingerprint")
    if found != fp:
        old_inputs = man.get("inputs") or {}
        for key, new in (digests or {}).items():
            if key in old_inputs and old_inputs[key].get("sha256") != new["sha256"]:
                raise SweepError(f"{pdir}: {key} {new['path']} changed since the parts were computed; "
                                 "run with --force to start over")
        if man.get("version") not in (None, __version__):
            why = f"suspsweep {man['version']} (this is {__version__})"
        elif isinstance(man.get("config"), dict) and cfg is not None:
            keys = changed_keys(man["config"], _numeric_config(cfg))
            why = ("a config that differs in " + ", ".join(keys[:8]) + (f" and {len(keys) - 8} more" if len(keys) > 8 else "")
                   if keys else "different input files")
        else:
            why = f"a different config or version (fingerprint {found} != {fp})"
        raise SweepError(f"{pdir}: parts were computed from {why}; run with --force to start over")
    say = log or (lambda message: None)
    records = _chunk_records(pdir)
    expected_cols = None if points is None else [c for c in points if c != STABLE] + list(METRICS)
    valid_ids = None if points is None else set(points["point_id"].tolist())
    frames, kept, unrecorded = [], [], 0
    for f in sorted(pdir.glob("chunk-*.parquet")):
        rec = records.get(f.name)
        frame, why = verify_part(f, rec, expected_cols, valid_ids)
        if rec is None:
            unrecorded += 1  # written just before a kill, before its log line: not verifiable
        elif frame is not None:
            frames.append(frame)
            kept.append(rec)
            continue
        if why:
            say(f"{f}: damaged chunk: {why}; its {len(rec.get('point_ids', [])) if rec else 0} points are recomputed")
        f.unlink(missing_ok=True)
    if unrecorded:
        say(f"{pdir}: {unrecorded} chunk(s) written just before the interruption were not recorded; recomputed")
    # the log now lists exactly the chunks that are kept
    write_text_atomic(pdir / CHUNK_LOG, "".join(json.dumps(r) + "\n" for r in kept))
    return frames


def kept_points(pdir: Path) -> int:
    """Points that a ``resume`` of ``pdir`` will reuse: those of the recorded chunks still there."""
    if not pdir.is_dir():
        return 0
    return sum(len(r["point_ids"]) for r in _chunk_records(pdir).values() if (pdir / r["file"]).is_file())


def _append_record(pdir: Path, record: dict) -> None:
    append_record(pdir, record)


# --- the sweep -----------------------------------------------------------------------------------

@dataclass
class SweepResult:
    """A finished sweep: its results table (one row per point, sorted by ``point_id``), where it
    was written, how many points were computed and reused, and where the time went."""

    table: pa.Table
    path: Path | None
    computed: int
    reused: int
    seconds: float
    #: where ``seconds`` went [s]: ``prepare`` (points, road, checks, the thread pool or workers starting), ``simulate``
    #: (chunks out and back), ``write`` (assembly, sort, the results file)
    phases: dict

    @cached_property
    def frame(self) -> pd.DataFrame:
        """The results as a pandas.DataFrame (what :func:`run_sweep` returns; built on first use)."""
        return self.to_pandas()

    def to_pandas(self) -> pd.DataFrame:
        """The results as a new pandas.DataFrame (RangeIndex; a missing value is NaN)."""
        return self.table.to_pandas()

    def status_counts(self) -> dict[str, int]:
        """Points per ``status`` (``ok``, ``unstable``, ...)."""
        import pyarrow.compute as pc

        return {row["values"]: row["counts"] for row in pc.value_counts(self.table.column("status")).to_pylist()}


#: rough cost of one point [s] (RK4: per step), for sizing chunks and deciding whether workers pay;
#: measured by ``make bench`` and ``make bench-scale`` (7-20 ns per point-step by CPU and law,
#: 14-17 us per exact point everything included)
COST_RK4_STEP = 10e-9
COST_EXACT_POINT = 15e-6
#: below this much estimated work [s] a sweep runs in this process: starting workers (imports,
#: numba cache) costs about a second, so two jobs cannot beat one on less
MIN_PARALLEL_WORK = 3.0
#: below this much estimated work [s] a threads sweep stays on one thread: it has few chunks of at
#: least :data:`MIN_CHUNK_SECONDS`, and each chunk's glue holds the GIL for about a millisecond.
#: At 0.15 s (10^4 exact points) two threads were slower than one when the fan-out imported joblib
#: (simulate phase 0.76-0.84x, AMD EPYC, whole processes) and no faster on the thread pool (four
#: chunks: 0.98x); at 0.3 s they paid (1.37x)
MIN_THREAD_WORK = 0.3
CHUNK_SECONDS = 0.25  # target work per chunk [s]: often enough to show progress, balance the workers and lose little on a kill
#: least work per chunk [s]: each chunk also costs its part file and glue, 5-10 ms
MIN_CHUNK_SECONDS = 0.1


def sweep_work(cfg: SweepConfig, n_points: int) -> float:
    """Estimated single-core work of ``n_points`` points of ``cfg`` [s]."""
    if cfg.simulation.method == "exact":
        return n_points * COST_EXACT_POINT
    return n_points * round(cfg.simulation.duration / cfg.simulation.dt) * COST_RK4_STEP


def chunk_size_for(cfg: SweepConfig, n_points: int, n_workers: int) -> int:
    """Points per chunk: ``execution.chunk_size`` if the config gives it, else about
    :data:`CHUNK_SECONDS` of work and at least eight chunks per worker (load balance), but no
    less than :data:`MIN_CHUNK_SECONDS` of work (a chunk's own cost) and never fewer than 64
    points (one whole tile of the lane kernel, :data:`suspsweep.kernel.LANE_TILE`)."""
    if cfg.execution.chunk_size is not None:
        return cfg.execution.chunk_size
    per_point = sweep_work(cfg, 1)
    by_time = max(1, round(CHUNK_SECONDS / per_point))
    by_balance = max(1, -(-n_points // (8 * max(n_workers, 1))), round(MIN_CHUNK_SECONDS / per_point))
    return max(64, min(by_time, by_balance))


def runs_in_process(cfg: SweepConfig, n_workers: int, n_points: int) -> bool:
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


def _chunks(points: Mapping[str, np.ndarray], size: int) -> list[dict[str, np.ndarray]]:
    """Point columns cut into chunks of ``size`` rows (views, not copies)."""
    n = len(points["point_id"])
    return [{c: v[i:i + size] for c, v in points.items()} for i in range(0, n, size)]


def assemble(tables: list[pa.Table]) -> pa.Table:
    """Chunk tables as one, sorted by ``point_id`` (a stable sort; a point present twice is kept
    once, its first row).

    Each chunk is a sorted run of ids, so the chunks put in order of their first id usually are
    the sorted table already: then nothing is copied (the results are held once, not twice).
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    def first_id(t: pa.Table) -> int:
        return t.column("point_id")[0].as_py() if t.num_rows else -1

    table = pa.concat_tables(sorted(tables, key=first_id))
    ids = table.column("point_id")
    if table.num_rows < 2 or pc.all(pc.greater(ids.slice(1), ids.slice(0, table.num_rows - 1))).as_py():
        return table
    # interleaved runs (a resume) or a point twice: one stable sort in arrival order, first rows kept
    table = pa.concat_tables(tables)
    ids = np.asarray(table.column("point_id").to_pylist(), dtype=np.int64)  # Arrow's to_numpy imports pandas
    order = np.argsort(ids, kind="stable")
    first = np.ones(len(order), dtype=bool)
    first[1:] = ids[order[1:]] != ids[order[:-1]]
    return table.take(arrow_table({"row": order[first]}).column("row")).combine_chunks()


class _Executor:
    """Where chunks run: on threads of this process, on loky worker processes, or on a dask cluster.

    Threads (the default; a ``concurrent.futures.ThreadPoolExecutor``, started in milliseconds where
    importing joblib took 0.1 s of every run): the kernels release the GIL (``nogil``) and the exact
    path's batched linear algebra runs mostly in numpy's GIL-free loops, so two threads compute two
    chunks at once with no worker to start, no imports or numba cache to load twice, and the road
    and context shared, not copied. Only the per-chunk glue holds the GIL, a few milliseconds per
    chunk.

    loky: the workers are started and warmed up (imports, numba cache) when the executor is opened,
    so that this start-up overlaps with the parent building the points and the road; the road's
    samples go to them once, as a file (:func:`suspsweep.worker.share_road`). (Computing chunks in
    the parent too, beside ``n - 1`` workers, was measured slower on two cores: the parent then
    loads the kernel itself and competes with the starting worker.) A dask cluster is connected
    when the executor is opened, before the sweep creates any file.
    """

    def __init__(self, cfg: SweepConfig, jobs: int | None, n_points: int):
        self.cfg = cfg
        n_jobs = jobs or cfg.execution.jobs or -1
        self.n_workers = (os.cpu_count() or 1) if n_jobs == -1 else n_jobs
        self.backend = cfg.execution.backend
        self.in_process = runs_in_process(cfg, self.n_workers, n_points)
        # on one thread there is nothing to balance: the chunks of one job, not of n (fewer part files)
        self.chunk_size = chunk_size_for(cfg, n_points, 1 if self.in_process else self.n_workers)
        n_chunks = -(-n_points // self.chunk_size)
        self.n_workers = min(self.n_workers, max(n_chunks, 1))
        self.client = self.cluster = self.pool = None
        self.tmp = None

    def __enter__(self):
        if self.backend == "dask":
            self._connect_dask()
        elif self.backend == "loky" and not self.in_process:
            from joblib.externals.loky import get_reusable_executor

            from .worker import watch_parent

            self.pool = get_reusable_executor(max_workers=self.n_workers, initializer=watch_parent,
                                              initargs=(os.getpid(),))
        elif not self.in_process:
            from concurrent.futures import ThreadPoolExecutor

            self.pool = ThreadPoolExecutor(max_workers=self.n_workers, thread_name_prefix="suspsweep-chunk")
        return self

    def warm_up(self, ctx: ChunkContext) -> None:
        """Let every worker process import and load its kernel while the parent still prepares."""
        if self.pool is not None and self.backend == "loky":
            for _ in range(self.n_workers):
                self.pool.submit(warm_up, ctx)

    def _connect_dask(self) -> None:
        try:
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
            self.cluster = LocalCluster(n_workers=self.n_workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None)
            self.client = Client(self.cluster)

    def __exit__(self, exc_type, *exc):
        if self.pool is not None and self.backend == "threads":
            # interrupted or failed: drop the queued chunks (a running kernel cannot be stopped)
            self.pool.shutdown(wait=exc_type is None, cancel_futures=True)
        elif self.pool is not None and exc_type is not None:
            # interrupted or failed: stop the workers now rather than after their current chunk
            self.pool.shutdown(wait=False, kill_workers=True)
        if self.tmp is not None:
            self.tmp.cleanup()
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        return False

    def run(self, ctx: ChunkContext, chunks: list[dict], on_chunk: Callable[[dict], None]) -> None:
        if not chunks:
            return
        if self.in_process:  # no worker start-up for small or single-job sweeps
            for c in chunks:
                on_chunk(run_chunk(ctx, c))
            return
        if self.backend == "dask":  # joblib runs them on the cluster and yields each as it finishes
            import joblib

            with joblib.parallel_config(backend="dask", n_jobs=-1):
                # one chunk per task (no auto-batching), at most two per worker ahead of on_chunk
                par = joblib.Parallel(return_as="generator_unordered", batch_size=1, pre_dispatch="2*n_jobs")
                for res in par(joblib.delayed(run_chunk)(ctx, c) for c in chunks):
                    on_chunk(res)
            return
        from concurrent.futures import FIRST_COMPLETED, wait

        shared = ctx
        if self.backend == "loky":
            if self.tmp is None:  # one folder for every road of the sweep (one per scenario)
                self.tmp = tempfile.TemporaryDirectory(prefix="suspsweep-")
            shared = share_road(ctx, self.tmp.name)
        pending, queue = set(), list(reversed(chunks))
        # a bounded number in flight: the parent holds few pickled chunks at a time
        while queue or pending:
            while queue and len(pending) < 2 * self.n_workers:
                pending.add(self.pool.submit(run_chunk, shared, queue.pop()))
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                on_chunk(fut.result())


def run_sweep(cfg: SweepConfig, *, out: str | Path | None = None, jobs: int | None = None,
              resume: bool = False, force: bool = False, progress: Progress | None = None) -> pd.DataFrame:
    """Run every point of ``cfg``; return one row per point (columns: docs/sweep.md, docs/nomenclature.md), sorted by ``point_id``.

    Parameters
    ----------
    cfg : SweepConfig
        Validated config (:func:`suspsweep.load_config`).
    out : path, optional
        Results Parquet to write (through ``<out>.parts/``, atomically). Without it the sweep runs
        in memory only.
    jobs : int, optional
        Parallel workers (threads, or processes on loky and dask); default ``execution.jobs`` or
        all cores.
    resume : bool
        Reuse the finished chunks of an interrupted run into ``out``.
    force : bool
        Replace an existing ``out`` (and discard old parts).
    progress : callable(done, total), optional
        Called after every finished chunk.

    Returns
    -------
    pandas.DataFrame
        ``point_id``, ``model``, the parameter columns, the metrics and ``status``; units in
        ``docs/nomenclature.md``. The same numbers whatever ``jobs`` or the chunking.

    Raises
    ------
    SweepError
        An existing output without ``force``, parts left by another config, a step too large for
        a point, another run writing the same output (each a one-line message).
    suspsweep.storage.EnvironmentFailure
        The disk filled up; the finished chunks are kept for ``resume``.

    Examples
    --------
    >>> from pathlib import Path
    >>> from suspsweep import load_config
    >>> root = Path(__file__).resolve().parents[2]
    >>> cfg = load_config(root / "configs" / "quick.yaml", ["simulation.duration=3", "simulation.t_settle=1"])
    >>> df = run_sweep(cfg, jobs=1)
    >>> len(df), sorted(set(df["status"]))
    (25, ['ok'])
    """
    return run_sweep_detailed(cfg, out=out, jobs=jobs, resume=resume, force=force, progress=progress).frame


def run_sweep_detailed(cfg: SweepConfig, *, out: str | Path | None = None, jobs: int | None = None,
                       resume: bool = False, force: bool = False, progress: Progress | None = None,
                       log: Callable[[str], None] | None = None) -> SweepResult:
    """:func:`run_sweep` with counts of computed and reused points and the wall time; ``log``
    receives one line per notable event (a damaged chunk that is recomputed)."""
    t0 = time.perf_counter()
    path = Path(out) if out is not None else None
    if path is None:
        return _run(cfg, None, jobs, resume, force, progress, log, t0)
    check_output(path, force=True)  # a directory or a file in the way: before any work
    with OutputLock(path):  # a second writer of the same output stops here
        return _run(cfg, path, jobs, resume, force, progress, log, t0)


def _run(cfg, path, jobs, resume, force, progress, log, t0) -> SweepResult:
    if path is not None:
        if path.exists() and not force:
            raise SweepError(f"{path}: output exists; use --force to replace it")
        pdir = parts_dir(path)
        if pdir.exists() and not (force or resume):
            raise SweepError(f"{pdir}: an interrupted run left parts here; use --resume to continue "
                             f"it or --force to start over")
    units = _units(cfg)
    executor = _Executor(cfg, jobs, sum(sweep_size(u.config)["total"] for u in units))
    with executor:  # workers start now and warm up while the points and the road are built
        executor.warm_up(ChunkContext(cfg.simulation.method, cfg.vehicle_obj, cfg.simulation.t_settle))
        points, roads = _scenario_points(units)  # everything that can be checked, before anything is created
        total = len(points["point_id"])
        digests = _unit_digests(cfg, units)
        fp = fingerprint(cfg, digests)
        done_frames: list[pa.Table] = []
        pdir = None
        if path is not None:
            pdir = parts_dir(path)
            if pdir.exists() and force:
                shutil.rmtree(pdir)
            if resume and pdir.exists():
                done_frames = _read_parts(pdir, fp, cfg, points, digests, log)
            pdir.mkdir(parents=True, exist_ok=True)
            write_text_atomic(pdir / MANIFEST, json.dumps({"fingerprint": fp, "total": total, "version": __version__,
                                                           "config": _numeric_config(cfg), "inputs": digests}))
        try:
            return _sweep(cfg, units, executor, points, roads, path, pdir, done_frames, t0, progress, digests)
        except EnvironmentFailure as exc:
            raise EnvironmentFailure(f"{exc}; the finished chunks are kept in {pdir}, rerun with --resume") from None


@dataclass(frozen=True)
class _Unit:
    """A config to sweep on its own road: the config itself, or one of its scenarios."""

    config: SweepConfig
    scenario: object = None  # suspsweep.scenarios.Scenario


def _units(cfg: SweepConfig) -> list[_Unit]:
    from .config import scenarios_of

    scen = scenarios_of(cfg)
    return [_Unit(s.config, s) for s in scen] if scen else [_Unit(cfg)]


def _scenario_points(units: list[_Unit]) -> tuple[dict[str, np.ndarray], dict[int, Road | None]]:
    """The points of every unit (numbered across all), with the stability flags; the road of each
    scenario (key -1 without scenarios)."""
    frames, roads, offset = [], {}, 0
    for u in units:
        pre = preflight(u.config)
        cols = dict(pre.columns)
        n = len(cols["point_id"])
        cols["point_id"] = cols["point_id"] + offset
        offset += n
        extra = {}
        if u.scenario is not None:
            extra["scenario_id"] = np.full(n, u.scenario.index, dtype=np.int64)
            for k, v in u.scenario.assignments.items():
                extra[k] = np.full(n, v, dtype=float if isinstance(v, float) else object)
        frames.append({"point_id": cols.pop("point_id"), **extra, **cols, STABLE: np.asarray(pre.stable, dtype=bool)})
        roads[u.scenario.index if u.scenario is not None else -1] = pre.road
    return {c: np.concatenate([f[c] for f in frames]) for c in frames[0]}, roads


def _unit_digests(cfg: SweepConfig, units: list[_Unit]) -> dict:
    if units[0].scenario is None:
        return input_digests(cfg)
    out = {}
    for u in units:
        for key, d in input_digests(u.config).items():
            out[f"scenarios[{u.scenario.index}].{key}"] = d
    return out


def _sweep(cfg, units, executor, points, roads, path, pdir, done_frames, t0, progress, digests) -> SweepResult:
    total = len(points["point_id"])
    done_ids = set()
    for f in done_frames:
        done_ids.update(f.column("point_id").to_pylist())
    todo_mask = ~np.isin(points["point_id"], np.fromiter(done_ids, dtype=np.int64, count=len(done_ids)))
    n_todo = int(todo_mask.sum())
    reused = total - n_todo
    results = list(done_frames)
    state = {"done": reused}
    if progress:
        progress(state["done"], total)

    def on_chunk(columns: dict) -> None:
        table = arrow_table(columns)
        if pdir is not None:
            ids = columns["point_id"]
            chunk = write_table_atomic(table, pdir / f"chunk-{int(ids[0]):09d}-{uuid.uuid4().hex[:8]}.parquet")
            _append_record(pdir, {"file": chunk.name, "sha256": sha256_of(chunk), "point_ids": ids.tolist()})
        results.append(table)
        state["done"] += table.num_rows
        if progress:
            progress(state["done"], total)

    simulating = 0.0
    for u in units:  # one context (vehicle, road) per scenario; chunks never mix scenarios
        c = u.config
        key = u.scenario.index if u.scenario is not None else -1
        mask = todo_mask if u.scenario is None else todo_mask & (points["scenario_id"] == key)
        if not mask.any():
            continue
        ctx = make_context(c.simulation.method, c.vehicle_obj, c.simulation.t_settle,
                           white_velocity_q(c) if c.simulation.method == "exact" else None, roads[key])
        t_run = time.perf_counter()
        executor.run(ctx, _chunks({k: v[mask] for k, v in points.items()}, executor.chunk_size), on_chunk)
        simulating += time.perf_counter() - t_run
    t_write = time.perf_counter()
    if not results:  # pragma: no cover - a config always has points
        results = [arrow_table({**{k: v[:0] for k, v in points.items() if k != STABLE}, **empty_metrics(0)})]
    table = assemble(results)
    if table.num_rows != total:  # pragma: no cover - would be a bug
        raise RuntimeError(f"sweep produced {table.num_rows} of {total} points")
    if path is not None:
        meta = provenance(cfg, roads[min(roads)], digests)
        if units[0].scenario is not None:  # the road entry is scenario 0's; each scenario's own below
            meta["scenarios"] = [{"scenario_id": u.scenario.index, "assignments": u.scenario.assignments,
                                  "road_seed": getattr(u.config.road, "seed", None),
                                  "road": dict(roads[u.scenario.index].info) if roads[u.scenario.index] is not None
                                  else {"q": white_velocity_q(u.config)}} for u in units]
        write_table_atomic(table, path, meta, units_of(table.column_names))
        shutil.rmtree(pdir, ignore_errors=True)
    t_end = time.perf_counter()
    phases = {"prepare": t_write - t0 - simulating, "simulate": simulating, "write": t_end - t_write}
    return SweepResult(table, path, n_todo, reused, t_end - t0, phases)
