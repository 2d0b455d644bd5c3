"""Reading suspsweep's files: provenance, file type checks, results/fronts/time-series readers, recorded paths."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from suspsweep.config import VehicleConfig
from suspsweep.errors import did_you_mean
from suspsweep.errors import StorageError
from suspsweep.physics.vehicle import Vehicle


#: provenance ``kind`` of the files with one row per point (what the post-processors read)
RESULTS_FILE_TYPES = ("sweep_results", "refined_results")
#: what each provenance ``kind`` is, for messages and ``suspsweep info``
FILE_TYPE_NAMES = {"sweep_results": "sweep results", "refined_results": "refined sweep results", "fronts": "a fronts file",
              "timeseries": "a time series", "robust": "a robust-settings table",
              "calibration": "a calibration table", "maps": "adaptation maps",
              "maps_table": "an adaptation maps table", "closed_loop_table": "a closed-loop table",
              "report": "a report"}
#: metrics every ``ok`` point has (others, e.g. absolute positions on a white-velocity road or the
#: exact path's extremes, are legitimately missing)
CORE_METRICS = ("zc_acc_rms", "zc_iso_rms", "fdyn_rms", "zcw_rms")


def provenance_of(path: Path) -> dict:
    """The ``suspsweep`` provenance of a Parquet file ({} when absent); anything but a JSON object
    is a damaged file."""
    import json

    import pyarrow.parquet as pq

    from suspsweep.files.storage import METADATA_KEY

    raw = (pq.read_schema(path).metadata or {}).get(METADATA_KEY)
    if not raw:
        return {}
    try:
        meta = json.loads(raw)
    except (ValueError, UnicodeDecodeError):
        raise StorageError(f"{path}: damaged file: its suspsweep provenance is not JSON") from None
    if not isinstance(meta, dict):
        raise StorageError(f"{path}: damaged file: its suspsweep provenance is a JSON {type(meta).__name__}, "
                           "not an object") from None
    return meta


def read_parquet(path: Path, what: str) -> tuple[pd.DataFrame, dict]:
    if not path.is_file():
        raise StorageError(f"{path}: {'is a directory, not a' if path.is_dir() else 'no such'} {what} file")
    try:
        meta = provenance_of(path)
        return pd.read_parquet(path), meta
    except StorageError:
        raise
    except Exception as exc:
        raise StorageError(f"{path}: not a readable Parquet file ({exc.__class__.__name__})") from None


def file_type_of(df, meta: dict) -> str | None:
    """A file's provenance ``kind``; for a table without provenance (one a user saved from pandas)
    what its columns say it is (None: not recognisable). ``df`` is the table or its column names."""
    if meta.get("kind"):
        return str(meta["kind"])
    columns = set(getattr(df, "columns", df))
    if "t" in columns and "zc_acc" in columns:
        return "timeseries"
    if "front_index" in columns:
        return "fronts"
    if "point_id" in columns and "model" in columns:
        return "sweep_results"
    return None


def file_type_name(kind: str | None) -> str:
    """``sweep results``, ``a fronts file``, ... for a provenance ``kind``."""
    return FILE_TYPE_NAMES.get(kind, f"a {kind!r} file") if kind else "a file of unknown kind"


def require_file_type(df, meta: dict, path, kinds: tuple[str, ...]) -> str:
    """Refuse a file whose provenance ``kind`` is not one of ``kinds`` (one line naming both)."""
    kind = file_type_of(df, meta)
    if kind in kinds:
        return kind
    if kinds == ("fronts",):
        raise StorageError(f"{path}: not a fronts file (it is {file_type_name(kind)}); "
                           "run `suspsweep pareto RESULTS --out FRONTS` first")
    want = " or ".join(file_type_name(k) for k in kinds if k != "refined_results")
    hint = "; give the sweep results it came from" if kind == "fronts" else ""
    raise StorageError(f"{path}: is {file_type_name(kind)}, not {want}{hint}")


def _require_text(df: pd.DataFrame, path, col: str) -> None:
    values = df[col]
    if len(values) and not (pd.api.types.is_object_dtype(values) or pd.api.types.is_string_dtype(values)) \
            or not all(isinstance(v, str) for v in values.unique()):
        raise StorageError(f"{path}: damaged file: column {col!r} must be text, holds {values.dtype}")


def require_ok_points(df: pd.DataFrame, path, what: str = "") -> None:
    """Refuse a table without any ``ok`` point (empty, all unstable): nothing to post-process."""
    ok = int((df["status"] == "ok").sum())
    if ok == 0:
        counts = ", ".join(f"{k} {v}" for k, v in df["status"].value_counts().items())
        raise StorageError(f"{path}: no ok {what + ' ' if what else ''}points to work on "
                           f"({len(df)} rows{': ' + counts if counts else ''})")


def require_finite(df: pd.DataFrame, path, columns) -> None:
    """Refuse ``ok`` rows whose ``columns`` are not finite numbers: a damaged file."""
    ok = df["status"] == "ok"
    for col in columns:
        v = df.loc[ok, col].to_numpy(dtype=float)
        bad = ~np.isfinite(v)
        if bad.any():
            first = df.loc[ok].iloc[int(np.flatnonzero(bad)[0])]
            where = f" (point_id {first['point_id']})" if "point_id" in df.columns else ""
            raise StorageError(f"{path}: damaged file: {col} is {v[bad][0]} in {int(bad.sum())} ok rows{where}")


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


#: rows per batch of a streamed read (:func:`scan_results`): what bounds a post-processor's memory
BATCH_ROWS = 1 << 17


def results_schema(path: Path, what: str, kinds: tuple[str, ...]) -> tuple[list[str], dict]:
    """The column names and provenance of a results (or fronts) file, its kind checked, from its
    footer alone (no rows read)."""
    import pyarrow.parquet as pq

    if not path.is_file():
        raise StorageError(f"{path}: {'is a directory, not a' if path.is_dir() else 'no such'} {what} file")
    try:
        meta = provenance_of(path)
        names = list(pq.read_schema(path).names)
    except StorageError:
        raise
    except Exception as exc:
        raise StorageError(f"{path}: not a readable Parquet file ({exc.__class__.__name__})") from None
    for col in ("model", "status"):
        if col not in names:
            raise StorageError(f"{path}: not a suspsweep results file (no column {col!r})")
    require_file_type(names, meta, path, kinds)
    return names, meta


def file_columns(path: str | Path) -> list[str]:
    """The column names of a results file, from its footer (refused in one line if it is not one)."""
    return results_schema(Path(path), "results", RESULTS_FILE_TYPES)[0]


def results_columns(names, objectives=(), keep=()) -> list[str]:
    """The columns a post-processor reads of a results file with columns ``names``: the point's
    identity (``point_id``, ``model``, ``status``, a scenario's columns, every parameter),
    :data:`CORE_METRICS` and ``objectives`` with their standard errors, the limit flags, and ``keep``;
    not the other metrics (extremes, positions, ...)."""
    from suspsweep.physics.metrics import METRICS

    metrics = set(METRICS) | {f"{m}_se" for m in METRICS}
    wanted = {*CORE_METRICS, *objectives}
    wanted |= {f"{o}_se" for o in wanted} | {"safety_ok", "travel_ok", "status"} | set(keep)
    return [c for c in names if c not in metrics or c in wanted]


def _check_rows(df: pd.DataFrame, path) -> None:
    """The checks of every results table read: text ``model`` and ``status``, numeric metrics and
    parameters, finite metrics in ``ok`` rows (and :data:`CORE_METRICS` present)."""
    from suspsweep.physics.models import ALL_PARAMS
    from suspsweep.physics.metrics import NUMERIC_METRICS

    _require_text(df, path, "model")
    _require_text(df, path, "status")
    numeric = [c for c in NUMERIC_METRICS + tuple(ALL_PARAMS) if c in df.columns]
    require_columns(df, path, numeric, numeric=True)
    ok = df["status"] == "ok"
    metrics = [c for c in NUMERIC_METRICS if c in df.columns]
    infinite = [c for c in metrics if np.isinf(df.loc[ok, c].to_numpy(dtype=float)).any()]
    require_finite(df, path, infinite + [c for c in CORE_METRICS if c in df.columns])


def _read_columns(names: list[str], columns, path) -> list[str] | None:
    if columns is None:
        return None
    wanted = list(dict.fromkeys(["model", "status", *columns]))
    return [c for c in names if c in wanted]  # the file's order; an absent column is the caller's to name


def load_results(path: str | Path, kinds: tuple[str, ...] = RESULTS_FILE_TYPES, require_ok: bool = True,
                 what: str = "results", columns=None, rows=None) -> tuple[pd.DataFrame, dict]:
    """A results (or, with ``kinds=("fronts",)``, fronts) Parquet file and its ``suspsweep``
    provenance: the one reader of every post-processor.

    ``columns`` (with ``model`` and ``status`` always) and ``rows`` (``rows(batch) -> bool mask``)
    keep only what a command needs: with ``rows`` the file is read a batch at a time
    (:func:`scan_results`), every row checked and only the kept ones held.

    Refused with one line naming the file: another provenance ``kind`` (a fronts file is not a
    results file), provenance that is not a JSON object, a ``model`` or ``status`` column that is
    not text, non-numeric metric or parameter columns, ``ok`` rows whose metrics are infinite (or,
    for :data:`CORE_METRICS`, missing), and, with ``require_ok``, a file without an ``ok`` point.
    """
    import pyarrow.parquet as pq

    path = Path(path)
    if rows is not None:
        meta, batches = scan_results(path, columns, kinds, what=what, require_ok=require_ok)
        kept = [batch[rows(batch)] for batch in batches]
        if not kept:  # a file of no rows
            names = results_schema(path, what, kinds)[0]
            return pq.read_schema(path).empty_table().select(_read_columns(names, columns, path) or names).to_pandas(), meta
        return pd.concat(kept, ignore_index=True), meta
    names, meta = results_schema(path, what, kinds)
    try:
        df = pq.read_table(path, columns=_read_columns(names, columns, path)).to_pandas()
    except Exception as exc:
        raise StorageError(f"{path}: not a readable Parquet file ({exc.__class__.__name__})") from None
    _check_rows(df, path)
    if require_ok:
        require_ok_points(df, path)
    return df, meta


def scan_results(path: str | Path, columns=None, kinds: tuple[str, ...] = RESULTS_FILE_TYPES,
                 batch_rows: int = BATCH_ROWS, what: str = "results", require_ok: bool = True):
    """A results file as ``(provenance, batches)``: ``batches`` yields pandas.DataFrames of at most
    ``batch_rows`` rows, in the file's order, each checked as :func:`load_results` checks a whole
    file, so that memory holds one batch, never the file. A file without an ``ok`` point is
    refused once every batch is read (unless not ``require_ok``)."""
    import pyarrow.parquet as pq

    path = Path(path)
    names, meta = results_schema(path, what, kinds)
    read = _read_columns(names, columns, path)

    def batches():
        ok, rows, statuses = 0, 0, {}
        try:
            reader = pq.ParquetFile(path, pre_buffer=False)  # pre-buffering keeps what it read: memory grew with the file
            stream = reader.iter_batches(batch_size=batch_rows, columns=read)
        except Exception as exc:
            raise StorageError(f"{path}: not a readable Parquet file ({exc.__class__.__name__})") from None
        while True:
            try:
                batch = next(stream, None)
            except Exception as exc:  # a damaged data page
                raise StorageError(f"{path}: not a readable Parquet file ({exc.__class__.__name__})") from None
            if batch is None:
                break
            df = batch.to_pandas()
            _check_rows(df, path)
            rows += len(df)
            counts = df["status"].value_counts()
            for k, v in counts.items():
                statuses[k] = statuses.get(k, 0) + int(v)
            ok += int(counts.get("ok", 0))
            yield df
        if ok == 0 and require_ok:
            shown = ", ".join(f"{k} {v}" for k, v in statuses.items())
            raise StorageError(f"{path}: no ok points to work on ({rows} rows{': ' + shown if shown else ''})")

    return meta, batches()


def config_of(meta: dict, path, source: str | None = None):
    """The validated config a file was computed with, from its provenance: the stored config
    (without its output), its relative paths against the folder of the config file it names.
    ``path`` is the file (named when it has no config), ``source`` labels the config in its
    validation errors (default: ``path``)."""
    from suspsweep.config import config_from_dict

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
        from suspsweep.config import scenarios_of

        meta["config"] = scenarios_of(config_of(meta, str(path)))[scenario].config.to_dict()
    if entry is not None:
        meta["road"] = {**meta.get("road", {}), **entry.get("road", {})}
        meta["seed"] = entry.get("road_seed", meta.get("seed"))
    return rows, meta


def load_timeseries(path: str | Path) -> tuple[pd.DataFrame, dict]:
    """A time-series Parquet file (``suspsweep simulate --out``) and its provenance."""
    path = Path(path)
    ts, meta = read_parquet(path, "time-series")
    if "t" not in ts.columns or "zc_acc" not in ts.columns:
        raise StorageError(f"{path}: not a suspsweep time series (columns t, zc_acc, ... expected)")
    require_columns(ts, path, [c for c in ("t", "zc_acc", "zc_iso", "fdyn", "zcw") if c in ts.columns], numeric=True)
    return ts, meta


def json_copy(d):
    import json

    return json.loads(json.dumps(d))


def vehicle_of(meta: dict) -> Vehicle:
    """The vehicle a results file was computed with (defaults when the provenance lacks it)."""
    return VehicleConfig(**meta.get("config", {}).get("vehicle", {})).to_vehicle()


#: provenance marker: the input paths it records are relative to the folder of the file holding it
RELATIVE_TO_FILE = {"paths_relative_to": "this file"}


def relative_to_file(path: str | Path, recorder: str | Path) -> str:
    """``path`` (as given, from the working directory) relative to the folder of ``recorder``, the
    file that will record it, so that the pair can move, or be read from elsewhere, together."""
    import os

    try:
        return os.path.relpath(Path(path).resolve(), Path(recorder).resolve().parent)
    except (OSError, ValueError):  # another drive
        return str(Path(path).resolve())


def recorded_path(path: str, recorder: str | Path, meta: dict) -> Path:
    """An input path a file's provenance records, resolved: from the recording file's folder
    (:data:`RELATIVE_TO_FILE`); in older files, which stored it from the working directory of the
    run, from there if it is there, else from the recording file's folder."""
    p = Path(path)
    if p.is_absolute():
        return p
    beside = Path(recorder).parent / p
    if meta.get("paths_relative_to") == RELATIVE_TO_FILE["paths_relative_to"]:
        return beside
    return p if p.exists() else beside
