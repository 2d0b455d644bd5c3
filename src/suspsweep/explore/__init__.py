"""``suspsweep explore``: one self-contained HTML page to explore a study in a browser.

The page embeds the rows it shows as JSON in ``<script type="application/json"
id="suspsweep-data">`` (the data contract, docs/outputs.md) and builds its linked views from it
with plotly.js, inlined with every script and style: it opens from a file with no network.
Frequency responses are computed here, when the page is written, for every front point and the
points asked for (``pins``); the page runs no Python.

Python side (this module): read the results a batch at a time, keep every front point and a
decimated faint cloud, compute the responses, write the page atomically. Browser side:
``page.js`` and ``page.css`` next to this file.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from suspsweep.errors import StorageError, SuspsweepError

#: points of the faint cloud the page holds at most (front points come on top, all of them): a
#: WebGL scatter and parallel coordinates of this many rows stay responsive in a browser
PAGE_CLOUD_POINTS = 12_000
#: frequency responses the page holds at most (front points first, then the pins)
MOST_RESPONSES = 3_000
#: frequency grid of the stored responses [Hz]: log-spaced, as ``plot freqresp`` draws them
FREQ_MIN_HZ, FREQ_MAX_HZ, FREQUENCIES = 0.1, 30.0, 120
#: the data contract's format name; a reader checks it before trusting the keys
FORMAT = "suspsweep-explore/1"
#: the script element holding the data contract
DATA_ID = "suspsweep-data"

_HERE = Path(__file__).resolve().parent


@dataclass
class Cloud:
    """What the faint cloud keeps of one model: every ``stride``-th line of its carpet (whole
    lines, so the page can still draw them) or, for a model without carpet axes, every
    ``stride``-th point."""

    rows: int = 0        # ok points of the model
    candidates: int = 0  # of them, the faint cloud's: off the fronts, on the grid (level 0)
    stride: int = 1
    lines: dict = field(default_factory=dict)  # (freq, colour) value -> ordinal, carpet models only


def _plotly_js() -> str:
    try:
        from plotly.offline import get_plotlyjs
    except ImportError:
        raise SuspsweepError("explore needs plotly: pip install 'suspsweep[explore]'") from None
    return get_plotlyjs()


def _jsonable(value):
    """A cell as JSON: NaN and None as null, numpy scalars as Python numbers."""
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return None if not math.isfinite(float(value)) else float(value)
    return str(value)


def _param_value(value):
    """A parameter as JSON: an infinite one (``F_max = inf``: no force limit) as the string
    ``"inf"``, which ``--set F_max=inf`` and YAML's ``.inf`` take back."""
    if isinstance(value, (float, np.floating)) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return _jsonable(value)


def _carpet_axes(model: str):
    from suspsweep.physics.models import REGISTRY

    spec = REGISTRY.get(model)
    return None if spec is None or spec.carpet is None else spec.carpet


def _line_columns(carpet) -> list[str]:
    return [carpet.freq] + ([carpet.colour] if carpet.colour else [])


def _plan_cloud(batches, names: list[str], budget: int, front_ids: set, pins=()) -> tuple[dict[str, Cloud], dict]:
    """First pass (model and carpet columns only): rows per model and the stride that keeps the
    faint cloud (the grid's points off the fronts; front and refined points are all kept) within
    ``budget`` points, shared between the models by their candidates; and the status of each of
    ``pins`` found."""
    from suspsweep.physics.models import REGISTRY

    carpet_cols = sorted({c for spec in REGISTRY.values() if spec.carpet is not None
                          for c in _line_columns(spec.carpet) if c in names})
    clouds: dict[str, Cloud] = {}
    pinned: dict[int, str] = {}
    for batch in batches(["point_id", *carpet_cols, *(["level"] if "level" in names else [])]):
        hit = batch[batch["point_id"].isin(pins)]
        pinned.update(zip(hit["point_id"].astype(int), hit["status"]))
        batch = batch[batch["status"] == "ok"]
        for model, g in batch.groupby("model", sort=False):
            c = clouds.setdefault(model, Cloud())
            c.rows += len(g)
            grid = g[g["level"] == 0] if "level" in g.columns else g
            c.candidates += int((~grid["point_id"].isin(front_ids)).sum())
            carpet = _carpet_axes(model)
            if carpet is not None and all(col in g.columns for col in _line_columns(carpet)):
                for key in grid[_line_columns(carpet)].drop_duplicates().itertuples(index=False, name=None):
                    c.lines.setdefault(key, None)
    # water-filling: a model smaller than an equal share stays whole, its unused share goes to the others
    left, budget_left = sorted(clouds.values(), key=lambda c: c.candidates), budget
    for i, c in enumerate(left):
        share = max(1, budget_left // (len(left) - i))
        if c.lines:
            # a diagonal through the (freq, colour) grid: line i_f + i_c of every stride-th kept, so
            # that the kept lines spread over both values (not one colour when stride divides them)
            ranks = [{v: i for i, v in enumerate(sorted({key[j] for key in c.lines}))} for j in range(len(next(iter(c.lines))))]
            for key in c.lines:
                c.lines[key] = sum(r[v] for r, v in zip(ranks, key))
            c.stride = min(max(1, math.ceil(c.candidates / share)), len(c.lines))  # whole lines: at least one
        else:
            c.stride = max(1, math.ceil(c.candidates / share))
        budget_left -= min(c.candidates, share)
    return clouds, pinned


def _kept(batch: pd.DataFrame, clouds: dict[str, Cloud], counters: dict[str, int], front_ids: set
          ) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``batch`` the page holds: every front point, every refined point (level > 0: few,
    and where the study looked hardest) and the decimated cloud; and which rows lie on a carpet line
    the page holds whole (the only lines it draws)."""
    front = batch["point_id"].isin(front_ids).to_numpy()
    ok = (batch["status"] == "ok").to_numpy()
    grid = ok & (batch["level"].to_numpy() == 0) if "level" in batch.columns else ok
    keep = front | (ok & ~grid)
    on_line = np.zeros(len(batch), dtype=bool)
    for model, idx in batch.groupby("model", sort=False).indices.items():
        c = clouds.get(model)
        if c is None:
            continue
        rows = idx[grid[idx]]
        carpet = _carpet_axes(model)
        if c.lines and carpet is not None:
            keys = batch.iloc[rows][_line_columns(carpet)].itertuples(index=False, name=None)
            whole = np.array([k in c.lines and c.lines[k] % c.stride == 0 for k in keys], dtype=bool)
            keep[rows] |= whole if c.stride > 1 else True
            on_line[rows] = whole
        else:  # every stride-th point of the cloud's candidates
            candidates = rows[~front[rows]]
            start = counters.get(model, 0)
            keep[candidates] |= (np.arange(start, start + len(candidates)) % c.stride) == 0
            counters[model] = start + len(candidates)
    return keep, on_line


def _fronts(results: Path, names: list[str], fronts_path: Path | None, meta: dict) -> tuple[pd.DataFrame, dict, list[str]]:
    """The front points (point_id, model, scenario_id where a scenario sweep) and their objectives:
    the given fronts file's, checked against the results (columns ``names``), or the default
    fronts of the results."""
    from suspsweep.analysis.fronts import scan_fronts
    from suspsweep.analysis.pareto import DEFAULT_X, DEFAULT_Y, by_columns
    from suspsweep.files.results import load_results

    page_by = ["model"] + (["scenario_id"] if "scenario_id" in names else [])  # as `pareto` groups by default
    if fronts_path is None:
        fronts, _, _ = scan_fronts(results, [DEFAULT_X, DEFAULT_Y], page_by)
        return fronts, {"objectives": [DEFAULT_X, DEFAULT_Y], "by": page_by, "source": "computed from the results"}, [DEFAULT_X, DEFAULT_Y]
    fronts, fmeta = load_results(fronts_path, kinds=("fronts",), what="fronts", require_ok=False)
    if fronts.empty:
        raise StorageError(f"{fronts_path}: holds no front points")
    source = _source_of(fronts_path, fmeta)
    stored, ours = fmeta.get("fingerprint"), meta.get("fingerprint")
    if stored is not None and ours is not None and stored != ours:
        raise StorageError(f"{fronts_path}: fronts of another study (fingerprint {stored}, {results} has {ours}); "
                           f"give the results it was built from ({source})")
    objectives = list(fmeta.get("objectives") or [DEFAULT_X, DEFAULT_Y])
    # the same study is not enough (a refined file keeps its source's fingerprint): the fronts must
    # be these results' fronts, rebuilt here as `pareto` built them
    by = by_columns(fmeta.get("by") or "model")
    if set(by) != set(page_by):
        raise StorageError(f"{fronts_path}: fronts by {','.join(by)}; the page draws one front per "
                           f"{' and '.join(page_by)} (suspsweep pareto {results} --out F, without --by)")
    ours_now, _, _ = scan_fronts(results, objectives, by, bool(fmeta.get("feasible_only")))
    if set(ours_now["point_id"]) != set(fronts["point_id"]):
        off = len(set(fronts["point_id"]) - set(ours_now["point_id"]))
        missing = len(set(ours_now["point_id"]) - set(fronts["point_id"]))
        raise StorageError(f"{fronts_path}: not the fronts of {results} ({off} of its {len(fronts)} points are off "
                           f"their fronts, {missing} of theirs missing; built from {source}?); give its results, "
                           "or none to compute them")
    return fronts, fmeta, objectives


def _source_of(path: Path, meta: dict) -> str:
    """The results file a fronts file was built from, as a path from here."""
    from suspsweep.files.results import recorded_path
    from suspsweep.files.storage import display_path

    named = meta.get("source")
    return display_path(recorded_path(named, path, meta)) if named else "its source"


def _vehicles(meta: dict, path: Path, scenario_ids) -> dict:
    """Scenario id (None for a plain sweep) -> the Vehicle it was computed with."""
    from suspsweep.files.results import config_of, vehicle_of

    if not scenario_ids:
        return {None: vehicle_of(meta)}
    from suspsweep.config import scenarios_of

    scen = scenarios_of(config_of(meta, str(path)))
    return {sid: scen[sid].config.vehicle.to_vehicle() for sid in scenario_ids if 0 <= sid < len(scen)}


def _responses(rows: pd.DataFrame, vehicles: dict, freq: np.ndarray) -> tuple[dict, list[str]]:
    """|H zg->zc''| [(m/s^2)/m] and |H zg->Fdyn| [N/m] at ``freq`` of each row's setting, in 5
    significant digits (what a plot can show); rows whose law has no state space are noted."""
    from suspsweep.physics import linear
    from suspsweep.physics.models import REGISTRY, params_of_row

    out, notes = {}, []
    for row in rows.to_dict("records"):
        spec = REGISTRY.get(row["model"])
        vehicle = vehicles.get(int(row["scenario_id"]) if "scenario_id" in row else None)
        if spec is None or not spec.linear or vehicle is None:
            continue
        try:
            params = params_of_row(row)
            h = linear.frequency_responses(vehicle, row["model"], params, freq, ("zc_acc", "fdyn"))
            acc, fdyn = np.abs(h["zc_acc"]), np.abs(h["fdyn"])
        except SuspsweepError as exc:  # a switching law (a force limit): no state space
            notes.append(f"point {int(row['point_id'])}: {exc}")
            continue
        out[str(int(row["point_id"]))] = {"acc": [float(f"{v:.5g}") for v in acc],
                                          "fdyn": [float(f"{v:.5g}") for v in fdyn]}
    return out, notes


def explore_data(results: str | Path, fronts: str | Path | None = None, pins=(), cloud_points: int = PAGE_CLOUD_POINTS,
                 progress=None) -> dict:
    """The data contract of an explore page of the results file ``results`` (and its ``fronts``
    file), read a batch at a time: memory holds the rows the page keeps, not the file.

    Returns a JSON-ready dict: ``points`` (rows with ``point_id``, ``model``, the model's
    parameters, the metrics, the limit flags, ``scenario_id`` / ``level`` where present, ``front``),
    ``fronts`` (point ids per model and scenario), ``provenance`` (the results' and the page's),
    ``columns`` (units and descriptions), ``models`` (parameters, carpet axes, colour), ``limits``
    per scenario [N, m], ``freqresp`` (responses of the front points and ``pins``), ``decimation``.

    Raises
    ------
    StorageError
        ``results`` is not a suspsweep results file (a fronts file, any other Parquet), holds no
        ``ok`` point, or ``fronts`` is not a fronts file of it.
    """
    from suspsweep.files.results import RESULTS_FILE_TYPES, provenance_of, results_schema, scan_results

    results = Path(results)
    say = progress or (lambda _msg: None)
    try:
        meta = provenance_of(results) if results.is_file() else {}
    except StorageError:
        raise
    except Exception:  # not Parquet: file_columns below says so in its words
        meta = {}
    if meta.get("kind") == "fronts":  # the common slip: named with the command that fixes it
        source = _source_of(results, meta) if meta.get("source") else "RESULTS"
        raise StorageError(f"{results}: is a fronts file, not sweep results; give the results first: "
                           f"suspsweep explore {source} {results}")
    names, meta = results_schema(results, "results", RESULTS_FILE_TYPES)  # any other kind, or none, refused here
    front_rows, fmeta, objectives = _fronts(results, names, Path(fronts) if fronts is not None else None, meta)
    return _build(lambda columns: scan_results(results, columns=columns)[1], names, meta, front_rows, fmeta,
                  objectives, pins, cloud_points, results, fronts, say)


def explore_frame(results: pd.DataFrame, meta: dict, fronts: pd.DataFrame, objectives, source: str,
                  pins=(), cloud_points: int = PAGE_CLOUD_POINTS) -> dict:
    """:func:`explore_data` of a results table in memory (the report's sweep): ``meta`` its
    provenance (with ``config``), ``fronts`` its front rows, ``source`` what the page names it."""
    names = list(results.columns)
    return _build(lambda columns: [results[[c for c in names if c in ("model", "status", *columns)]]], names, meta, fronts,
                  {"objectives": list(objectives), "source": "computed from the results"}, list(objectives), pins,
                  cloud_points, source, None, lambda _msg: None)


def _build(batches, names, meta, front_rows, fmeta, objectives, pins, cloud_points, results, fronts_path, say) -> dict:
    """The data contract from ``batches(columns)`` (an iterable of checked row batches)."""
    from matplotlib.colors import to_hex

    from suspsweep import __version__
    from suspsweep.files.nomenclature import COLUMNS, assignments_text, units_of
    from suspsweep.files.storage import display_path
    from suspsweep.physics.metrics import NUMERIC_METRICS
    from suspsweep.physics.models import ALL_PARAMS, MODEL_PARAMS, REGISTRY, label, style

    pins = [int(p) for p in pins]
    front_ids = set(int(i) for i in front_rows["point_id"])
    clouds, pinned = _plan_cloud(batches, names, cloud_points, front_ids, pins)
    if not clouds:
        raise StorageError(f"{results}: no ok points to explore")
    unknown = sorted(set(pins) - set(pinned))
    if unknown:
        raise StorageError(f"--pin {unknown[0]}: no point {unknown[0]} in {results}")
    failed = sorted(p for p, status in pinned.items() if status != "ok")
    if failed:
        raise StorageError(f"--pin {failed[0]}: point {failed[0]} of {results} is {pinned[failed[0]]}, not ok: "
                           "it has no metrics to show")
    # the checks are done: from here on, progress (a large file takes a while)
    metrics = [c for c in NUMERIC_METRICS if c in names]
    params = [c for c in ALL_PARAMS if c in names]
    extra = [c for c in ("scenario_id", "level", "safety_ok", "travel_ok") if c in names]
    kept, counters = [], {}
    say(f"reading the rows it keeps of {sum(c.rows for c in clouds.values())} ok points")
    for batch in batches(["point_id", "model", "status", *extra, *params, *metrics]):
        keep, on_line = _kept(batch, clouds, counters, front_ids)
        keep |= batch["point_id"].isin(pins).to_numpy()
        kept.append(batch[keep].assign(carpet_line=on_line[keep]))
    df = pd.concat(kept, ignore_index=True)
    missing = front_ids - set(int(i) for i in df.loc[df["status"] == "ok", "point_id"])
    if missing:
        raise StorageError(f"{fronts_path or results}: {len(missing)} front points are not ok rows of {results} "
                           f"(point_id {sorted(missing)[:5]}); give the results the fronts were built from")
    df = df.drop(columns=["status"])
    df["front"] = df["point_id"].isin(front_ids)
    # a metric the study's path does not compute (the exact path's extremes) is not offered
    metrics = [m for m in metrics if np.isfinite(df[m].to_numpy(dtype=float)).any()]
    scenario_ids = sorted(int(s) for s in df["scenario_id"].unique()) if "scenario_id" in df.columns else []

    by = [c for c in ("model", "scenario_id") if c in front_rows.columns]
    front_lists = []
    for key, g in front_rows.groupby(by, sort=False):
        entry = dict(zip(by, (_jsonable(k) for k in (key if isinstance(key, tuple) else (key,)))))
        order = g.sort_values("front_index") if "front_index" in g.columns else g
        front_lists.append({"model": entry["model"], "scenario_id": entry.get("scenario_id"),
                            "point_ids": [int(i) for i in order["point_id"]]})

    say(f"frequency responses of {min(len(df[df['front']]) + len(pins), MOST_RESPONSES)} points")
    vehicles = _vehicles(meta, results, scenario_ids)
    freq = np.logspace(math.log10(FREQ_MIN_HZ), math.log10(FREQ_MAX_HZ), FREQUENCIES)
    # the pins first (asked for by name), then the front points; only laws with a state space count
    linear_rows = df["model"].map(lambda m: bool(REGISTRY[m].linear) if m in REGISTRY else False).to_numpy(dtype=bool)
    wanted = pd.concat([df[df["point_id"].isin(pins)], df[df["front"] & ~df["point_id"].isin(pins) & linear_rows]])
    responses, response_notes = _responses(wanted.head(MOST_RESPONSES), vehicles, freq)

    model_params = {m: [p for p in MODEL_PARAMS.get(m, ()) if p in params] for m in df["model"].unique()}
    points = []
    for row in df.to_dict("records"):
        out = {"point_id": int(row["point_id"]), "model": str(row["model"])}
        out.update({c: _jsonable(row[c]) for c in ("scenario_id", "level") if c in row})
        out.update({c: _param_value(row[c]) for c in model_params[out["model"]]})
        out.update({c: _jsonable(row[c]) for c in metrics})
        out.update({c: None if pd.isna(row[c]) else bool(row[c]) for c in ("safety_ok", "travel_ok", "front") if c in row})
        if _carpet_axes(out["model"]) is not None:
            out["carpet_line"] = bool(row["carpet_line"])
        points.append(out)

    models = {}
    for i, m in enumerate(df["model"].unique()):
        carpet = _carpet_axes(m)
        # what a --set line or a config gives: Ba or Ba_ratio, not both (they agree; params_of_row)
        settable = [p for p in model_params[m] if not (p == "Ba_ratio" and "Ba" in model_params[m])]
        models[str(m)] = {"label": label(m), "params": model_params[m], "set_params": settable,
                          "color": to_hex(style(m, i)[0]),
                          "carpet": None if carpet is None else {"freq": carpet.freq, "along": carpet.along,
                                                                 "colour": carpet.colour},
                          "linear": bool(REGISTRY[m].linear) if m in REGISTRY else False}
    shown = display_path(results) if isinstance(results, Path) else str(results)
    return {
        "format": FORMAT, "points": points, "fronts": front_lists, "objectives": objectives, "metrics": metrics,
        "provenance": {
            "page": {"kind": "explore", "version": __version__, "results": shown,
                     "fronts": display_path(fronts_path) if fronts_path is not None else None},
            "results": {k: meta.get(k) for k in ("kind", "version", "source", "fingerprint", "seed", "road", "counts")
                        if k in meta},
            "fronts": {k: fmeta.get(k) for k in ("kind", "source", "objectives", "by", "feasible_only") if k in fmeta}},
        "columns": {**{c: {"unit": COLUMNS.get(c, ("", ""))[0], "description": COLUMNS.get(c, ("", ""))[1]}
                       for c in ["point_id", "model", *extra, *params, *metrics]},
                    # a scenario's keys (vehicle.mc, road.speed_kmh): their config units
                    **{k: {"unit": u, "description": f"scenario key {k}"} for k, u in units_of(
                        {k for e in meta.get("scenarios", []) for k in e.get("assignments", {})}).items()}},
        "models": models,
        "scenarios": [{"scenario_id": int(e["scenario_id"]), "assignments": e.get("assignments", {}),
                       "text": assignments_text(e.get("assignments", {}))}
                      for e in meta.get("scenarios", []) if int(e.get("scenario_id", -1)) in scenario_ids],
        "limits": {("all" if sid is None else str(sid)): {"fdyn_limit": v.fdyn_limit, "zcw_min": v.zcw_min,
                                                          "zcw_max": v.zcw_max} for sid, v in vehicles.items()},
        "config_source": meta.get("source"),
        "method": ((meta.get("config") or {}).get("simulation") or {}).get("method"),
        "freqresp": {"freq_hz": [float(f"{f:.6g}") for f in freq], "points": responses,
                     "capped": len(wanted) > MOST_RESPONSES, "most": MOST_RESPONSES, "notes": response_notes[:20]},
        "decimation": {"rows": int(sum(c.rows for c in clouds.values())), "front_points": len(front_ids),
                       "cloud_points": int((~df["front"]).sum()), "decimated": any(c.stride > 1 for c in clouds.values()),
                       "per_model": {m: {"rows": c.rows, "candidates": c.candidates, "stride": c.stride,
                                         "by": "carpet lines" if c.lines else "points"} for m, c in clouds.items()}},
    }


def _clean(obj):
    """``obj`` with every non-finite float as null (JSON has none; copied provenance may hold them)."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def page_html(data: dict, title: str | None = None) -> str:
    """The whole page: plotly.js, the page's style and script inlined, the data contract embedded."""
    from html import escape

    # "</" could end the script element early; "<\/" is the same JSON string
    payload = json.dumps(_clean(data), separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    title = title or f"suspsweep explore: {data['provenance']['page']['results']}"
    css = (_HERE / "page.css").read_text(encoding="utf-8")
    js = (_HERE / "page.js").read_text(encoding="utf-8")
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{escape(title)}</title>\n<style>\n{css}\n</style>\n</head>\n<body>\n"
            f"<script type=\"application/json\" id=\"{DATA_ID}\">{payload}</script>\n"
            f"<script>{_plotly_js()}</script>\n"
            f"{(_HERE / 'page.html').read_text(encoding='utf-8')}\n"
            f"<script>\n{js}\n</script>\n</body>\n</html>\n")


def write_page(data: dict, out: str | Path) -> Path:
    """Write the page atomically (a stopped write leaves no half page)."""
    from suspsweep.files.storage import write_text_atomic

    return write_text_atomic(out, page_html(data))


def read_page_data(path: str | Path) -> dict:
    """The data contract of a written page (what tests and scripts read)."""
    import re

    text = Path(path).read_text(encoding="utf-8")
    m = re.search(rf'<script type="application/json" id="{DATA_ID}">(.*?)</script>', text, re.S)
    if m is None:
        raise StorageError(f"{path}: not a suspsweep explore page (no {DATA_ID} script)")
    return json.loads(m.group(1))
