"""All file I/O of suspsweep: road profiles in, Parquet tables (with provenance) out.

Parquet files carry a JSON document under the schema metadata key ``suspsweep`` (resolved
config, package version, road seed, ...) and stay readable by plain pandas/pyarrow.
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

METADATA_KEY = b"suspsweep"


class StorageError(ValueError):
    """A file that cannot be read or written as asked (one-line message naming the file)."""


def read_profile(path: str | Path) -> dict[str, np.ndarray]:
    """Read a road profile from CSV or Parquet: columns ``x`` [m] and ``z`` [m], or ``t`` [s] and ``z`` [m]."""
    path = Path(path)
    try:
        if path.suffix.lower() in (".parquet", ".pq"):
            df = pd.read_parquet(path)
        else:
            df = pd.read_csv(path, comment="#")
    except FileNotFoundError:
        raise StorageError(f"{path}: no such road profile file") from None
    except Exception as exc:  # pandas raises many parser types
        raise StorageError(f"{path}: cannot read road profile ({exc.__class__.__name__}: {exc})") from None
    cols = {c.strip().lower(): c for c in df.columns}
    if "z" not in cols or not ({"x", "t"} & set(cols)):
        raise StorageError(f"{path}: road profile needs columns x,z (m) or t,z (s, m); found {', '.join(map(str, df.columns))}")
    out = {"z": df[cols["z"]].to_numpy(dtype=float)}
    axis = "x" if "x" in cols else "t"
    out[axis] = df[cols[axis]].to_numpy(dtype=float)
    if not (np.all(np.isfinite(out["z"])) and np.all(np.isfinite(out[axis]))):
        raise StorageError(f"{path}: road profile holds non-numeric or missing values")
    return out


def _table_with_metadata(df: pd.DataFrame, metadata: dict | None, units: dict[str, str] | None = None) -> pa.Table:
    table = pa.Table.from_pandas(df, preserve_index=False)
    if units:
        fields = [f.with_metadata({b"unit": units[f.name].encode()}) if f.name in units else f for f in table.schema]
        table = table.cast(pa.schema(fields, metadata=table.schema.metadata))
    if metadata is not None:
        meta = dict(table.schema.metadata or {})
        meta[METADATA_KEY] = json.dumps(metadata, default=_json_default).encode()
        table = table.replace_schema_metadata(meta)
    return table


def _json_default(obj):
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def display_path(path: str | Path) -> str:
    """``path`` relative to the working directory (provenance that does not name this machine's
    folders); ``<stdin>`` and the like unchanged."""
    p = Path(path)
    if str(p).startswith("<") or str(p) == "-":
        return str(p)
    try:
        return os.path.relpath(p.resolve(), Path.cwd().resolve())
    except (OSError, ValueError):  # another drive
        return str(p)


def package_versions() -> dict[str, str]:
    """Versions of suspsweep and the libraries its numbers depend on (provenance)."""
    from importlib.metadata import PackageNotFoundError, version
    import platform

    out = {"python": platform.python_version()}
    for name in ("suspsweep", "numpy", "numba", "scipy", "pandas", "pyarrow"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "unknown"
    return out


def _file_mode() -> int:
    """0666 less the process umask (what ``open()`` would give), not mkstemp's 0600."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def check_output(path: str | Path, force: bool = False) -> Path:
    """Refuse an output path that cannot or may not be written, before anything is computed.

    Raises :class:`StorageError` (one line naming the path) when the path is a directory, when a
    regular file stands where one of its folders should be, or when it exists and ``force`` is off.
    """
    path = Path(path)
    if path.is_dir():
        raise StorageError(f"{path}: output is a directory; give a file name")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise StorageError(f"{path}: cannot write: {parent} is a file, not a folder")
            break
    if path.exists() and not force:
        raise StorageError(f"{path}: output exists; use --force to replace it")
    return path


def check_outputs(paths, force: bool = False) -> None:
    """:func:`check_output` for every path that is not None."""
    for p in paths:
        if p is not None:
            check_output(p, force)


def _atomic(path: str | Path, write) -> Path:
    """Call ``write(tmp_path)``, then rename the temporary file onto ``path`` (mode 0644 by umask)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise StorageError(f"{path}: cannot write: a file stands where its folder should be") from None
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except IsADirectoryError:
        Path(tmp).unlink(missing_ok=True)
        raise StorageError(f"{path}: output is a directory; give a file name") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_parquet_atomic(df: pd.DataFrame, path: str | Path, metadata: dict | None = None,
                         units: dict[str, str] | None = None) -> Path:
    """Write ``df`` to ``path`` through a temporary file and an atomic rename.

    ``units`` (column -> unit string) go into each Arrow field's metadata under ``unit``.
    """
    table = _table_with_metadata(df, metadata, units)
    return _atomic(path, lambda tmp: pq.write_table(table, tmp))


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write a text file (UTF-8) atomically."""
    return _atomic(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def save_figure_atomic(fig, path: str | Path, **kwargs) -> Path:
    """``fig.savefig`` to ``path`` atomically (the format follows the suffix of ``path``)."""
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    return _atomic(path, lambda tmp: fig.savefig(tmp, format=fmt, **kwargs))


def write_csv_atomic(df: pd.DataFrame, path: str | Path, provenance: dict | None = None) -> Path:
    """A CSV file whose first line is ``# suspsweep: {json provenance}`` (``pandas.read_csv(...,
    comment="#")`` skips it)."""
    head = "" if provenance is None else "# suspsweep: " + json.dumps(provenance, default=_json_default) + "\n"
    return write_text_atomic(path, head + df.to_csv(index=False))


def read_metadata(path: str | Path) -> dict:
    """The ``suspsweep`` provenance document of a Parquet file ({} when absent)."""
    meta = pq.read_schema(path).metadata or {}
    raw = meta.get(METADATA_KEY)
    return json.loads(raw) if raw else {}


def read_units(path: str | Path) -> dict[str, str]:
    """Column -> unit of a Parquet file written with ``units`` (columns without one are left out)."""
    out = {}
    for f in pq.read_schema(path):
        if f.metadata and b"unit" in f.metadata:
            out[f.name] = f.metadata[b"unit"].decode()
    return out
