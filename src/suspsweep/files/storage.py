"""Files at the lowest level: atomic writes, output locks, Parquet and CSV tables with their provenance and units.

The readers of whole result files (their file types and checks) are in :mod:`suspsweep.files.results`.

Parquet files carry a JSON document under the schema metadata key ``suspsweep`` (resolved
config, package version, road seed, ...) and stay readable by plain pandas/pyarrow.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import errno
import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from suspsweep.errors import EnvironmentFailure, StorageError

if TYPE_CHECKING:  # pandas and pyarrow load on first use (CLI start-up)
    import pandas as pd
    import pyarrow as pa

METADATA_KEY = b"suspsweep"


def sha256_of(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class OutputLock:
    """An exclusive lock on one output (``<out>.lock``, ``fcntl.flock``), held while a command writes.

    The OS releases it when the holder dies, so a lock file left by a dead process is taken over. A
    second writer gets a :class:`StorageError` naming the output, the holding command and its PID:
    the lock file only appears (a hard link to a locked temporary file) with that PID already in it.
    A lock path that is a symbolic link, or anything but a regular file, is refused and never
    written through. Folders made for the lock are removed again if still empty on release.
    """

    owner = "run"  # the command a second writer is told about (the CLI sets it per command)

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.path = self.out.with_name(self.out.name + ".lock")
        self.fd = None
        self.made: list[Path] = []

    def __enter__(self):
        try:
            self.made = _make_folders(self.out, self.path.parent)
            try:
                self.fd = self._acquire()
            except BaseException:
                _remove_empty(self.made)
                raise
        except OSError as exc:  # the folder takes no new file: say so of the output, not of the lock's temporary
            raise EnvironmentFailure(f"cannot write {self.out}: {exc.strerror or exc} (creating a file in "
                                     f"{self.path.parent} failed)") from None
        return self

    def _acquire(self) -> int:
        import fcntl

        # a short name of its own (not the output's): an output name near the file system's limit still locks
        tmp = self.path.with_name(f".suspsweep-lock.{os.getpid()}.{os.urandom(4).hex()}")
        fd = os.open(tmp, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, _file_mode())
        try:
            os.write(fd, f"{os.getpid()} {self.owner}\n".encode())
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # nobody else knows this file yet
            for _ in range(50):
                try:
                    os.link(tmp, self.path, follow_symlinks=False)  # fails if anything has the name
                    return fd
                except FileExistsError:
                    self._refuse_or_clear()  # raises while a live holder has it
                except OSError as exc:
                    if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EMLINK):
                        raise
                    return self._acquire_without_links(fd)  # a file system without hard links
            raise StorageError(f"{self.out}: cannot take the lock {self.path}: it keeps changing hands")
        except BaseException:
            os.close(fd)
            raise
        finally:
            tmp.unlink(missing_ok=True)

    def _acquire_without_links(self, tmp_fd: int) -> int:
        """Exclusive creation of the lock file itself; a reader may then briefly see it empty."""
        import fcntl

        os.close(tmp_fd)
        for _ in range(50):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, _file_mode())
            except FileExistsError:
                self._refuse_or_clear()
                continue
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            os.write(fd, f"{os.getpid()} {self.owner}\n".encode())
            return fd
        raise StorageError(f"{self.out}: cannot take the lock {self.path}: it keeps changing hands")

    def _refuse_or_clear(self) -> None:
        """The lock file exists: refuse if its holder is alive, else remove the dead holder's file."""
        import fcntl
        import stat
        import time

        try:
            fd = os.open(self.path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
        except FileNotFoundError:
            return  # released meanwhile
        except OSError:  # ELOOP: a symbolic link
            fd = None
        try:
            if fd is None or not stat.S_ISREG(os.fstat(fd).st_mode):
                raise StorageError(f"{self.path}: lock file is a symbolic link or not a regular file; "
                                   "refusing to write through it (remove it)")
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                if not _same_file(self.path, fd):
                    return  # the holder released it and another took the name: look again
                text = ""
                for _ in range(20):  # only a file system without hard links shows it empty, briefly
                    text = os.pread(fd, 256, 0).decode(errors="replace")
                    if text.strip():
                        break
                    time.sleep(0.01)
                pid, _, owner = text.strip().partition(" ")
                raise StorageError(f"{self.out}: another suspsweep {owner.strip() or 'run'} (pid {pid or 'unknown'}) "
                                   "is writing this output; wait for it to finish or stop it") from None
            if _same_file(self.path, fd):  # nobody holds it: its holder died
                os.unlink(self.path)
        finally:
            if fd is not None:
                os.close(fd)

    def __exit__(self, *exc):
        if self.fd is not None:
            if _same_file(self.path, self.fd):
                self.path.unlink()  # while still locked: nobody can hold the old inode
            os.close(self.fd)
            self.fd = None
            _remove_empty(self.made)
        return False


def _same_file(path: Path, fd: int) -> bool:
    """Whether ``path`` (not followed if a link) is the file open as ``fd``."""
    try:
        st, fst = os.stat(path, follow_symlinks=False), os.fstat(fd)
    except FileNotFoundError:
        return False
    return (st.st_dev, st.st_ino) == (fst.st_dev, fst.st_ino)


def _make_folders(out: Path, folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; the ones created, deepest first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    for f in reversed(missing):
        try:
            f.mkdir()
        except FileExistsError:
            if not f.is_dir():
                raise StorageError(f"{out}: cannot write: a file stands where its folder should be") from None
        except NotADirectoryError:
            raise StorageError(f"{out}: cannot write: a file stands where its folder should be") from None
    return missing


def _remove_empty(folders: list[Path]) -> None:
    """Remove each of ``folders`` (deepest first) that is empty; keep the others."""
    for f in folders:
        try:
            f.rmdir()
        except OSError:
            return


def arrow_table(columns) -> pa.Table:
    """Named numpy columns as an Arrow table, typed as suspsweep's Parquet files have always been
    (as pandas wrote them): a NaN is a null (a parameter a model does not have, a metric it does
    not give), text is ``large_string``, flags are ``bool``.

    Built from the arrays' buffers (``pyarrow.Array.from_buffers``), because ``pyarrow.array``
    imports pandas (0.3-0.4 s) to look for pandas types, which a run never has.
    """
    import pyarrow as pa

    return pa.Table.from_arrays([_arrow_array(np.asarray(v)) for v in columns.values()], names=list(columns))


def _arrow_array(values: np.ndarray) -> pa.Array:
    import pyarrow as pa

    n = len(values)
    if values.dtype == object:
        if all(isinstance(v, str) for v in values):
            # the distinct strings in order of appearance and each value's code, by a dict: a sort of
            # Python strings (np.unique) took ~50 ms a column of a 16 000-point chunk, under the GIL
            index: dict[str, int] = {}
            codes = np.fromiter((index.setdefault(v, len(index)) for v in values), dtype=np.int64, count=n)
            labels = list(index)
            encoded = [label.encode() for label in labels]
            offsets = np.zeros(len(encoded) + 1, dtype=np.int64)
            offsets[1:] = np.cumsum([len(e) for e in encoded])
            dictionary = pa.Array.from_buffers(pa.large_string(), len(encoded),
                                               [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded))])
            return dictionary.take(_arrow_array(codes))
        values = np.array(values.tolist())  # numbers or flags held as objects (a scenario's assignments)
        if values.dtype == object:
            raise TypeError(f"cannot store a column of mixed types ({sorted({type(v).__name__ for v in values})})")
    if values.dtype.kind == "b":
        return pa.Array.from_buffers(pa.bool_(), n, [None, pa.py_buffer(np.packbits(values, bitorder="little"))])
    if values.dtype.kind not in "iuf":
        raise TypeError(f"cannot store a column of dtype {values.dtype}")
    values = np.ascontiguousarray(values)
    validity = None
    if values.dtype.kind == "f":
        missing = np.isnan(values)
        if missing.any():
            validity = pa.py_buffer(np.packbits(~missing, bitorder="little"))
    return pa.Array.from_buffers(pa.from_numpy_dtype(values.dtype), n, [validity, pa.py_buffer(values)])


def _with_metadata(table: pa.Table, metadata: dict | None, units: dict[str, str] | None = None) -> pa.Table:
    """``table`` with each unit in its field's metadata and the provenance under :data:`METADATA_KEY`."""
    import pyarrow as pa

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


def provenance_stamp(kind: str, cfg=None, with_config: bool = True) -> dict:
    """What every file suspsweep writes says about itself: its ``kind``, the package and library
    versions and, with a config, its source (relative to the working directory), road seed and
    (``with_config``) the resolved config."""
    from suspsweep import __version__

    out = {"kind": kind, "version": __version__, "versions": package_versions()}
    if cfg is not None:
        out["source"] = display_path(cfg.source)
        out["seed"] = getattr(cfg.road, "seed", None)
        if with_config:
            out["config"] = cfg.to_dict()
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


def is_disk_full(exc: BaseException) -> bool:
    """An OSError for a full device (pyarrow reports it without an errno, in its message)."""
    return isinstance(exc, OSError) and (exc.errno in (errno.ENOSPC, errno.EDQUOT)
                                         or "No space left on device" in str(exc))


def _atomic(path: str | Path, write, commit=None) -> Path:
    """Call ``write(tmp_path)``, then rename the temporary file onto ``path`` (mode 0644 by umask);
    ``commit(tmp, path)``, when given, does the rename (and what must go with it)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise StorageError(f"{path}: cannot write: a file stands where its folder should be") from None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        if is_disk_full(exc):
            raise EnvironmentFailure(f"no space left on device while writing {path}") from None
        raise
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, _file_mode())
        (commit or os.replace)(tmp, path)
    except IsADirectoryError:
        Path(tmp).unlink(missing_ok=True)
        raise StorageError(f"{path}: output is a directory; give a file name") from None
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        if is_disk_full(exc):
            raise EnvironmentFailure(f"no space left on device while writing {path}") from None
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_parquet_atomic(df: pd.DataFrame, path: str | Path, metadata: dict | None = None,
                         units: dict[str, str] | None = None) -> Path:
    """Write ``df`` to ``path`` through a temporary file and an atomic rename.

    ``units`` (column -> unit string) go into each Arrow field's metadata under ``unit``.
    """
    import pyarrow as pa

    return write_table_atomic(pa.Table.from_pandas(df, preserve_index=False), path, metadata, units)


def write_table_atomic(table: pa.Table, path: str | Path, metadata: dict | None = None,
                       units: dict[str, str] | None = None) -> Path:
    """:func:`write_parquet_atomic` for an Arrow table (no pandas: what ``suspsweep run`` writes)."""
    import pyarrow.parquet as pq

    table = _with_metadata(table, metadata, units)
    return _atomic(path, lambda tmp: pq.write_table(table, tmp))


def write_tables_atomic(tables, path: str | Path, metadata: dict | None = None,
                        units: dict[str, str] | None = None, commit=None) -> Path:
    """One Parquet file from an iterable of Arrow tables of one schema, each written as it comes
    as one row group (``pyarrow.parquet.ParquetWriter``), through a temporary file and an atomic
    rename (``commit(tmp, path)`` when given): a results file larger than memory, read back as the
    concatenation of the tables."""
    import pyarrow.parquet as pq

    def write(tmp):
        writer = None
        try:
            for table in tables:
                table = _with_metadata(table, metadata, units)
                if writer is None:
                    writer = pq.ParquetWriter(tmp, table.schema)
                writer.write_table(table, row_group_size=max(table.num_rows, 1))
        finally:
            if writer is not None:
                writer.close()
        if writer is None:
            raise ValueError(f"{path}: no table to write")

    return _atomic(path, write, commit)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write a text file (UTF-8) atomically."""
    return _atomic(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def save_figure_atomic(fig, path: str | Path, **kwargs) -> Path:
    """``fig.savefig`` to ``path`` atomically (the format follows the suffix of ``path``)."""
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    return _atomic(path, lambda tmp: fig.savefig(tmp, format=fmt, **kwargs))


def sidecar_path(path: str | Path) -> Path:
    """The provenance sidecar of a CSV file: ``<file>.json`` beside it (``table1.csv.json``)."""
    path = Path(path)
    return path.with_name(path.name + ".json")


def csv_columns(columns) -> dict[str, dict]:
    """Column -> ``{"unit", "meaning"}`` of a CSV file's columns (:mod:`suspsweep.files.nomenclature`;
    the maps table's ``qfdyn_<param>`` / ``qsusp_<param>`` take the parameter's unit). A column
    suspsweep does not know gets ``None``s."""
    from suspsweep.files.nomenclature import COLUMNS

    out = {}
    for c in map(str, columns):
        if c in COLUMNS:
            unit, meaning = COLUMNS[c]
        elif c.split("_", 1)[0] in ("qfdyn", "qsusp") and c.split("_", 1)[-1] in COLUMNS:
            unit = COLUMNS[c.split("_", 1)[1]][0]
            meaning = f"{c.split('_', 1)[1]} as scheduled by the {c.split('_', 1)[0]} map at q"
        else:
            unit = meaning = None
        out[c] = {"unit": unit, "meaning": meaning}
    return out


def write_csv_atomic(df: pd.DataFrame, path: str | Path, provenance: dict | None = None) -> Path:
    """A plain CSV file (a header line of column names, then the rows: what ``pandas.read_csv``,
    ``polars.read_csv``, the ``csv`` module and spreadsheets expect), and with ``provenance`` its
    sidecar :func:`sidecar_path`: ``{"file", "sha256", "columns": {name: {"unit", "meaning"}},
    "provenance"}``. The sidecar is written first: a CSV file is never there without it."""
    path = Path(path)
    text = df.to_csv(index=False)
    if provenance is not None:
        side = {"file": path.name, "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
                "columns": csv_columns(df.columns), "provenance": provenance}
        write_text_atomic(sidecar_path(path), json.dumps(side, indent=2, default=_json_default) + "\n")
    return write_text_atomic(path, text)


def read_csv_provenance(path: str | Path) -> dict:
    """The provenance of a CSV file suspsweep wrote: from its sidecar (:func:`write_csv_atomic`),
    or from the ``# suspsweep: {json}`` first line that older versions wrote; {} when neither."""
    path = Path(path)
    side = sidecar_path(path)
    if side.is_file():
        try:
            doc = json.loads(side.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise StorageError(f"{side}: damaged provenance sidecar of {path.name} ({exc.__class__.__name__})") from None
        prov = doc.get("provenance") if isinstance(doc, dict) else None
        if not isinstance(prov, dict):
            raise StorageError(f"{side}: not a suspsweep provenance sidecar (no 'provenance' object)")
        return prov
    with open(path, encoding="utf-8", errors="replace") as fh:
        first = fh.readline()
    if first.startswith("# suspsweep: "):
        try:
            return json.loads(first[len("# suspsweep: "):])
        except ValueError:
            return {}
    return {}


def read_metadata(path: str | Path) -> dict:
    """The ``suspsweep`` provenance document of a Parquet file ({} when absent)."""
    import pyarrow.parquet as pq

    meta = pq.read_schema(path).metadata or {}
    raw = meta.get(METADATA_KEY)
    return json.loads(raw) if raw else {}


def read_units(path: str | Path) -> dict[str, str]:
    """Column -> unit of a Parquet file written with ``units`` (columns without one are left out)."""
    import pyarrow.parquet as pq

    out = {}
    for f in pq.read_schema(path):
        if f.metadata and b"unit" in f.metadata:
            out[f.name] = f.metadata[b"unit"].decode()
    return out
