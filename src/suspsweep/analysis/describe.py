"""What a file or a config is: the summaries `suspsweep info` prints."""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from suspsweep.errors import StorageError
from suspsweep.analysis.fronts import describe_closed_loop
from suspsweep.files.results import FILE_TYPE_NAMES, read_parquet, json_copy, file_type_name, file_type_of


def describe_file(path: str | Path) -> dict:
    """What a file written by suspsweep is: ``kind`` (sweep_results, fronts, timeseries, maps,
    table), rows, points per model and status, and its provenance."""
    import json

    path = Path(path)
    if path.is_dir():
        raise StorageError(f"{path}: is a directory; give a file suspsweep wrote")
    if not path.is_file():
        raise StorageError(f"{path}: no such file")
    if path.suffix.lower() == ".json":
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise StorageError(f"{path}: not a JSON file ({exc.__class__.__name__})") from None
        if not isinstance(d, dict) or "qfdyn" not in d:
            raise StorageError(f"{path}: not a suspsweep maps file")
        prov = d.get("provenance", {})
        if not isinstance(prov, dict):
            raise StorageError(f"{path}: damaged file: its suspsweep provenance is not a JSON object")
        knots = {name: len(k.get("q", [])) for name, k in d["qfdyn"].items()} if isinstance(d["qfdyn"], dict) else {}
        return {"kind": "maps", "name": file_type_name("maps"), "model": d.get("kind", d.get("model")),
                "rows": sum(knots.values()), "knots": knots, "provenance": prov}

    def described(prov) -> dict:
        if not isinstance(prov, dict):
            raise StorageError(f"{path}: damaged file: its suspsweep provenance is not a JSON object")
        kind = str(prov.get("kind", "table"))
        return {"kind": kind, "name": file_type_name(kind) if kind in FILE_TYPE_NAMES else kind.replace("_", " "),
                "provenance": prov}

    if path.suffix.lower() == ".csv":
        from suspsweep.files.storage import read_csv_provenance

        prov = read_csv_provenance(path)  # the sidecar, or an older file's first comment line
        if not prov:
            raise StorageError(f"{path}: no suspsweep provenance (no sidecar {path.name}.json)")
        out = described(prov)
        try:
            table = pd.read_csv(path, comment="#")
        except Exception as exc:  # pandas raises many parser types
            raise StorageError(f"{path}: not a readable CSV file ({exc.__class__.__name__})") from None
        out.update(rows=int(len(table)), columns=[str(c) for c in table.columns])
        return out
    if path.suffix.lower() == ".md":
        first = path.read_text(encoding="utf-8", errors="replace").split("\n", 1)[0]
        tag = "<!-- suspsweep: "  # an HTML comment: Markdown renderers hide it
        if first.startswith(tag):
            try:
                prov = json.loads(first[len(tag):].removesuffix(" -->"))
            except ValueError:
                prov = None
            if prov is not None:
                out = described(prov)
                out["rows"] = sum(1 for line in path.read_text(encoding="utf-8", errors="replace").splitlines()
                                  if line.startswith("|") and not set(line) <= set("|-: "))
                return out
        raise StorageError(f"{path}: no suspsweep provenance line")
    import pyarrow.parquet as pq

    from suspsweep.files.results import RESULTS_FILE_TYPES, provenance_of

    try:
        meta = provenance_of(path)
        footer = pq.ParquetFile(path, pre_buffer=False)  # _counts reads it by batches: no pre-buffering, which keeps them
    except StorageError:
        raise
    except Exception as exc:
        raise StorageError(f"{path}: not a readable Parquet file ({exc.__class__.__name__})") from None
    names = footer.schema_arrow.names
    kind = file_type_of(names, meta)  # the provenance's kind; a table without provenance by its columns
    if kind is None:
        raise StorageError(f"{path}: not a file suspsweep wrote (no provenance; columns: "
                           f"{', '.join(map(str, names[:12]))})")
    out = {"kind": kind, "name": file_type_name(kind), "rows": int(footer.metadata.num_rows), "provenance": meta}
    if kind in RESULTS_FILE_TYPES and "model" in names and "status" in names:
        # a results file may be larger than memory: its counts from the provenance (a run writes
        # them), else from its model and status columns a batch at a time
        counts = meta.get("counts") if kind == "sweep_results" else None  # what `run` recorded of this very file
        try:
            out["models"] = counts if isinstance(counts, dict) else _counts(footer)
        except Exception as exc:  # a damaged data page
            raise StorageError(f"{path}: not a readable Parquet file ({exc.__class__.__name__})") from None
        return out
    df, meta = read_parquet(path, "suspsweep")
    if kind == "timeseries":
        runs = meta.get("runs") or [{"run": "", "params": meta.get("params", {})}]
        out.update(model=meta.get("model"), runs=[{"run": r.get("run", ""), "params": r.get("params", {})}
                                                  for r in runs if isinstance(r, dict)])
        if "t" in df.columns and len(df):
            out["duration_s"] = float(df["t"].max() - df["t"].min())
    if "model" in df.columns and "status" in df.columns:
        out["models"] = {str(m): {str(k): int(v) for k, v in g["status"].value_counts().items()}
                         for m, g in df.groupby(df["model"].astype(str), sort=False)}
    return out


def _counts(footer) -> dict:
    """Points per model (first appearance) and status (most first) of a results file, read a batch
    of its ``model`` and ``status`` columns at a time."""
    from suspsweep.engine.parts import add_counts, most_first
    from suspsweep.files.results import BATCH_ROWS

    counts: dict = {}
    for batch in footer.iter_batches(batch_size=BATCH_ROWS, columns=["model", "status"]):
        add_counts(counts, *(batch.column(c).to_numpy(zero_copy_only=False).astype(str) for c in ("model", "status")))
    return most_first(counts)


def describe_config(path: str | Path, overrides=()) -> dict:
    """What ``suspsweep run`` would do with a YAML config: its points per model (and per scenario),
    scenarios with their values, method, steps and output (validated as ``run`` validates it)."""
    from suspsweep.config import load_config, scenarios_of
    from suspsweep.engine.points import sweep_size

    cfg = load_config(path, list(overrides))
    scen = scenarios_of(cfg)
    size = sweep_size(cfg)
    sim = cfg.simulation
    if cfg.compare.output or cfg.compare.speeds_kmh:  # what `compare` runs, not a sweep for `run`
        return describe_closed_loop(cfg)
    return {"kind": "config", "name": "a sweep config", "rows": size["total"] * max(len(scen), 1),
            "points_per_model": {k: v for k, v in size.items() if k != "total"},
            "scenarios": [{"scenario_id": s.index, "assignments": s.assignments} for s in scen],
            "method": sim.method, "steps": int(round(sim.duration / sim.dt)) if sim.method == "rk4" else None,
            "dt": sim.dt, "duration": sim.duration, "road": cfg.road.kind,
            "output": str(cfg.resolve_path(cfg.output)) if cfg.output else None}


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
