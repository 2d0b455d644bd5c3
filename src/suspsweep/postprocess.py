"""Post-processing of sweep results: fronts with provenance, optimal settings, frequency-response curves.

Orchestration between :mod:`suspsweep.pareto` (numerics), :mod:`suspsweep.storage` (files) and
:mod:`suspsweep.plots` (pictures); the CLI and the report call these.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from . import linear
from .config import VehicleConfig
from .errors import did_you_mean
from .models import params_of_row
from .pareto import DEFAULT_X, DEFAULT_Y, compare_to_reference, front_extremes, pareto_fronts
from .nomenclature import units_of
from .storage import StorageError, display_path, provenance_stamp, read_metadata, write_parquet_atomic
from .vehicle import Vehicle


def _read_parquet(path: Path, what: str) -> tuple[pd.DataFrame, dict]:
    if not path.is_file():
        raise StorageError(f"{path}: no such {what} file")
    try:
        return pd.read_parquet(path), read_metadata(path)
    except Exception as exc:
        raise StorageError(f"{path}: not a readable Parquet file ({exc.__class__.__name__})") from None


def require_columns(df: pd.DataFrame, path, columns, numeric: bool = False, rows=None) -> None:
    """Refuse a table without ``columns`` (or, with ``numeric``, with non-numeric ones), naming the
    file, the column and the columns that are there."""
    for col in columns:
        if col not in df.columns:
            raise StorageError(f"{path}: no column {col!r}{did_you_mean(col, df.columns)} "
                               f"(columns: {', '.join(map(str, df.columns))})")
        if numeric:
            values = df[col] if rows is None else df.loc[rows, col]
            if not pd.api.types.is_numeric_dtype(values) or pd.api.types.is_bool_dtype(values):
                raise StorageError(f"{path}: column {col!r} must be numeric, holds {values.dtype}")


def load_results(path: str | Path) -> tuple[pd.DataFrame, dict]:
    """A results (or fronts) Parquet file and its ``suspsweep`` provenance; the columns that the
    post-processors read are checked (present, numeric where they are numbers)."""
    path = Path(path)
    df, meta = _read_parquet(path, "results")
    for col in ("model", "status"):
        if col not in df.columns:
            raise StorageError(f"{path}: not a suspsweep results file (no column {col!r})")
    from .models import ALL_PARAMS
    from .simulate import METRICS

    numeric = [c for c in METRICS + ALL_PARAMS if c in df.columns and c not in ("safety_ok", "travel_ok", "status")]
    require_columns(df, path, numeric, numeric=True)
    return df, meta


def config_of(meta: dict, path, source: str | None = None):
    """The validated config a file was computed with, from its provenance: the stored config
    (without its output), its relative paths against the folder of the config file it names.
    ``path`` is the file (named when it has no config), ``source`` labels the config in its
    validation errors (default: ``path``)."""
    from .config import config_from_dict

    raw = meta.get("config")
    if not isinstance(raw, dict) or not raw:
        raise StorageError(f"{path}: carries no config in its provenance (not written by `suspsweep run`?)")
    raw = json_copy(raw)
    raw.pop("output", None)
    named = str(meta.get("source", "."))
    base = Path(named).parent if not named.startswith("<") else Path(".")
    return config_from_dict(raw, base_dir=str(base), source=str(path) if source is None else source)


def select_scenario(df: pd.DataFrame, meta: dict, scenario: int | None, path) -> tuple[pd.DataFrame, dict]:
    """The rows and provenance of one scenario of a scenario sweep (its own config and road in the
    provenance); a plain sweep passes through. A scenario sweep needs ``scenario``."""
    if "scenario_id" not in df.columns:
        if scenario is not None:
            raise StorageError(f"{path}: not a scenario sweep (no column 'scenario_id'); drop --scenario")
        return df, meta
    ids = sorted(int(i) for i in df["scenario_id"].unique())
    if scenario is None or scenario not in ids:
        shown = ", ".join(map(str, ids[:12])) + (" ..." if len(ids) > 12 else "")
        raise StorageError(f"{path}: holds {len(ids)} scenarios ({shown}); pick one with --scenario"
                           + (f" (no scenario {scenario})" if scenario is not None else ""))
    rows = df[df["scenario_id"] == scenario]
    meta = dict(meta)
    entry = next((e for e in meta.get("scenarios", []) if e.get("scenario_id") == scenario), None)
    if isinstance(meta.get("config"), dict):
        from .config import scenarios_of

        meta["config"] = scenarios_of(config_of(meta, str(path)))[scenario].config.to_dict()
    if entry is not None:
        meta["road"] = {**meta.get("road", {}), **entry.get("road", {})}
        meta["seed"] = entry.get("road_seed", meta.get("seed"))
    return rows, meta


def load_timeseries(path: str | Path) -> tuple[pd.DataFrame, dict]:
    """A time-series Parquet file (``suspsweep simulate --out``) and its provenance."""
    path = Path(path)
    ts, meta = _read_parquet(path, "time-series")
    if "t" not in ts.columns or "zc_acc" not in ts.columns:
        raise StorageError(f"{path}: not a suspsweep time series (columns t, zc_acc, ... expected)")
    require_columns(ts, path, [c for c in ("t", "zc_acc", "zc_iso", "fdyn", "zcw") if c in ts.columns], numeric=True)
    return ts, meta


def describe_file(path: str | Path) -> dict:
    """What a file written by suspsweep is: ``kind`` (sweep_results, fronts, timeseries, maps,
    table), rows, points per model and status, and its provenance."""
    import json

    path = Path(path)
    if not path.is_file():
        raise StorageError(f"{path}: no such file")
    if path.suffix.lower() == ".json":
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise StorageError(f"{path}: not a JSON file ({exc.__class__.__name__})") from None
        if not isinstance(d, dict) or "qfdyn" not in d:
            raise StorageError(f"{path}: not a suspsweep maps file")
        return {"kind": "maps", "model": d.get("kind", d.get("model")), "provenance": d.get("provenance", {})}
    if path.suffix.lower() == ".csv":
        from .storage import read_csv_provenance

        prov = read_csv_provenance(path)
        if not prov:
            raise StorageError(f"{path}: no suspsweep provenance (no sidecar {path.name}.json)")
        return {"kind": prov.get("kind", "table"), "provenance": prov}
    if path.suffix.lower() == ".md":
        first = path.read_text(encoding="utf-8", errors="replace").split("\n", 1)[0]
        tag = "<!-- suspsweep: "  # an HTML comment: Markdown renderers hide it
        if first.startswith(tag):
            try:
                prov = json.loads(first[len(tag):].removesuffix(" -->"))
                return {"kind": prov.get("kind", "table"), "provenance": prov}
            except ValueError:
                pass
        raise StorageError(f"{path}: no suspsweep provenance line")
    df, meta = _read_parquet(path, "suspsweep")
    if "t" in df.columns and "zc_acc" in df.columns:
        kind = "timeseries"
    elif "front_index" in df.columns:
        kind = "fronts"
    elif "point_id" in df.columns and "model" in df.columns:
        kind = "sweep_results"
    else:
        raise StorageError(f"{path}: not a file suspsweep wrote (columns: {', '.join(map(str, df.columns[:12]))})")
    out = {"kind": kind, "rows": int(len(df)), "provenance": meta}
    if "model" in df.columns and "status" in df.columns:
        out["models"] = {str(m): {str(k): int(v) for k, v in g["status"].value_counts().items()}
                         for m, g in df.groupby("model", sort=False)}
    return out


def reproducing_config(summary: dict) -> dict:
    """The plain config (YAML-able) that recomputes a file described by :func:`describe_file`:
    the stored config with input paths made relative to the working directory."""
    import os

    prov = summary.get("provenance", {})
    cfg = prov.get("config")
    if not isinstance(cfg, dict):
        raise StorageError(f"the file carries no config in its provenance ({summary.get('kind')})")
    cfg = json_copy(cfg)
    base = Path(prov.get("source", ".")).parent if not str(prov.get("source", "")).startswith("<") else Path(".")
    road = cfg.get("road", {})
    if road.get("kind") == "profile" and road.get("file") and not Path(road["file"]).is_absolute():
        road["file"] = os.path.normpath(base / road["file"])
    cfg.pop("output", None)
    return cfg


def json_copy(d):
    import json

    return json.loads(json.dumps(d))


def vehicle_of(meta: dict) -> Vehicle:
    """The vehicle a results file was computed with (defaults when the provenance lacks it)."""
    return VehicleConfig(**meta.get("config", {}).get("vehicle", {})).to_vehicle()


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
    """``name=value``, and `` ± se unit`` when a standard error is known (a replicated run's
    ``<name>_se``; units from :mod:`suspsweep.nomenclature`)."""
    from .nomenclature import COLUMNS

    if se is None or not math.isfinite(se):
        return f"{name}={value:.4g}"
    unit = COLUMNS.get(name, ("",))[0]
    shown = f"{float(f'{se:.2g}'):g}"  # two significant digits, no exponent below 1e6 (120, not 1.2e+02)
    return f"{name}={value:.4g} ± {shown}" + (f" {unit}" if unit and unit != "-" else "")


def make_fronts(results: pd.DataFrame, meta: dict, source: str | Path, *, x: str = DEFAULT_X,
                y: str = DEFAULT_Y, extra: list[str] | None = None, by: str | list[str] = "model",
                feasible_only: bool = False) -> tuple[pd.DataFrame, dict]:
    """Fronts of a results table and the provenance to store with them."""
    from .pareto import by_columns

    objectives = [x, y] + [c for c in (extra or []) if c not in (x, y)]
    missing = [c for c in objectives + by_columns(by) if c not in results.columns]
    if missing:
        raise StorageError(f"{source}: no column {missing[0]!r}{did_you_mean(missing[0], results.columns)} "
                           f"(columns: {', '.join(map(str, results.columns))})")
    require_columns(results, source, objectives, numeric=True)
    fronts = pareto_fronts(results, objectives, by=by, feasible_only=feasible_only)
    fmeta = {**provenance_stamp("fronts"), "source": display_path(source), "objectives": objectives, "by": by,
             "feasible_only": feasible_only, "config": meta.get("config"), "fingerprint": meta.get("fingerprint"), "seed": meta.get("seed"),
             "road": meta.get("road")}
    return fronts, fmeta


def write_fronts(fronts: pd.DataFrame, meta: dict, path: str | Path) -> Path:
    return write_parquet_atomic(fronts, path, meta, units_of(fronts.columns))


def summary_table(fronts: pd.DataFrame, x: str = DEFAULT_X, y: str = DEFAULT_Y) -> pd.DataFrame:
    """Comfort- and safety-optimal values per model with gains against ``standard``."""
    return compare_to_reference(fronts, "standard", x, y)


def freqresp_curves(vehicle: Vehicle, settings: dict[str, dict], f_max: float = 30.0, n: int = 600) -> list[dict]:
    """|H zg->zc''| and |H zg->Fdyn| for each model's comfort (q = 0) and safety (q = 2) settings,
    or a ``given`` setting (labelled by its parameters only); linear models only."""
    from .models import PARAMS, label, style

    freq = np.logspace(-1.0, np.log10(f_max), n)
    curves = []
    for i, (kind, s) in enumerate(settings.items()):
        color = style(kind, i)[0]
        for which, ls, q in (("comfort", "-", 0), ("safety", "--", 2), ("given", "-", None)):
            if which not in s:
                continue
            params = s[which]
            acc = np.abs(linear.frequency_response(vehicle, kind, params, freq, "zc_acc"))
            fdyn = np.abs(linear.frequency_response(vehicle, kind, params, freq, "fdyn"))
            units = {k: PARAMS[k].unit if k in PARAMS and PARAMS[k].unit != "-" else "" for k in params}
            shown = ", ".join(f"{k}={v:g}{' ' + units[k] if units[k] else ''}" for k, v in params.items())
            curves.append({"label": f"{label(kind)}" + (f", q={q}" if q is not None else "") + f" ({shown})",
                           "freq": freq, "acc": acc, "fdyn": fdyn, "color": color, "ls": ls, "q": q})
    return curves


def format_summary(table: pd.DataFrame, settings: dict[str, dict], x: str = DEFAULT_X, y: str = DEFAULT_Y) -> str:
    """Human-readable lines for ``suspsweep pareto``."""
    lines = []
    for _, row in table.iterrows():
        model = row["model"]
        s = settings[model]
        fmt = lambda p: ", ".join(f"{k}={v:g}" for k, v in p.items()) or "passive values"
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
    from .simulate import build_road, exact_point, run_points
    from .sweep import white_velocity_q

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
    from .adapt import build_maps, schedule_losses

    fronts, fmeta = load_results(fronts_path)
    if "front_index" not in fronts.columns:
        raise StorageError(f"{fronts_path}: not a fronts file (run `suspsweep pareto ... --out` first)")
    src = Path(results_path) if results_path is not None else Path(fmeta.get("source", ""))
    if not src.is_file():
        raise StorageError(f"{fronts_path}: its sweep results {str(src)!r} are not there; give --results")
    results, rmeta = load_results(src)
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
