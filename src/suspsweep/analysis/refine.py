"""Front-focused refinement of a sweep: new points only where the Pareto front is.

Orchestration. Each model kind is refined in its own grid (the config of the source results):
the level-0 lattice is the grid's axes, level ``l`` bisects every axis ``l`` times. At each level,
every cell of the current lattice that has a front point among its corners is split at the
midpoints of its axes; only the sub-lattice points not computed yet are simulated, on the same
road and with the same method as the source sweep (the sweep kernels, so a point's numbers are
those a brute-force grid would give it). docs/sweep.md, "Refinement", says when this can miss a
part of the front.

With ``extend``, a front end (comfort- or safety-optimal point) that lies on a bound of the grid
moves that bound outward by one grid step at a time, never past a parameter's physical range
(:data:`suspsweep.physics.models.PARAMS`), a ``bounds:`` limit of the model's config entry, or a model
that is not stable.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Callable

import numpy as np
import pandas as pd

from suspsweep import __version__
from suspsweep.config import StudyConfig, axis_values
from suspsweep.errors import SuspsweepError
from suspsweep.physics.models import PARAMS, resolve_columns
from suspsweep.analysis.pareto import REFERENCE_RULE, front_mask, fronts_reference, hypervolume
from suspsweep.files.storage import (OutputLock, check_output, provenance_stamp, sha256_of, write_parquet_atomic,
                                     write_text_atomic)
from suspsweep.errors import RefineError

MAX_EXTENSIONS = 25  # per model and bound: a guard, far beyond any sensible grid
#: most refinement levels: level 16 splits each grid step into 65,536 (far below float resolution,
#: far beyond any front's detail)
MAX_LEVELS = 16


# --- pure helpers -----------------------------------------------------------------------------------

def bisect_values(values: np.ndarray, times: int) -> np.ndarray:
    """An axis bisected ``times`` times: midpoints inserted between all neighbours, repeatedly."""
    v = np.asarray(values, dtype=float)
    for _ in range(times):
        mids = 0.5 * (v[:-1] + v[1:])
        out = np.empty(2 * v.size - 1)
        out[0::2], out[1::2] = v, mids
        v = out
    return v


# --- state of one model's refinement ---------------------------------------------------------------

@dataclass
class ModelState:
    kind: str
    axes: list[str]
    base: dict[str, np.ndarray]          # level-0 axis values (extended in place by --extend)
    bounds: dict[str, tuple[float, float]]
    ref: np.ndarray | None = None
    history: list[dict] = field(default_factory=list)


def _source_config(meta: dict, path: Path) -> StudyConfig:
    from suspsweep.files.results import config_of

    try:
        return config_of(meta, path, f"{path} (provenance)")
    except SuspsweepError as exc:
        raise RefineError(str(exc)) from None


def load_source(path: str | Path) -> tuple[pd.DataFrame, dict, StudyConfig]:
    """A sweep results file to refine, its provenance and the config that computed it."""
    from suspsweep.files.results import load_results

    path = Path(path)
    df, meta = load_results(path)  # a fronts file, a damaged or an all-unstable one is refused here
    if not meta:
        raise RefineError(f"{path}: has no suspsweep provenance; refine needs the config it was computed with")
    if "point_id" not in df.columns:
        raise RefineError(f"{path}: not sweep results (no column 'point_id')")
    if "scenario_id" in df.columns:
        raise RefineError(f"{path}: is a scenario sweep; refine one scenario's config instead "
                          "(its scenarios have grids of their own)")
    return df, meta, _source_config(meta, path)


@dataclass
class RefineResult:
    """The source rows plus every new point (``level``: 0 source grid and its extensions, 1, 2, ...),
    what happened at each level, and the bound reports."""

    frame: pd.DataFrame
    models: dict[str, list[dict]]
    reports: list[str]
    simulated: int
    seconds: float = 0.0
    #: the hypervolume reference point, one value per objective (:func:`suspsweep.analysis.pareto.fronts_reference`)
    reference: dict[str, float] = field(default_factory=dict)

    def to_pandas(self) -> pd.DataFrame:
        return self.frame


class _Runner:
    """Simulates sets of new points of a model with the source's method, road and vehicle (the
    sweep's executor and worker), numbering them after the source's points; keeps finished
    batches in a part directory so that ``resume`` reuses them."""

    def __init__(self, cfg: StudyConfig, source: pd.DataFrame, jobs: int | None, pdir: Path | None,
                 progress: Callable[[int, int], None] | None = None, log: Callable[[str], None] | None = None):
        from suspsweep.engine.inputs import build_road, replicate_roads
        from suspsweep.engine.inputs import white_velocity_q
        from suspsweep.engine.worker import make_context

        self.cfg, self.jobs, self.pdir = cfg, jobs, pdir
        self.vehicle = cfg.vehicle_obj
        self.param_columns = [c for c in source.columns if c in PARAMS]
        self.next_id = int(source["point_id"].max()) + 1 if len(source) else 0
        exact = cfg.simulation.method == "exact"
        self.road = None if exact else build_road(cfg)
        self.ctx = make_context(cfg.simulation.method, self.vehicle, cfg.simulation.t_settle,
                                white_velocity_q(cfg) if exact else None, self.road,
                                () if exact else replicate_roads(cfg), cfg.simulation.road_batches)
        self.batch = 0
        self.simulated = 0
        self.progress = progress
        self.log = log

    def stability(self, kind: str, given: dict[str, np.ndarray]) -> np.ndarray:
        """Whether each point is a stable model (and, for RK4, within the step limit)."""
        from suspsweep.physics.linear import step_check_columns

        n = len(next(iter(given.values())))
        p = resolve_columns(self.vehicle, kind, given, n)
        # the exact path has no step: dt = 0 puts every point inside RK4's region
        stable, first, _ = step_check_columns(self.vehicle, kind, p, n, self.road.dt if self.road is not None else 0.0)
        ok = stable.copy()
        if first is not None:  # outside RK4's stability region from this point on: not usable
            ok[first:] = False
        return ok

    def run(self, kind: str, given: dict[str, np.ndarray], level: int) -> pd.DataFrame:
        from suspsweep.errors import StepSizeError
        from suspsweep.engine.evaluation import stable_columns
        from suspsweep.files.storage import arrow_table
        from suspsweep.engine.executor import chunks, Executor
        from suspsweep.engine.sweep import assemble
        from suspsweep.engine.worker import STABLE

        n = len(next(iter(given.values())))
        self.batch += 1
        cached = self._cached(kind, given, n)
        if cached is not None:
            self.next_id += n
            return cached
        p = resolve_columns(self.vehicle, kind, given, n)
        cols = {"point_id": np.arange(self.next_id, self.next_id + n, dtype=np.int64),
                "model": np.full(n, kind, dtype=object)}
        for c in self.param_columns:
            cols[c] = p.get(c, np.full(n, math.nan))
        self.next_id += n
        if self.road is not None:
            try:
                cols[STABLE] = stable_columns(self.vehicle, kind, p, n, self.road.dt)
            except StepSizeError as exc:
                raise RefineError(f"{self.cfg.source}: {exc}") from None
        else:
            cols[STABLE] = np.ones(n, dtype=bool)
        tables = []
        start = self.simulated

        def on_chunk(columns):
            tables.append(arrow_table(columns))
            if self.progress:  # points simulated so far, of those planned up to this batch
                self.progress(start + sum(t.num_rows for t in tables), start + n)

        executor = Executor(self.cfg, self.jobs, n)
        with executor:
            executor.run(self.ctx, chunks(cols, executor.chunk_size), on_chunk)
        out = assemble(tables).to_pandas()
        out["level"] = np.int64(level)
        self.simulated += n
        if self.pdir is not None:
            from suspsweep.engine.parts import record_part

            batch = write_parquet_atomic(out, self.pdir / f"batch-{self.batch:04d}.parquet")
            record_part(self.pdir, batch, out["point_id"].tolist())
        return out

    def batch_columns(self) -> list[str]:
        """The columns of every batch file, in order."""
        from suspsweep.physics.metrics import METRICS

        return ["point_id", "model", *self.param_columns, *METRICS, "level"]

    def _cached(self, kind: str, given: dict[str, np.ndarray], n: int) -> pd.DataFrame | None:
        """The finished batch of this step, when its file is there and can be trusted (the checks of
        ``run``'s chunks: recorded checksum, columns, point ids); a damaged one is deleted, said, and
        recomputed."""
        from suspsweep.engine.parts import part_records, verify_part

        if self.pdir is None:
            return None
        f = self.pdir / f"batch-{self.batch:04d}.parquet"
        if not f.is_file():
            return None
        rec = part_records(self.pdir).get(f.name)
        table, why = verify_part(f, rec, self.batch_columns(), expected_ids=range(self.next_id, self.next_id + n),
                                 of="refinement")
        if table is None:
            say = self.log or (lambda message: None)
            say(f"{f}: damaged batch: {why}; its {n} points are recomputed" if why is not None else
                f"{f}: written just before the interruption but not recorded; its {n} points are recomputed")
            f.unlink(missing_ok=True)
            return None
        frame = table.to_pandas()
        same = (len(frame) == n and set(frame["model"]) == {kind}
                and all(np.array_equal(frame[a].to_numpy(), v) for a, v in given.items()))
        if not same:  # not this batch (the options changed under a resume): recompute
            for g in self.pdir.glob("batch-*.parquet"):
                if g.name >= f.name:
                    g.unlink(missing_ok=True)
            return None
        return frame


def _key(frame: pd.DataFrame, axes: list[str]) -> set[tuple]:
    return set(map(tuple, frame[axes].to_numpy(dtype=float).tolist()))


def _front(frame: pd.DataFrame, objectives: list[str], feasible_only: bool = False) -> pd.DataFrame:
    ok = frame[frame["status"] == "ok"].dropna(subset=objectives)
    if feasible_only:
        ok = ok[ok["safety_ok"].astype(bool) & ok["travel_ok"].astype(bool)]
    return ok[front_mask(ok[objectives].to_numpy())] if len(ok) else ok


def _end_reports(state: ModelState, front: pd.DataFrame, objectives: list[str]) -> list[tuple[str, str, str, float]]:
    """``(end, axis, side, value)`` for each front end on a bound of the (extended) level-0 grid."""
    out = []
    if front.empty:
        return out
    x, y = objectives[0], objectives[-1]
    for end, row in (("comfort-optimal", front.loc[front[y].idxmin()]), ("safety-optimal", front.loc[front[x].idxmin()])):
        for a in state.axes:
            v, vals = float(row[a]), state.base[a]
            if vals.size < 2:
                continue
            if v == vals.min():
                out.append((end, a, "lower", v))
            elif v == vals.max():
                out.append((end, a, "upper", v))
    return out


def _limit_allows(state: ModelState, axis: str, value: float) -> str | None:
    """Why ``value`` is not allowed for ``axis`` (None when it is)."""
    spec = PARAMS[axis]
    if (value <= spec.low) if spec.low_open else (value < spec.low):
        return f"{axis} must be {'>' if spec.low_open else '>='} {spec.low:g}"
    if value > spec.high:
        return f"{axis} must be <= {spec.high:g}"
    if axis in state.bounds:
        low, high = state.bounds[axis]
        if not low <= value <= high:
            return f"bounds.{axis} is [{low:g}, {high:g}]"
    return None


def _slab(state: ModelState, axis: str, value: float) -> dict[str, np.ndarray]:
    """Every level-0 lattice point with ``axis`` at ``value``."""
    axes_vals = [np.array([value]) if a == axis else state.base[a] for a in state.axes]
    mesh = np.meshgrid(*axes_vals, indexing="ij")
    return {a: m.ravel() for a, m in zip(state.axes, mesh)}


def _candidates(state: ModelState, front: pd.DataFrame, evaluated: set[tuple], level: int) -> tuple[list[tuple], list[int]]:
    """New points of level ``level + 1`` around the front points of level ``level``, with each
    one's distance (lattice steps of the new level, max norm) to the nearest front point."""
    fine = [bisect_values(state.base[a], level + 1) for a in state.axes]
    coarse = [bisect_values(state.base[a], level) for a in state.axes]
    best: dict[tuple, int] = {}
    for _, row in front.iterrows():  # a few dozen front points per level, not the sweep's points
        ranges, centre = [], []
        for a, c, f in zip(state.axes, coarse, fine):
            i = int(np.searchsorted(c, float(row[a])))
            if i >= c.size or c[i] != float(row[a]):
                break  # a point off the lattice (should not happen): no cells around it
            lo, hi = max(0, 2 * i - 2), min(f.size - 1, 2 * i + 2)
            ranges.append(range(lo, hi + 1))
            centre.append(2 * i)
        else:
            for idx in itertools.product(*ranges):
                d = max(abs(j - c) for j, c in zip(idx, centre))
                if idx not in best or d < best[idx]:
                    best[idx] = d
    pts, dist = [], []
    for idx in sorted(best, key=lambda t: (best[t], t)):
        values = tuple(float(f[j]) for f, j in zip(fine, idx))
        if values not in evaluated:
            pts.append(values)
            dist.append(best[idx])
    return pts, dist


def _fingerprint(source_path: Path, options: dict) -> str:
    from suspsweep.engine.provenance import source_digest  # the package's own code: an edit between kill and resume is a new refinement

    blob = json.dumps({"source": sha256_of(source_path), "options": options, "version": __version__,
                       "code": source_digest()}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def refine(source_path: str | Path, *, objectives: list[str], levels: int = 2, budget: int | None = None,
           tol: float = 1e-4, extend: bool = False, jobs: int | None = None, out: str | Path | None = None,
           resume: bool = False, force: bool = False, log: Callable[[str], None] | None = None,
           progress: Callable[[int, int], None] | None = None, feasible_only: bool = False) -> RefineResult:
    """Refine the fronts of a sweep results file.

    Parameters
    ----------
    source_path : path
        Results Parquet of ``suspsweep run`` (its provenance holds the config).
    objectives : list of str
        Minimised columns, e.g. ``["fdyn_rms", "zc_iso_rms"]`` [N, m/s^2].
    levels : int
        Refinement levels (1 to :data:`MAX_LEVELS`); stops earlier when every model's hypervolume
        changed by less than ``tol`` (relative, 0 to 1) in a level, or when ``budget`` new points
        are spent. The points the levels may plan (each model's grid bisected ``levels`` times, or
        ``budget``) must not exceed the source config's ``execution.max_points``.
    budget : int, optional
        Most new points in all, shared by the models: within a level the candidates nearest to a
        front point (in lattice steps) go first, whichever model they belong to.
    feasible_only : bool
        Fronts (and so the refined cells and the ends that ``extend`` follows) of the points that
        pass ``safety_ok`` and ``travel_ok`` only.
    extend : bool
        Move grid bounds that a front end lies on outward first (one grid step at a time).
    jobs, out, resume, force, progress
        As for :func:`suspsweep.engine.sweep.run_sweep`; ``out`` is written atomically with provenance;
        ``progress(done, total)`` counts new points (the total grows level by level).

    Returns
    -------
    RefineResult
        ``frame``: the source rows and the new ones, with a ``level`` column.
    """
    import time

    t0 = time.perf_counter()
    source_path = Path(source_path)
    if levels < 1:
        raise RefineError(f"--levels must be at least 1, got {levels}")
    if levels > MAX_LEVELS:
        raise RefineError(f"--levels must be at most {MAX_LEVELS}, got {levels}")
    if not (math.isfinite(tol) and 0 <= tol < 1):
        raise RefineError(f"--tol must be a relative change from 0 to below 1, got {tol:g}")
    if budget is not None and budget < 1:
        raise RefineError(f"--budget must be at least 1, got {budget}")
    df, meta, cfg = load_source(source_path)
    _check_plan(cfg, levels, budget, source_path)
    missing = [o for o in objectives if o not in df.columns]
    if missing:
        from suspsweep.errors import did_you_mean

        raise RefineError(f"{source_path}: no column {missing[0]!r} to use as an objective"
                          f"{did_you_mean(missing[0], df.columns)}")
    from suspsweep.files.results import require_columns, require_finite

    require_columns(df, source_path, objectives, numeric=True)
    require_finite(df, source_path, objectives)
    path = Path(out) if out is not None else None
    if path is None:
        return _refine(df, meta, cfg, source_path, objectives, levels, budget, tol, extend, jobs, None, log, t0,
                       progress, feasible_only)
    check_output(path, force=True)
    with OutputLock(path):
        if path.exists() and not force:
            raise RefineError(f"{path}: output exists; use --force to replace it")
        from suspsweep.engine.parts import parts_dir

        pdir = parts_dir(path)
        options = {"objectives": objectives, "levels": levels, "budget": budget, "tol": tol, "extend": extend,
                   **({"feasible_only": True} if feasible_only else {})}
        fp = _fingerprint(source_path, options)
        if pdir.exists():
            if not (resume or force):
                raise RefineError(f"{pdir}: an interrupted refinement left parts here; use --resume or --force")
            man = pdir / "manifest.json"
            try:
                found = json.loads(man.read_text(encoding="utf-8")).get("fingerprint")
            except (OSError, ValueError):
                found = None
            if force or found != fp:
                if resume and not force and found is not None:
                    raise RefineError(f"{pdir}: parts were computed from another source or other options; "
                                      "run with --force to start over")
                shutil.rmtree(pdir)
        from suspsweep.errors import EnvironmentFailure

        try:
            pdir.mkdir(parents=True, exist_ok=True)
            write_text_atomic(pdir / "manifest.json", json.dumps({"fingerprint": fp, "version": __version__}))
            res = _refine(df, meta, cfg, source_path, objectives, levels, budget, tol, extend, jobs, pdir, log, t0,
                          progress, feasible_only)
        except BaseException as exc:
            if not any(pdir.glob("batch-*.parquet")):  # nothing to resume: leave no part directory
                shutil.rmtree(pdir, ignore_errors=True)
            elif isinstance(exc, EnvironmentFailure):
                raise EnvironmentFailure(f"{exc}; the finished batches are kept in {pdir}, rerun with --resume") from None
            raise
        # the source's provenance (its config file, road, inputs) with this file's kind and versions
        prov = {**{k: v for k, v in meta.items() if k != "counts"},  # the source's counts are not this file's
                **provenance_stamp("refined_results", cfg, with_config=False),
                "source": meta.get("source"), "seed": meta.get("seed"),
                "refine": {"source": {"path": str(source_path), "sha256": sha256_of(source_path),
                                      "fingerprint": meta.get("fingerprint")},
                           "objectives": objectives, "levels_asked": levels, "budget": budget, "tol": tol,
                           "extend": extend, "feasible_only": feasible_only,
                           "reference": {"rule": REFERENCE_RULE + " (the source's)", "point": res.reference},
                           "models": res.models, "reports": res.reports}}
        from suspsweep.files.nomenclature import units_of

        write_parquet_atomic(res.frame, path, prov, units_of(res.frame.columns))
        shutil.rmtree(pdir, ignore_errors=True)
        return res


def _check_plan(cfg: StudyConfig, levels: int, budget: int | None, source: Path) -> None:
    """Refuse, before any work, a refinement that may plan more points than ``execution.max_points``:
    ``budget`` if given, else every model's grid bisected ``levels`` times (the most it can add)."""
    limit = cfg.execution.max_points
    if budget is not None:
        if budget > limit:
            raise RefineError(f"--budget {budget:,} is more than execution.max_points = {limit:,} of {source}'s config")
        return
    planned = 0
    for m in cfg.models:
        if m.grid:
            planned += math.prod((len(axis_values(v)) - 1) * 2 ** levels + 1 for v in m.grid.values())
    if planned > limit:
        raise RefineError(f"--levels {levels}: the refinement may plan up to {planned:,} points (every grid bisected "
                          f"{levels} times), more than execution.max_points = {limit:,}; give --budget N or fewer "
                          "--levels")


def _share_budget(plans: dict[str, tuple[list, list]], remaining: int) -> tuple[dict[str, list], bool]:
    """The candidates of all models that ``remaining`` points buy, nearest to a front first (ties
    taken in turn from each model); whether the budget cut any."""
    ranked = []
    for mi, (kind, (_, dist)) in enumerate(plans.items()):
        seen: dict[int, int] = {}
        for j, d in enumerate(dist):
            seen[d] = seen.get(d, 0) + 1
            ranked.append((d, seen[d], mi, j, kind))
    if len(ranked) <= remaining:
        return {kind: pts for kind, (pts, _) in plans.items()}, False
    chosen: dict[str, list[int]] = {kind: [] for kind in plans}
    for _, _, _, j, kind in sorted(ranked)[:remaining]:
        chosen[kind].append(j)
    return {kind: [plans[kind][0][j] for j in sorted(chosen[kind])] for kind in plans}, True


def _refine(df, meta, cfg, source_path, objectives, levels, budget, tol, extend, jobs, pdir, log, t0,
            progress=None, feasible_only=False) -> RefineResult:
    import time

    def _front_of(rows: pd.DataFrame) -> pd.DataFrame:
        return _front(rows, objectives, feasible_only)

    say = log or (lambda message: None)
    runner = _Runner(cfg, df, jobs, pdir, progress, log)
    frame = df.copy()
    frame["level"] = np.int64(0)
    states: dict[str, ModelState] = {}
    for m in cfg.models:
        if m.kind in states or not m.grid:
            continue
        states[m.kind] = ModelState(m.kind, list(m.grid), {a: np.sort(axis_values(m.grid[a]).astype(float)) for a in m.grid},
                                    dict(m.bounds))
    reports: list[str] = []
    remaining = budget

    def rows_of(kind):
        return frame[frame["model"] == kind]

    # one reference for every model and level, by the rule `pareto` applies to the source file
    source_fronts = [_front_of(rows_of(k)) for k in frame["model"].unique()]
    source_fronts = [f for f in source_fronts if not f.empty]
    ref = fronts_reference(pd.concat(source_fronts), objectives) if source_fronts else None
    for kind, st in states.items():
        front = _front_of(rows_of(kind))
        if front.empty:
            reports.append(f"{kind}: no {'feasible ' if feasible_only else ''}ok points, nothing to refine")
            continue
        st.ref = ref
        st.history.append({"level": 0, "points": int(len(rows_of(kind))), "new": 0, "front": int(len(front)),
                           "hypervolume": hypervolume(front[objectives].to_numpy(), st.ref)})
        # a front end on a bound of the grid: report it, and with --extend move the bound
        blocked: set[tuple[str, str]] = set()
        for _ in range(MAX_EXTENSIONS * 2 * len(st.axes)):
            ends = [e for e in _end_reports(st, front, objectives) if (e[1], e[2]) not in blocked]
            if not ends:
                break
            end, axis, side, value = ends[0]
            where = f"{kind}: the {end} end lies on {axis} = {value:g}, the {side} bound"
            if not extend:
                reports.append(where)
                blocked.add((axis, side))
                continue
            vals = st.base[axis]
            step = (vals[1] - vals[0]) if side == "lower" else (vals[-1] - vals[-2])
            new = float(vals[0] - step) if side == "lower" else float(vals[-1] + step)
            # a grid step taken again and again drifts (0.8 - 0.1 = 0.7000000000000001): keep 12 digits
            new = 0.0 if abs(new) < 1e-9 * abs(step) else float(f"{new:.12g}")
            why = _limit_allows(st, axis, new)
            slab = _slab(st, axis, new)
            if why is None and not runner.stability(kind, slab).all():
                why = "the model is not stable (or not within the RK4 step) there"
            if why is not None or (remaining is not None and remaining < len(slab[axis])):
                reports.append(f"{where}; not extended to {new:g}: {why or 'the budget is spent'}")
                blocked.add((axis, side))
                continue
            added = runner.run(kind, slab, 0)
            if remaining is not None:
                remaining -= len(added)
            frame = pd.concat([frame, added], ignore_index=True)
            st.base[axis] = np.sort(np.append(vals, new))
            front = _front_of(rows_of(kind))
            say(f"{kind}: extended {axis} to {new:g} ({len(added)} points)")
        if extend:  # ends still on a bound that no limit explains: the guard on extensions stopped them
            for end, axis, side, value in _end_reports(st, front, objectives):
                if (axis, side) not in blocked:
                    reports.append(f"{kind}: after {MAX_EXTENSIONS} extensions the {end} end still lies on "
                                   f"{axis} = {value:g}, the {side} bound")
    # refinement levels
    done = {k: False for k in states}
    for level in range(levels):
        plans = {}
        for kind, st in states.items():
            if done[kind] or st.ref is None:
                continue
            rows = rows_of(kind)
            plans[kind] = _candidates(st, _front_of(rows), _key(rows, st.axes), level)
        spent_all = False
        if remaining is not None:
            chosen, spent_all = _share_budget(plans, remaining)
        else:
            chosen = {kind: pts for kind, (pts, _) in plans.items()}
        for kind, pts in chosen.items():
            st = states[kind]
            if pts:
                given = {a: np.array([p[i] for p in pts]) for i, a in enumerate(st.axes)}
                added = runner.run(kind, given, level + 1)
                frame = pd.concat([frame, added], ignore_index=True)
                if remaining is not None:
                    remaining -= len(added)
            rows = rows_of(kind)
            front = _front_of(rows)
            hv = hypervolume(front[objectives].to_numpy(), st.ref)
            prev = st.history[-1]["hypervolume"]
            st.history.append({"level": level + 1, "points": int(len(rows)), "new": len(pts), "front": int(len(front)),
                               "hypervolume": hv})
            say(f"{kind}: level {level + 1}: {len(pts)} new points, front {len(front)}, hypervolume {hv:.6g}")
            if not pts or (prev > 0 and abs(hv - prev) / prev < tol):
                done[kind] = True
        if spent_all or all(done.values()) or remaining == 0:
            break
    frame = frame.sort_values("point_id", kind="stable").reset_index(drop=True)
    return RefineResult(frame, {k: st.history for k, st in states.items()}, reports, runner.simulated,
                        time.perf_counter() - t0, dict(zip(objectives, map(float, ref))) if ref is not None else {})
