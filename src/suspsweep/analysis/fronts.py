"""Post-processing of sweep results: fronts with provenance, optimal settings, frequency-response curves.

Orchestration between :mod:`suspsweep.analysis.pareto` (numerics), :mod:`suspsweep.files.storage` (files) and
:mod:`suspsweep.plots` (pictures); the CLI and the report call these.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from suspsweep.physics import linear
from suspsweep.config import axis_values
from suspsweep.errors import did_you_mean
from suspsweep.physics.models import params_of_row
from suspsweep.analysis.pareto import DEFAULT_X, DEFAULT_Y, gains_against_reference, front_extremes, pareto_fronts
from suspsweep.files.nomenclature import units_of
from suspsweep.errors import StorageError
from suspsweep.files.storage import display_path, provenance_stamp, write_parquet_atomic
from suspsweep.physics.vehicle import Vehicle
from suspsweep.files.results import RELATIVE_TO_FILE, config_of, load_results, recorded_path, relative_to_file, require_columns, select_scenario


def describe_closed_loop(cfg) -> dict:
    """What ``suspsweep compare`` would do with a closed-loop config: its controllers (the models,
    with fixed gains where given), the plant (car, actuator, damper, buffers), the road and speeds,
    the sweep its adaptation maps come from, and the output prefix."""
    import math

    sim, hyb, veh = cfg.simulation, cfg.hybrid, cfg.vehicle
    speeds = list(cfg.compare.speeds_kmh) or [getattr(cfg.road, "speed_kmh", math.nan)]
    controllers = [{"kind": m.kind, "params": {k: axis_values(v).tolist() for k, v in (m.grid or {}).items()}}
                   for m in cfg.models]
    road = cfg.road.kind + (f" {cfg.road.file}" if getattr(cfg.road, "file", None) else "")
    return {"kind": "config", "name": "a closed-loop comparison config (suspsweep compare)",
            "rows": len(controllers) * len(speeds), "closed_loop": {
                "controllers": controllers, "speeds_kmh": speeds, "road": road,
                "vehicle": {k: getattr(veh, k) for k in ("mc", "mw", "cw", "fc_phys", "Dc_phys")},
                "actuator": {"bandwidth_hz": hyb.actuator.bandwidth_hz, "stroke": hyb.actuator.stroke},
                "damper": {"response_time": hyb.damper.response_time, "band_scale": hyb.damper.band_scale,
                           "unlimited": hyb.damper.unlimited},
                "buffers": {"gap": hyb.buffers.gap, "k": hyb.buffers.k},
                "adaptation": {"sweep": hyb.adaptation.sweep, "method": hyb.adaptation.method}},
            "method": sim.method, "steps": int(round(sim.duration / sim.dt)) if sim.method == "rk4" else None,
            "dt": sim.dt, "duration": sim.duration, "road": road, "points_per_model": {}, "scenarios": [],
            "output": str(cfg.resolve_path(cfg.compare.output)) if cfg.compare.output else None}


def optimal_settings(fronts: pd.DataFrame, x: str = DEFAULT_X, y: str = DEFAULT_Y) -> dict[str, dict]:
    """Per model: the comfort-optimal (q = 0) and safety-optimal (q = 2) parameters and values."""
    out = {}
    for model, g in fronts.groupby("model", sort=False):
        c, s = front_extremes(g, x, y)
        out[model] = {"comfort": params_of_row(c), "safety": params_of_row(s),
                      "comfort_point": {x: float(c[x]), y: float(c[y])},
                      "safety_point": {x: float(s[x]), y: float(s[y])}}
        if f"{x}_se" in g.columns and f"{y}_se" in g.columns:  # replicated runs: the standard errors too
            out[model]["comfort_se"] = {x: float(c[f"{x}_se"]), y: float(c[f"{y}_se"])}
            out[model]["safety_se"] = {x: float(s[f"{x}_se"]), y: float(s[f"{y}_se"])}
    return out


def with_se(name: str, value: float, se: float | None = None) -> str:
    """``name=value unit``, ``name=value ± se unit`` when a standard error is known (a replicated
    run's ``<name>_se``; units from :mod:`suspsweep.files.nomenclature`, none for a dimensionless one)."""
    from suspsweep.files.nomenclature import unit_of

    unit = unit_of(name)
    unit = f" {unit}" if unit and unit != "-" else ""
    if se is None or not math.isfinite(se):
        return f"{name}={value:.4g}{unit}"
    shown = f"{float(f'{se:.2g}'):g}"  # two significant digits, no exponent below 1e6 (120, not 1.2e+02)
    return f"{name}={value:.4g} ± {shown}{unit}"


def make_fronts(results: pd.DataFrame, meta: dict, source: str | Path, *, x: str = DEFAULT_X,
                y: str = DEFAULT_Y, extra: list[str] | None = None, by: str | list[str] = "model",
                feasible_only: bool = False) -> tuple[pd.DataFrame, dict]:
    """Fronts of a results table and the provenance to store with them."""
    from suspsweep.analysis.pareto import by_columns

    objectives = [x, y] + [c for c in (extra or []) if c not in (x, y)]
    missing = [c for c in objectives + by_columns(by) if c not in results.columns]
    if missing:
        raise StorageError(f"{source}: no column {missing[0]!r}{did_you_mean(missing[0], results.columns)} "
                           f"(columns: {', '.join(map(str, results.columns))})")
    require_columns(results, source, objectives, numeric=True)
    fronts = pareto_fronts(results, objectives, by=by, feasible_only=feasible_only)
    return fronts, fronts_provenance(meta, source, objectives, by, feasible_only)


def fronts_provenance(meta: dict, source: str | Path, objectives: list[str], by, feasible_only: bool) -> dict:
    """The provenance a fronts file stores: how its fronts were built and the results' own."""
    return {**provenance_stamp("fronts"), "source": display_path(source), "objectives": objectives, "by": by,
            "feasible_only": feasible_only, "config": meta.get("config"), "fingerprint": meta.get("fingerprint"),
            "seed": meta.get("seed"), "road": meta.get("road")}


@dataclass
class FrontScan:
    """What :func:`scan_fronts` read of a results file besides its fronts: rows, statuses, the groups
    with an ``ok`` point, and (when asked) a thinned cloud of every group's ``ok`` points."""

    rows: int
    statuses: dict
    ok_groups: list  #: group keys (tuples) with at least one ok point (feasible or not), in order of appearance
    cloud: dict | None  #: group key -> DataFrame of the objectives of every ``stride``-th point id
    stride: int


#: the most points the background cloud of a fronts plot keeps over all groups
CLOUD_POINTS = 400_000


def scan_fronts(path: str | Path, objectives, by, feasible_only: bool = False, cloud: bool = False,
                batch_rows: int | None = None) -> tuple[pd.DataFrame, dict, FrontScan]:
    """:func:`suspsweep.analysis.pareto.pareto_fronts` of a results file read a batch at a time: each
    batch's points join the fronts found so far and only the non-dominated ones are kept (a front
    of a union is the front of the union of the fronts), then the front points' full rows are read
    in a second pass. The fronts equal those of the whole file in memory, row for row; memory holds
    a batch and the fronts, never the file.

    Returns ``(fronts, provenance, scan)``.
    """
    from suspsweep.analysis.pareto import by_columns, front_mask
    from suspsweep.files.results import BATCH_ROWS, scan_results, results_schema

    import pyarrow.parquet as pq

    path = Path(path)
    objectives, by = list(objectives), by_columns(by)
    names, _ = results_schema(path, "results", ("sweep_results", "refined_results"))
    missing = [c for c in objectives + by if c not in names]
    if missing:
        raise StorageError(f"{path}: no column {missing[0]!r}{did_you_mean(missing[0], names)} "
                           f"(columns: {', '.join(map(str, names))})")
    rows = pq.ParquetFile(path).metadata.num_rows
    if "point_id" not in names:  # a table saved by hand: the batches cannot be told apart, so it is read whole
        df, meta = load_results(path)
        require_columns(df, path, objectives, numeric=True)
        result = pareto_fronts(df, objectives, by=by or None, feasible_only=feasible_only)
        ok = df[df["status"] == "ok"]
        groups = list(map(tuple, ok[by].drop_duplicates().to_numpy().tolist())) if by else [(None,)]
        cloud_of = ({(k,): g for k, g in ok.groupby(by[0], sort=False)} if cloud and by == ["model"] else None)
        return result, meta, FrontScan(rows, {str(k): int(v) for k, v in df["status"].value_counts().items()},
                                       groups, cloud_of, 1)
    stride = max(1, -(-rows // CLOUD_POINTS))
    # a plot's background per model: the front of each constant natural frequency (exact, as small
    # as a front), or for laws without one every stride-th point
    from suspsweep.physics.models import REGISTRY

    lines = {k: spec.lines[0] for k, spec in REGISTRY.items() if spec.lines and spec.lines[0] in names} if cloud else {}
    need = (["point_id", *by, *objectives, *set(lines.values())]
            + (["safety_ok", "travel_ok"] if feasible_only else []))
    meta, batches = scan_results(path, need, batch_rows=batch_rows or BATCH_ROWS)
    fronts: dict = {}  # group key -> (point ids, objectives) of its front so far
    order: dict = {}  # group key -> its position of first appearance among the ok points
    statuses: dict = {}
    seen: dict = {}  # group key -> position of first appearance among the ok points, feasible or not
    clouds: dict = {}
    for batch in batches:
        require_columns(batch, path, objectives, numeric=True)
        for k, v in batch["status"].value_counts().items():
            statuses[k] = statuses.get(k, 0) + int(v)
        ok = batch[batch["status"] == "ok"]
        if by:
            for key in ok[by].drop_duplicates().to_numpy().tolist():
                seen.setdefault(tuple(key), len(seen))
        if feasible_only:
            ok = ok[ok["safety_ok"].astype(bool) & ok["travel_ok"].astype(bool)]
        ok = ok.dropna(subset=objectives)
        point_ids, values = ok["point_id"].to_numpy(), ok[objectives].to_numpy(dtype=float)
        positions = ok.groupby(by if len(by) > 1 else by[0], sort=False).indices if by else {None: np.arange(len(ok))}
        for key, idx in positions.items():  # numpy per group: a large file has hundreds of groups per batch
            key = key if isinstance(key, tuple) else (key,)
            order.setdefault(key, len(order))
            ids_k, v_k = point_ids[idx], values[idx]
            if key in fronts:
                ids_k, v_k = np.concatenate([fronts[key][0], ids_k]), np.vstack([fronts[key][1], v_k])
            keep = front_mask(v_k)
            fronts[key] = (ids_k[keep], v_k[keep])
            if cloud:
                clouds[key] = _cloud_part(clouds.get(key), ok.iloc[idx], lines.get(key[0]), objectives[:2], stride)
    ids = np.sort(np.concatenate([f[0] for f in fronts.values()])) if fronts else np.zeros(0, np.int64)
    picked = []
    if len(ids):
        _, again = scan_results(path, batch_rows=batch_rows or BATCH_ROWS)
        for batch in again:
            sel = batch[np.isin(batch["point_id"].to_numpy(), ids)]
            if len(sel):
                picked.append(sel)
    chosen = pd.concat(picked, ignore_index=True) if picked else None
    if chosen is None:
        _, first = scan_results(path, batch_rows=1)
        empty = next(iter(first)).iloc[0:0]
        result = pareto_fronts(empty, objectives, by=by or None, feasible_only=feasible_only)
    else:
        result = pareto_fronts(chosen, objectives, by=by or None, feasible_only=feasible_only)
        if by:  # groups in the order of their first ok point in the file, as in memory
            key = list(map(tuple, result[by].to_numpy().tolist()))
            rank = np.array([order[k] for k in key])
            result = result.iloc[np.argsort(rank, kind="stable")].reset_index(drop=True)
    ok_groups = sorted(seen, key=seen.get)
    thinned = False
    if cloud:
        clouds = {k: c.assign(status="ok") for k, c in clouds.items()}
        thinned = any(k[0] not in lines and stride > 1 for k in clouds)
    return result, meta, FrontScan(rows, statuses, ok_groups, clouds if cloud else None,
                                   stride if cloud and thinned else 1)


def _cloud_part(kept: pd.DataFrame | None, ok: pd.DataFrame, line: str | None, xy: list[str], stride: int) -> pd.DataFrame:
    """A plot's background of one group so far, with a batch's ``ok`` rows: with a ``line`` column
    (``fc``) the front of each of its values (what the plot draws of them), else every
    ``stride``-th point id."""
    from suspsweep.analysis.pareto import front_mask_2d

    if line is None:
        part = ok[ok["point_id"] % stride == 0][xy]
        return part if kept is None else pd.concat([kept, part], ignore_index=True)
    both = ok[[line, *xy]] if kept is None else pd.concat([kept, ok[[line, *xy]]], ignore_index=True)
    keep = np.zeros(len(both), dtype=bool)
    for _, idx in both.groupby(line, sort=False).indices.items():
        keep[idx] = front_mask_2d(both[xy[0]].to_numpy()[idx], both[xy[1]].to_numpy()[idx])
    return both[keep]


def write_fronts(fronts: pd.DataFrame, meta: dict, path: str | Path) -> Path:
    """Write fronts with their provenance; the results path in it is stored relative to ``path``."""
    if meta.get("source") and not str(meta["source"]).startswith("<"):
        meta = {**meta, "source": relative_to_file(meta["source"], path), **RELATIVE_TO_FILE}
    return write_parquet_atomic(fronts, path, meta, units_of(fronts.columns))


def summary_table(fronts: pd.DataFrame, x: str = DEFAULT_X, y: str = DEFAULT_Y) -> pd.DataFrame:
    """Comfort- and safety-optimal values per model with gains against ``standard``."""
    return gains_against_reference(fronts, "standard", x, y)


def freqresp_curves(vehicle: Vehicle, settings: dict[str, dict], f_max: float = 30.0, n: int = 600) -> list[dict]:
    """|H zg->zc''| and |H zg->Fdyn| for each model's comfort (q = 0) and safety (q = 2) settings,
    or a ``given`` setting (labelled by its parameters only); linear models only."""
    from suspsweep.physics.models import PARAMS, label, style

    freq = np.logspace(-1.0, np.log10(f_max), n)
    curves = []
    for i, (kind, s) in enumerate(settings.items()):
        color = style(kind, i)[0]
        for which, ls, q in (("comfort", "-", 0), ("safety", "--", 2), ("given", "-", None)):
            if which not in s:
                continue
            params = s[which]
            h = linear.frequency_responses(vehicle, kind, params, freq, ("zc_acc", "fdyn"))
            acc, fdyn = np.abs(h["zc_acc"]), np.abs(h["fdyn"])
            units = {k: PARAMS[k].unit if k in PARAMS and PARAMS[k].unit != "-" else "" for k in params}
            shown = ", ".join(f"{k}={v:.3g}{' ' + units[k] if units[k] else ''}" for k, v in params.items())
            curves.append({"label": f"{label(kind)}" + (f", q={q}" if q is not None else "") + f" ({shown})",
                           "freq": freq, "acc": acc, "fdyn": fdyn, "color": color, "ls": ls, "q": q})
    return curves


def format_summary(table: pd.DataFrame, settings: dict[str, dict], x: str = DEFAULT_X, y: str = DEFAULT_Y) -> str:
    """Human-readable lines for ``suspsweep pareto`` (every value with its unit)."""
    from suspsweep.files.nomenclature import assignments_text

    lines = []
    for _, row in table.iterrows():
        model = row["model"]
        s = settings[model]
        fmt = lambda p: assignments_text(p) or "passive values"
        lines.append(f"{model}:")
        for end, pad in (("comfort", "  "), ("safety", "   ")):
            se = s.get(f"{end}_se", {})
            lines.append(f"  {end}-optimal{pad}{with_se(y, row[f'{end}_{y}'], se.get(y))}  "
                         f"{with_se(x, row[f'{end}_{x}'], se.get(x))}  ({fmt(s[end])})")
        if "comfort_gain" in table.columns and model != "standard" and not math.isnan(row["comfort_gain"]):
            lines.append(f"  vs standard: comfort-optimal {y} {-row['comfort_gain']:+.1%}, "
                         f"safety-optimal {x} {-row['safety_gain']:+.1%}")
    return "\n".join(lines)


def point_evaluator(meta: dict, kind: str):
    """``evaluate(list of params) -> list of metrics`` the way a results file was computed: RK4 on
    the same road realisation (a front point re-simulates to itself), or the exact path."""
    from suspsweep.engine.inputs import build_road
    from suspsweep.engine.evaluation import exact_point, run_points
    from suspsweep.engine.inputs import white_velocity_q

    if not meta.get("config"):
        raise StorageError("the results carry no config in their metadata; cannot re-simulate")
    cfg = config_of(meta, meta.get("source", "<results>"))
    vehicle = cfg.vehicle_obj
    if cfg.simulation.method == "exact":
        q = white_velocity_q(cfg)
        return lambda settings: [exact_point(vehicle, kind, p, q) for p in settings], "exact"
    road = build_road(cfg)
    return lambda settings: run_points(vehicle, road, cfg.simulation.t_settle, [(kind, p) for p in settings]), "rk4"


def adaptation_maps(fronts_path: str | Path, kind: str, results_path: str | Path | None = None,
                    scenario: int | None = None):
    """Maps of ``model`` from a fronts file (and the sweep it names, or ``results_path``),
    with the schedule's distance from the front; ``scenario`` picks one scenario of a scenario
    sweep. Returns ``(maps, losses, method)``."""
    from suspsweep.analysis.adapt import build_maps, schedule_losses

    fronts, fmeta = load_results(fronts_path, kinds=("fronts",), what="fronts")
    src = Path(results_path) if results_path is not None else recorded_path(fmeta.get("source", ""), fronts_path, fmeta)
    if not src.is_file():
        raise StorageError(f"{fronts_path}: its sweep results {str(src)!r} are not there; give --results")
    from suspsweep.files.results import file_columns, results_columns

    # the point columns and the fronts' objectives of the sweep, not every metric
    results, rmeta = load_results(src, columns=results_columns(file_columns(src), fmeta.get("objectives") or []))
    results, rmeta = select_scenario(results, rmeta, scenario, src)
    if "scenario_id" in fronts.columns:
        fronts = fronts[fronts["scenario_id"] == scenario]
    rmeta = {**rmeta, "source": str(src)}
    prov = {**provenance_stamp("maps"), "fronts": display_path(fronts_path), "results": display_path(src),
            "fingerprint": rmeta.get("fingerprint"), "objectives": fmeta.get("objectives"), "seed": rmeta.get("seed"),
            "config": rmeta.get("config")}
    maps = build_maps(fronts, results, kind, prov)
    evaluate, method = point_evaluator(rmeta, kind)
    losses = schedule_losses(maps, fronts, evaluate)
    maps.provenance["schedule_losses"] = {"method": method, "max_front_distance": float(losses["front_distance"].max()),
                                          "max_comfort_loss": float(losses["comfort_loss"].max()),
                                          "max_safety_loss": float(losses["safety_loss"].max())}
    return maps, losses, method
