"""What a worker process runs: a chunk of point columns in, metric columns out.

Orchestration, numpy only at import (no pandas): a loky worker imports this module, the kernels
(for RK4) and nothing else. Everything a chunk needs besides its points travels once per sweep in
a :class:`ChunkContext`; the road's samples travel once per worker as a file that each worker maps
into memory on its first chunk (:func:`share_road`), not pickled with every chunk.
"""
from __future__ import annotations

import dataclasses
import math
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from suspsweep.engine.points import model_blocks, resolved_of
from suspsweep.physics.roads import Road
from suspsweep.physics.metrics import BY_NAME as METRIC_BY_NAME
from suspsweep.physics.metrics import METRICS, RMS_METRICS
from suspsweep.engine.evaluation import combine_replicates, exact_columns, rk4_columns
from suspsweep.physics.vehicle import Vehicle

#: preflight's stability flag, carried with a chunk's columns, never written
STABLE = "_stable"


@dataclass(frozen=True)
class ChunkContext:
    """What every chunk of a sweep shares: method, vehicle, settling time [s], white-road intensity
    ``q`` [m^2/s] (exact), the road (RK4; its ``stages`` left empty when ``road_file`` holds them),
    the Wk biquads for ``road.dt`` and the analogue Wk filter's eigenbasis (designed once, in the
    parent), and the roads of replicates 1 .. N-1 (``simulation.replicates``; their files in
    ``replica_files`` when shared)."""

    method: str
    vehicle: Vehicle
    t_settle: float
    q: float | None = None
    road: Road | None = None
    road_file: str | None = None
    sos: np.ndarray | None = None
    wk_modal: tuple | None = None
    replicas: tuple[Road, ...] = ()
    replica_files: tuple[str, ...] = ()
    #: batches of the measured window for batch-means errors (``simulation.batches``; 0: none)
    batches: int = 0
    #: the sweep's points (:class:`suspsweep.engine.points.PointGrid`): a :class:`ChunkSpec` names ids in it
    grid: object = None


@dataclass(frozen=True)
class ChunkSpec:
    """A chunk of a sweep as what travels to a worker: its point ids (the range ``first .. stop - 1``,
    or, after a resume, the ids left to compute in it) and, for RK4, their preflight stability
    flags. The worker builds the points' columns from the context's grid."""

    first: int
    stop: int
    ids: np.ndarray | None = None  #: increasing point ids, when not the whole range
    stable: np.ndarray | None = None  #: bool per point (RK4); None: all stable

    def point_ids(self) -> np.ndarray:
        return np.arange(self.first, self.stop, dtype=np.int64) if self.ids is None else self.ids

    def __len__(self) -> int:
        return self.stop - self.first if self.ids is None else len(self.ids)


def chunk_ids(chunk) -> np.ndarray:
    """The point ids of a chunk: a :class:`ChunkSpec` or a dict of point columns."""
    return chunk.point_ids() if isinstance(chunk, ChunkSpec) else chunk["point_id"]


def chunk_first(chunk) -> int:
    """The first point id of a chunk."""
    return int(chunk.first if isinstance(chunk, ChunkSpec) and chunk.ids is None else chunk_ids(chunk)[0])


def chunk_columns(ctx: ChunkContext, chunk) -> dict[str, np.ndarray]:
    """A chunk's point columns (with :data:`STABLE` when known): built from the context's grid for
    a :class:`ChunkSpec`, as given for a dict of columns."""
    if not isinstance(chunk, ChunkSpec):
        return chunk
    cols = ctx.grid.columns(chunk.point_ids())
    if chunk.stable is not None:
        cols[STABLE] = chunk.stable
    return cols


def make_context(method: str, vehicle: Vehicle, t_settle: float, q: float | None, road: Road | None,
                 replicas: tuple[Road, ...] = (), batches: int = 0, grid=None) -> ChunkContext:
    """The context of a sweep, built in the parent (the filters are computed here, once)."""
    from suspsweep.physics import iso2631, linear

    if method == "exact":
        return ChunkContext(method, vehicle, t_settle, q=q, wk_modal=linear.wk_modal(), grid=grid)
    return ChunkContext(method, vehicle, t_settle, road=road, sos=iso2631.digital_sos(road.dt), replicas=tuple(replicas),
                        batches=batches, grid=grid)


def share_road(ctx: ChunkContext, folder: str | Path) -> ChunkContext:
    """``ctx`` with its road's samples written to a ``.npy`` file in ``folder``: the chunks then
    carry only the file name, and each worker maps the file once."""
    if ctx.road is None:
        return ctx

    def saved(road: Road) -> tuple[Road, str]:
        fd, name = tempfile.mkstemp(prefix="road-", suffix=".npy", dir=folder)
        with os.fdopen(fd, "wb") as fh:
            np.save(fh, np.ascontiguousarray(road.stages))
        return dataclasses.replace(road, stages=np.empty((0, 4))), name

    empty, name = saved(ctx.road)
    replicas = [saved(r) for r in ctx.replicas]
    return dataclasses.replace(ctx, road=empty, road_file=name, replicas=tuple(r for r, _ in replicas),
                               replica_files=tuple(f for _, f in replicas))


_ROADS: dict[tuple[str, ...], list[Road]] = {}  # per worker process: road files -> the roads with their samples mapped


def _roads_of(ctx: ChunkContext) -> list[Road | None]:
    """The road of every replicate of ``ctx`` (replicate 0 first), mapped from their files once."""
    if ctx.road_file is None:
        return [ctx.road, *ctx.replicas]
    key = (ctx.road_file, *ctx.replica_files)
    roads = _ROADS.get(key)
    if roads is None:
        # copy-on-write map: a plain writeable float64 array to numba (same compiled signature)
        roads = [dataclasses.replace(r, stages=np.load(f, mmap_mode="c"))
                 for r, f in zip([ctx.road, *ctx.replicas], key)]
        _ROADS.clear()  # one sweep at a time per worker
        _ROADS[key] = roads
    return roads


def empty_metrics(n: int) -> dict[str, np.ndarray]:
    """The :data:`METRICS` columns of ``n`` points before they are computed: flags False, status
    unset, every number NaN."""
    reduction = {name: METRIC_BY_NAME[name].reduction for name in METRICS}
    return {name: (np.zeros(n, dtype=bool) if reduction[name] == "flag"
                   else np.empty(n, dtype=object) if reduction[name] == "label" else np.full(n, math.nan))
            for name in METRICS}


def run_chunk(ctx: ChunkContext, chunk) -> dict[str, np.ndarray]:
    """The results columns of a chunk of points (a :class:`ChunkSpec`, or point columns
    :func:`suspsweep.engine.points.point_columns` plus the optional :data:`STABLE` flags): the
    chunk's point columns followed by :data:`METRICS`, one batch per model kind. With replicates
    (``ctx.replicas``) every point runs on each replicate's road and the metrics are combined
    (:func:`suspsweep.engine.evaluation.combine_replicates`, ``_se`` columns added)."""
    chunk = chunk_columns(ctx, chunk)
    n = len(chunk["point_id"])
    stable = chunk.get(STABLE)
    metrics = empty_metrics(n)
    roads = _roads_of(ctx)
    if len(roads) > 1 or ctx.batches:
        metrics.update({f"{name}_se": np.full(n, math.nan) for name in RMS_METRICS})
    for kind, idx in model_blocks(chunk["model"]):
        p = resolved_of(chunk, kind, idx)
        if ctx.method == "exact":
            cols = exact_columns(ctx.vehicle, kind, p, len(idx), ctx.q, wk_modal=ctx.wk_modal)
        else:
            runs = [rk4_columns(ctx.vehicle, road, ctx.t_settle, kind, p, len(idx),
                                     None if stable is None else stable[idx], sos=ctx.sos, batches=ctx.batches)
                    for road in roads]
            cols = runs[0] if len(runs) == 1 else combine_replicates(ctx.vehicle, runs)
        for name in metrics:
            metrics[name][idx] = cols[name]
    return {**{c: v for c, v in chunk.items() if c != STABLE}, **metrics}


def run_chunk_marked(ctx: ChunkContext, chunk, marker_dir: str) -> dict[str, np.ndarray]:
    """:func:`run_chunk` on a worker process, leaving ``marker_dir/running-<pid>`` (the chunk's first
    point id) while it computes: if the worker is killed, the parent reads which chunk it held."""
    marker = Path(marker_dir) / f"running-{os.getpid()}"
    marker.write_text(str(chunk_first(chunk)), encoding="ascii")
    out = run_chunk(ctx, chunk)
    marker.unlink(missing_ok=True)
    return out


def same(value):
    """``value`` itself: a dask task whose result is the sweep's context (recomputed if its worker dies)."""
    return value


def warm_up(ctx: ChunkContext) -> int:
    """First task of every worker: import what the chunks need and load the compiled kernel from
    numba's cache (a one-lane, one-step run) while the parent is still preparing. Returns the
    worker's pid."""
    if ctx.method != "exact":
        from suspsweep.physics import kernel, kernel_layout
        from suspsweep.physics.models import vehicle_vector

        out = np.zeros((1, kernel_layout.N_METRICS))
        coefs = np.zeros((1, 8))
        coefs[0, :2] = ctx.vehicle.c_phys, ctx.vehicle.d_phys
        sos = np.zeros((1, 6)) if ctx.sos is None else ctx.sos  # any filter loads the same code
        kernel.rk4_lanes(1, coefs, vehicle_vector(ctx.vehicle), np.zeros((1, 4)), 1e-3, 0, sos, out)
    return os.getpid()


def watch_parent(parent_pid: int) -> None:
    """Worker initializer: exit when the parent process dies (SIGKILL gives the parent no chance
    to stop its workers, which would otherwise idle for minutes and hold the terminal's pipes open).
    SIGINT and SIGTERM are ignored: sent to the whole process group (Ctrl-C, GNU ``timeout``) they
    are the parent's to act on, which keeps the finished chunks and kills its workers; a worker
    dying of them first would look like a lost worker (a retry) or print a traceback."""
    import signal
    import threading

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)

    def watch():
        while True:
            time.sleep(0.5)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="suspsweep-parent-watch", daemon=True).start()
