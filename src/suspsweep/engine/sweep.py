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

import json
import os
import shutil
import time
import uuid
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from suspsweep import __version__
from suspsweep.config import StudyConfig
from suspsweep.errors import SweepError
from suspsweep.engine.points import Preflight, preflight, sweep_size
from suspsweep.engine.worker import ChunkContext, ChunkSpec, make_context
from suspsweep.physics.metrics import METRICS, RMS_METRICS
from suspsweep.files.nomenclature import units_of
from suspsweep.engine.parts import record_part
from suspsweep.errors import EnvironmentFailure
from suspsweep.files.storage import (OutputLock, check_output, arrow_table,
                                     write_table_atomic, write_tables_atomic, write_text_atomic)
from suspsweep.engine.executor import Executor, HeldSignals, WorkerPlan, worker_plan
from suspsweep.engine.inputs import white_velocity_q
from suspsweep.engine.parts import MANIFEST, add_counts, merged_parts, most_first, read_parts, parts_dir
from suspsweep.engine.provenance import numeric_config, fingerprint, input_digests, provenance, source_digest
from suspsweep.errors import WorkerLost

if TYPE_CHECKING:  # a run builds Arrow tables; pandas loads only when a DataFrame is asked for
    import pandas as pd
    import pyarrow as pa

ProgressCallback = Callable[[int, int], None]


# --- the sweep -----------------------------------------------------------------------------------

@dataclass
class SweepResult:
    """A finished sweep: where it was written, how many points were computed and reused, their
    statuses, and where the time went; its results table (one row per point, sorted by
    ``point_id``) is held for a sweep in memory and read from the file on first use otherwise."""

    held: pa.Table | None
    path: Path | None
    computed: int
    reused: int
    seconds: float
    #: where ``seconds`` went [s]: ``prepare`` (points, road, checks, the thread pool or workers starting), ``simulate``
    #: (chunks out and back), ``write`` (assembly, sort, the results file)
    phases: dict
    #: the workers and backend the sweep ran on (:func:`sweep_plan`)
    plan: WorkerPlan | None = None
    #: points per ``status``
    counts: dict | None = None

    @cached_property
    def table(self) -> pa.Table:
        """The results as a pyarrow.Table (read from :attr:`path` when the sweep wrote a file)."""
        if self.held is not None:
            return self.held
        import pyarrow.parquet as pq

        return pq.read_table(self.path)

    @cached_property
    def frame(self) -> pd.DataFrame:
        """The results as a pandas.DataFrame (what :func:`run_sweep` returns; built on first use)."""
        return self.to_pandas()

    def to_pandas(self) -> pd.DataFrame:
        """The results as a new pandas.DataFrame (RangeIndex; a missing value is NaN)."""
        return self.table.to_pandas()

    def status_counts(self) -> dict[str, int]:
        """Points per ``status`` (``ok``, ``unstable``, ...)."""
        return dict(self.counts) if self.counts is not None else _status_counts(self.table)


def _status_counts(table: pa.Table) -> dict[str, int]:
    import pyarrow.compute as pc

    return {row["values"]: row["counts"] for row in pc.value_counts(table.column("status")).to_pylist()}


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


def run_sweep(cfg: StudyConfig, *, out: str | Path | None = None, jobs: int | None = None,
              resume: bool = False, force: bool = False, progress: ProgressCallback | None = None) -> pd.DataFrame:
    """Run every point of ``cfg``; return one row per point (columns: docs/sweep.md, docs/nomenclature.md), sorted by ``point_id``.

    Parameters
    ----------
    cfg : StudyConfig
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
    suspsweep.errors.EnvironmentFailure
        The disk filled up; the finished chunks are kept for ``resume``.

    Examples
    --------
    >>> from pathlib import Path
    >>> from suspsweep import load_config
    >>> root = Path(__file__).resolve().parents[3]
    >>> cfg = load_config(root / "configs" / "quick.yaml", ["simulation.duration=3", "simulation.t_settle=1"])
    >>> df = run_sweep(cfg, jobs=1)
    >>> len(df), sorted(set(df["status"]))
    (25, ['ok'])
    """
    return run_sweep_detailed(cfg, out=out, jobs=jobs, resume=resume, force=force, progress=progress).frame


#: bytes a run adds to its output's name: the final file's temporary name ``.<name>.XXXXXXXX.tmp``
#: (``<name>.parts`` and ``<name>.lock`` are shorter; the names inside the part folder are short and fixed)
OUTPUT_NAME_EXTRA = len(".") + len(".XXXXXXXX.tmp")
#: the longest path a run creates inside ``<out>.parts/``: a chunk's temporary file
PART_NAME_MAX = len("/.chunk-000000000-xxxxxxxx.parquet.XXXXXXXX.tmp")


def check_output_name(path: Path) -> None:
    """Refuse an output whose name (with what a run adds to it) the file system cannot hold, before any work."""
    folder = next((p for p in path.absolute().parents if p.is_dir()), Path("/"))
    try:
        name_max = os.pathconf(folder, "PC_NAME_MAX")
        path_max = os.pathconf(folder, "PC_PATH_MAX")
    except (OSError, ValueError):  # no limit known for this file system
        return
    name = len(os.fsencode(path.name))
    if name + OUTPUT_NAME_EXTRA > name_max:
        raise SweepError(f"{path}: output name is {name} bytes; a run needs {OUTPUT_NAME_EXTRA} more for its "
                         f"temporary file and this file system allows {name_max}: keep it to {name_max - OUTPUT_NAME_EXTRA}")
    longest = len(os.fsencode(str(parts_dir(path.absolute())))) + PART_NAME_MAX
    if longest >= path_max:
        raise SweepError(f"{path}: output path too long: its part files would have {longest}-byte paths "
                         f"(this file system allows {path_max - 1})")


def finished_output(cfg: StudyConfig, path: Path) -> bool:
    """Whether ``path`` is a whole results file of ``cfg`` (same fingerprint) with no parts beside it:
    nothing for ``resume`` to do."""
    if not path.is_file() or parts_dir(path).exists():
        return False
    from suspsweep.files.storage import read_metadata

    try:
        meta = read_metadata(path)
    except Exception:  # not a Parquet file of ours: the usual "output exists" refusal follows
        return False
    return isinstance(meta, dict) and meta.get("fingerprint") == fingerprint(cfg, _unit_digests(cfg, _units(cfg)))


def run_sweep_detailed(cfg: StudyConfig, *, out: str | Path | None = None, jobs: int | None = None,
                       resume: bool = False, force: bool = False, progress: ProgressCallback | None = None,
                       log: Callable[[str], None] | None = None) -> SweepResult:
    """:func:`run_sweep` with counts of computed and reused points and the wall time; ``log``
    receives one line per notable event (a damaged chunk that is recomputed)."""
    t0 = time.perf_counter()
    if resume and force:
        raise SweepError("resume and force contradict each other: resume continues an interrupted run's parts, "
                         "force discards them")
    path = Path(out) if out is not None else None
    if path is None:
        return _run(cfg, None, jobs, resume, force, progress, log, t0)
    check_output(path, force=True)  # a directory or a file in the way: before any work
    check_output_name(path)
    created = [d for d in path.parents if not d.exists()]  # innermost first: the folders this run makes
    try:
        with OutputLock(path):  # a second writer of the same output stops here
            return _run(cfg, path, jobs, resume, force, progress, log, t0)
    except BaseException:
        for d in created:  # a run refused or stopped before its first chunk leaves no empty folder
            try:
                d.rmdir()
            except OSError:  # not empty (kept parts) or gone
                break
        raise


def _run(cfg, path, jobs, resume, force, progress, log, t0) -> SweepResult:
    if path is not None:
        if path.exists() and not force:
            raise SweepError(f"{path}: output exists; use --force to replace it")
        pdir = parts_dir(path)
        if pdir.exists() and not (force or resume):
            raise SweepError(f"{pdir}: an interrupted run left parts here; use --resume to continue "
                             f"it or --force to start over")
    units = _units(cfg)
    executor = Executor(cfg, jobs, _n_points(units))
    with executor:  # workers start now and warm up while the points and the road are built
        executor.warm_up(ChunkContext(cfg.simulation.method, cfg.vehicle_obj, cfg.simulation.t_settle))
        checked = _preflights(units)  # everything that can be checked, before anything is created
        total = sum(pre.grid.size for pre in checked)
        digests = _unit_digests(cfg, units)
        fp = fingerprint(cfg, digests)
        done, counts = None, {}
        pdir = None
        if path is not None:
            pdir = parts_dir(path)
            if pdir.exists() and force:
                shutil.rmtree(pdir)
            if resume and pdir.exists():
                done, counts = read_parts(pdir, fp, cfg, checked[0].grid.column_names, total, digests, log)
            pdir.mkdir(parents=True, exist_ok=True)
            write_text_atomic(pdir / MANIFEST, json.dumps({"fingerprint": fp, "total": total, "version": __version__,
                                                           "config": numeric_config(cfg), "inputs": digests,
                                                           "source": source_digest()}))
        try:
            return _sweep(cfg, units, executor, checked, total, path, pdir, done, counts, t0, progress, digests)
        except WorkerLost:
            raise  # the command line says what is kept and how to resume
        except EnvironmentFailure as exc:
            raise EnvironmentFailure(f"{exc}; the finished chunks are kept in {pdir}, rerun with --resume") from None


def sweep_plan(cfg: StudyConfig, jobs: int | None = None) -> WorkerPlan:
    """The workers and backend a sweep of ``cfg`` (every scenario) runs on: what the run header says."""
    return worker_plan(cfg, jobs, _n_points(_units(cfg)))


def _n_points(units: list[_Unit]) -> int:
    return sum(sweep_size(u.config)["total"] for u in units)


@dataclass(frozen=True)
class _Unit:
    """A config to sweep on its own road: the config itself, or one of its scenarios."""

    config: StudyConfig
    scenario: object = None  # suspsweep.scenarios.Scenario


def _units(cfg: StudyConfig) -> list[_Unit]:
    from suspsweep.config import scenarios_of

    scen = scenarios_of(cfg)
    return [_Unit(s.config, s) for s in scen] if scen else [_Unit(cfg)]


def _assignment_dtype(values: list) -> str:
    """The column type of a scenario key over all scenarios, as one concatenated column had it:
    text stays text, numbers take the type that holds them all."""
    if all(isinstance(v, str) for v in values):
        return "object"
    return str(np.array(values).dtype)


def _preflights(units: list[_Unit]) -> list[Preflight]:
    """Every unit's :func:`preflight` (points numbered across all, its road, its stability flags);
    a scenario's grid carries its ``scenario_id`` and assignments as constant columns."""
    keys = list(units[0].scenario.assignments) if units[0].scenario is not None else []
    dtypes = {k: _assignment_dtype([u.scenario.assignments[k] for u in units]) for k in keys}
    out, offset = [], 0
    for u in units:
        constants = ()
        if u.scenario is not None:
            constants = (("scenario_id", u.scenario.index, "int64"),
                         *((k, v, dtypes[k]) for k, v in u.scenario.assignments.items()))
        pre = preflight(u.config, offset, constants)
        offset += pre.grid.size
        out.append(pre)
    return out


def _chunk_specs(pre: Preflight, size: int, done: np.ndarray | None) -> list[ChunkSpec]:
    """The chunks of one unit: consecutive ranges of ``size`` point ids, less the points ``done``
    (a resume): a range partly done is a chunk of the ids left, one wholly done is none."""
    grid, specs = pre.grid, []
    for first in range(grid.start, grid.start + grid.size, size):
        stop = min(first + size, grid.start + grid.size)
        flags = None if pre.flags is None else pre.flags[first - grid.start:stop - grid.start]
        if done is None or not done[first:stop].any():
            specs.append(ChunkSpec(first, stop, None, flags))
            continue
        left = np.flatnonzero(~done[first:stop])
        if len(left):
            ids = first + left.astype(np.int64)
            specs.append(ChunkSpec(int(ids[0]), int(ids[-1]) + 1, ids, None if flags is None else flags[left]))
    return specs


def _unit_digests(cfg: StudyConfig, units: list[_Unit]) -> dict:
    if units[0].scenario is None:
        return input_digests(cfg)
    out = {}
    for u in units:
        for key, d in input_digests(u.config).items():
            out[f"scenarios[{u.scenario.index}].{key}"] = d
    return out


def _sweep(cfg, units, executor, checked, total, path, pdir, done, counts, t0, progress, digests) -> SweepResult:
    reused = 0 if done is None else int(done.sum())
    n_todo = total - reused
    held: list[pa.Table] = []  # a sweep in memory only: the chunks, assembled at the end
    state = {"done": reused}
    if progress:
        progress(state["done"], total)

    def on_chunk(columns: dict) -> None:
        table = arrow_table(columns)
        if pdir is not None:  # written to its part file and dropped: the results file is written from the parts
            ids = columns["point_id"]
            chunk = write_table_atomic(table, pdir / f"chunk-{int(ids[0]):09d}-{uuid.uuid4().hex[:8]}.parquet")
            record_part(pdir, chunk, ids)
            add_counts(counts, columns["model"], columns["status"])
        else:
            held.append(table)
        state["done"] += table.num_rows
        if progress:
            progress(state["done"], total)

    simulating = 0.0
    for u, pre in zip(units, checked):  # one context (vehicle, road, grid) per scenario; chunks never mix scenarios
        c = u.config
        specs = _chunk_specs(pre, executor.chunk_size, done)
        if not specs:
            continue
        ctx = make_context(c.simulation.method, c.vehicle_obj, c.simulation.t_settle,
                           white_velocity_q(c) if c.simulation.method == "exact" else None, pre.road, pre.replicas,
                           c.simulation.road_batches, pre.grid)
        t_run = time.perf_counter()
        executor.run(ctx, specs, on_chunk)
        simulating += time.perf_counter() - t_run
    t_write = time.perf_counter()
    roads = {(u.scenario.index if u.scenario is not None else -1): pre.road for u, pre in zip(units, checked)}
    if path is None:
        table = assemble(held)
        if table.num_rows != total:  # pragma: no cover - would be a bug
            raise RuntimeError(f"sweep produced {table.num_rows} of {total} points")
        by_status = _status_counts(table)
    else:
        table = None
        meta = provenance(cfg, roads[min(roads)], digests, units[0].config)  # the road entry: the first unit's
        if units[0].scenario is not None:  # the road entry is scenario 0's; each scenario's own below
            meta["scenarios"] = [{"scenario_id": u.scenario.index, "assignments": u.scenario.assignments,
                                  "road_seed": getattr(u.config.road, "seed", None),
                                  "road": dict(roads[u.scenario.index].info) if roads[u.scenario.index] is not None
                                  else {"q": white_velocity_q(u.config)}} for u in units]
        # what `info` says without reading a row: points per model (config order) and status (most first)
        kinds = list(dict.fromkeys(b.kind for b in checked[0].grid.blocks))
        meta["counts"] = most_first({k: counts.get(k, {}) for k in kinds})
        by_status: dict[str, int] = {}
        for per_model in counts.values():
            for k, v in per_model.items():
                by_status[k] = by_status.get(k, 0) + v
        names = checked[0].grid.column_names + list(METRICS)

        def commit(tmp, final):  # one step to a signal: a stop after it finds the run complete
            with HeldSignals():
                os.replace(tmp, final)
                shutil.rmtree(pdir, ignore_errors=True)

        # a stop while the file is written (seconds to minutes for a large study) acts at once: the
        # temporary file goes, the parts stay for --resume
        executor.signals.check()
        executor.signals.restore()
        write_tables_atomic(merged_parts(pdir, total), path, meta, units_of(names + [f"{m}_se" for m in RMS_METRICS]),
                            commit)
    t_end = time.perf_counter()
    phases = {"prepare": t_write - t0 - simulating, "simulate": simulating, "write": t_end - t_write}
    return SweepResult(table, path, n_todo, reused, t_end - t0, phases, executor.plan, by_status)
