"""Part files of an interrupted run or refinement, and which of them a resume may trust.

``run`` keeps each finished chunk, ``refine`` each finished batch, as a Parquet file in the part
directory ``<out>.parts/``; the append-only log :data:`CHUNK_LOG` records each file's SHA-256 and
point ids when it is written. A resume reuses a part only when :func:`verify_part` finds its bytes,
columns and point ids as recorded; any other part is recomputed.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Collection, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from suspsweep import __version__
from suspsweep.config import StudyConfig
from suspsweep.errors import SweepError
from suspsweep.physics.metrics import METRICS, RMS_METRICS
from suspsweep.files.storage import arrow_table, sha256_of, write_text_atomic
from suspsweep.engine.provenance import numeric_config, changed_keys, source_digest, flat_config

if TYPE_CHECKING:  # a run builds Arrow tables; pandas loads only when a DataFrame is asked for
    import pyarrow as pa


CHUNK_LOG = "chunks.jsonl"  # one line per finished part: file, sha256, point ids (append-only)


def part_records(pdir: Path) -> dict[str, dict]:
    """``file name -> record`` of the part log (the last record of a file wins); a torn or
    garbled line (a kill while appending) is skipped."""
    out = {}
    log = pdir / CHUNK_LOG
    if not log.is_file():
        return out
    for line in log.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            rec = json.loads(line)
        except ValueError:
            continue
        if isinstance(rec, dict) and isinstance(rec.get("file"), str) and (
                isinstance(rec.get("point_ids"), list)
                or isinstance(rec.get("first"), int) and isinstance(rec.get("stop"), int) and rec["stop"] >= rec["first"]):
            out[rec["file"]] = rec
    return out


def record_ids(record: dict) -> np.ndarray:
    """The point ids a part record lists: ``point_ids`` (a list), or the range ``first .. stop - 1``."""
    if isinstance(record.get("point_ids"), list):
        return np.asarray(record["point_ids"], dtype=np.int64)
    return np.arange(record["first"], record["stop"], dtype=np.int64)


def record_size(record: dict) -> int:
    """How many points a part record lists (without building them)."""
    if isinstance(record.get("point_ids"), list):
        return len(record["point_ids"])
    return record["stop"] - record["first"]


def append_record(pdir: Path, record: dict) -> None:
    """Append one record (``file``, ``sha256``, ``point_ids``) to the part log."""
    with open(pdir / CHUNK_LOG, "a", encoding="utf-8") as fh:
        fh.write(json.dumps(record) + "\n")


def record_part(pdir: Path, part: Path, point_ids: Sequence[int]) -> None:
    """Record a part file just written: its checksum and point ids (a consecutive run of ids as its
    ``first`` and ``stop``, so that the log of a large study stays small)."""
    ids = np.asarray(point_ids, dtype=np.int64)
    record = {"file": part.name, "sha256": sha256_of(part)}
    if len(ids) and ids[-1] - ids[0] + 1 == len(ids) and np.all(np.diff(ids) == 1):
        record.update(first=int(ids[0]), stop=int(ids[-1]) + 1)
    else:
        record["point_ids"] = ids.tolist()
    append_record(pdir, record)


def verify_part(part: Path, record: dict | None, expected_columns: Sequence[str] | None = None,
                valid_ids: Collection[int] | None = None,
                expected_ids: Sequence[int] | None = None, of: str = "sweep") -> tuple[pa.Table | None, str | None]:
    """``(table, None)`` for a part that can be trusted, else ``(None, why)`` (``why`` is None for a
    part with no record: written just before a kill, before its log line, so not verifiable).

    Trusted means: its bytes match the checksum recorded when it was written, its columns are
    ``expected_columns`` (in order; ``of`` names whose they are in ``why``), its point ids are the recorded ones, within ``valid_ids`` and,
    if given, exactly ``expected_ids``.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    if record is None:
        return None, None
    if sha256_of(part) != record.get("sha256"):
        return None, "its bytes do not match the checksum recorded when it was written"
    try:
        table = pq.ParquetFile(part).read()
    except Exception as exc:
        return None, f"unreadable ({exc.__class__.__name__})"
    names = table.column_names
    ids = None
    if "point_id" in names and pa.types.is_int64(table.schema.field("point_id").type) and table.column("point_id").null_count == 0:
        ids = int_column(table, "point_id")
    if expected_columns is not None and names != list(expected_columns):
        missing = sorted(set(expected_columns) - set(names)) or sorted(set(names) - set(expected_columns))
        return None, f"its columns are not the {of}'s ({', '.join(map(str, missing[:3])) or 'order'})"
    if ids is None or not np.array_equal(ids, record_ids(record)):
        return None, "its point ids are not the recorded ones"
    if valid_ids is not None and len(ids):
        if isinstance(valid_ids, range):  # a sweep's ids: every id from its first to its last
            inside = valid_ids.start <= int(ids.min()) and int(ids.max()) < valid_ids.stop
        else:
            inside = set(ids.tolist()) <= (valid_ids if isinstance(valid_ids, (set, frozenset)) else set(valid_ids))
        if not inside:
            return None, "it holds point ids that are not in this sweep"
    if expected_ids is not None and not np.array_equal(ids, np.asarray(expected_ids, dtype=np.int64)):
        return None, "its point ids are not the ones this step numbers"
    return table, None



def int_column(table: pa.Table, name: str) -> np.ndarray:
    """An int64 column without nulls of an Arrow table as numpy, from its buffers (Arrow's
    ``to_numpy`` imports pandas, 0.3-0.4 s, which a run never needs)."""
    chunks = [np.frombuffer(c.buffers()[1], dtype=np.int64, count=len(c), offset=c.offset * 8)
              for c in table.column(name).chunks]
    return np.concatenate(chunks).astype(np.int64, copy=False) if chunks else np.zeros(0, dtype=np.int64)


def parts_dir(out: Path) -> Path:
    return out.with_name(out.name + ".parts")


MANIFEST = "manifest.json"


def _load_manifest(pdir: Path) -> dict:
    manifest = pdir / MANIFEST
    if not manifest.is_file():
        raise SweepError(f"{pdir}: part directory without {MANIFEST}; remove it or run with --force")
    try:
        man = json.loads(manifest.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise SweepError(f"{manifest}: not a suspsweep manifest ({exc.__class__.__name__}); "
                         "run with --force to start over") from None
    if not isinstance(man, dict) or "fingerprint" not in man:
        raise SweepError(f"{manifest}: not a suspsweep manifest (no fingerprint); run with --force to start over")
    return man


def _chunk_records(pdir: Path) -> dict[str, dict]:
    """The chunk log; a torn or garbled line (a kill while appending) is skipped."""
    return part_records(pdir)


def add_counts(counts: dict, models: np.ndarray, statuses: np.ndarray) -> dict:
    """Add a chunk's points to ``counts`` (model -> status -> points)."""
    from collections import Counter

    for (kind, status), k in Counter(zip(models.tolist(), statuses.tolist())).items():  # no sort of Python strings
        into = counts.setdefault(str(kind), {})
        into[str(status)] = into.get(str(status), 0) + k
    return counts


def most_first(counts: dict) -> dict:
    """``counts`` (model -> status -> points) with each model's statuses most points first (then by name)."""
    return {m: dict(sorted(c.items(), key=lambda kv: (-kv[1], kv[0]))) for m, c in counts.items()}


def read_parts(pdir: Path, fp: str, cfg: StudyConfig | None = None, columns: Sequence[str] | None = None,
               total: int | None = None, digests: dict | None = None,
               log: Callable[[str], None] | None = None) -> tuple[np.ndarray, dict]:
    """Which points of an interrupted run are finished in parts that can be trusted: a bool per
    point id ``0 .. total - 1``, and their counts per model and status. The parts are checked one at
    a time and none is kept in memory.

    A chunk is reused only when its bytes match the checksum recorded when it was written, its
    columns are the sweep's (``columns``: the point columns, the metric columns follow), and its
    point ids are the recorded ones and points of this sweep; any other chunk is deleted (its
    points are recomputed) and ``log`` is told why. A point in two kept chunks is kept in the
    first (by file name) only.
    """
    man = _load_manifest(pdir)
    found = man.get("fingerprint")
    if found != fp:
        _refuse_other_config(pdir, man, fp, cfg, digests)
    say = log or (lambda message: None)
    records = _chunk_records(pdir)
    expected_cols = None if columns is None else list(columns) + list(METRICS)
    if expected_cols is not None and cfg is not None and (cfg.simulation.road_replicates > 1 or cfg.simulation.road_batches):
        expected_cols += [f"{m}_se" for m in RMS_METRICS]
    n = int(total if total is not None else man.get("total", 0))
    done = np.zeros(n, dtype=bool)
    counts: dict = {}
    kept, unrecorded = [], 0
    for f in sorted(pdir.glob("chunk-*.parquet")):
        rec = records.get(f.name)
        frame, why = verify_part(f, rec, expected_cols, range(n))
        if rec is None:
            unrecorded += 1  # written just before a kill, before its log line: not verifiable
        elif frame is not None:
            ids = record_ids(rec)
            if done[ids].any():  # two chunks hold a point (cannot happen in a run of ours): the first counts
                why = "its points are in another chunk already"
            else:
                done[ids] = True
                add_counts(counts, np.asarray(frame.column("model").to_pylist(), dtype=object),
                           np.asarray(frame.column("status").to_pylist(), dtype=object))
                kept.append(rec)
                continue
        if why:
            say(f"{f}: damaged chunk: {why}; its {record_size(rec) if rec else 0} points are recomputed")
        f.unlink(missing_ok=True)
    if unrecorded:
        say(f"{pdir}: {unrecorded} chunk(s) written just before the interruption were not recorded; recomputed")
    # the log now lists exactly the chunks that are kept
    write_text_atomic(pdir / CHUNK_LOG, "".join(json.dumps(r) + "\n" for r in kept))
    return done, counts


def _refuse_other_config(pdir: Path, man: dict, fp: str, cfg, digests) -> None:
    """Parts whose manifest has another fingerprint: say what differs, in one line (raises)."""
    found = man.get("fingerprint")
    old_inputs = man.get("inputs") or {}
    for key, new in (digests or {}).items():
        if key in old_inputs and old_inputs[key].get("sha256") != new["sha256"]:
            raise SweepError(f"{pdir}: {key} {new['path']} changed since the parts were computed; "
                             "run with --force to start over")
    if man.get("version") not in (None, __version__):
        why = f"suspsweep {man['version']} (this is {__version__})"
    elif isinstance(man.get("config"), dict) and cfg is not None:
        keys = changed_keys(man["config"], numeric_config(cfg))
        old_sha = {k: v.get("sha256") for k, v in old_inputs.items() if isinstance(v, dict)}
        if keys:
            why = "a config that differs in " + ", ".join(keys[:8]) + (f" and {len(keys) - 8} more" if len(keys) > 8 else "")
            old = flat_config(man["config"])  # flattened once: dotted key -> the parts' value
            settable = [k for k in keys[:8] if "[" not in k and k in old and not isinstance(old[k], (dict, list))]
            if settable and len(settable) == len(keys):
                # the finished points are not lost: the same run with the parts' values resumes them
                sets = " ".join(f"--set {k}={old[k]}" for k in settable)
                raise SweepError(f"{pdir}: parts were computed from {why} (the parts: "
                                 + ", ".join(f"{k}={old[k]}" for k in settable)
                                 + f"); resume them with the same command and {sets}, or run with --force to start over")
        elif man.get("source") not in (None, source_digest()):
            why = "suspsweep source code edited since (same version number)"
        elif old_sha != {k: v["sha256"] for k, v in (digests or {}).items()}:
            why = "different input files"
        else:  # same config, version, source and inputs: the manifest's own fingerprint was changed
            raise SweepError(f"{pdir / MANIFEST}: its fingerprint {found} does not match its own config "
                             "(an edited or damaged manifest); run with --force to start over")
    else:
        why = f"a different config or version (fingerprint {found} != {fp})"
    raise SweepError(f"{pdir}: parts were computed from {why}; run with --force to start over")


#: rows per row group of a results file written from its parts (about 40-60 MB of columns in memory)
ROW_GROUP_ROWS = 1 << 17


def merged_parts(pdir: Path, total: int, rows: int = ROW_GROUP_ROWS) -> Iterator[pa.Table]:
    """The recorded chunks of ``pdir`` as tables of ``rows`` consecutive point ids each (the last
    shorter), in ``point_id`` order, for ids ``0 .. total - 1``: what the results file is written
    from, a row group at a time. A chunk is read when the first of its ids is due and dropped
    after its last, so memory holds one output table and the chunks that overlap it, never the
    study; each chunk's bytes are checked against the checksum recorded when it was written.

    Raises
    ------
    SweepError
        A chunk changed on disk since it was written, or a point is missing.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    entries = []
    for rec in _chunk_records(pdir).values():
        ids = record_ids(rec)
        if len(ids):
            entries.append((int(ids.min()), int(ids.max()), rec["file"], rec))
    entries.sort()
    active: dict[str, tuple[int, pa.Table]] = {}  # file -> (its last id, its table)
    nxt = 0
    for a in range(0, total, rows):
        b = min(total, a + rows)
        while nxt < len(entries) and entries[nxt][0] < b:
            first, last, name, rec = entries[nxt]
            part = pdir / name
            if not part.is_file():
                raise SweepError(f"{part}: recorded but gone; rerun with --resume to recompute its points")
            if sha256_of(part) != rec.get("sha256"):
                raise SweepError(f"{part}: changed on disk since it was written (checksum); "
                                 "rerun with --resume to recompute it")
            active[name] = (last, pq.ParquetFile(part).read())  # not read_table: it imports pandas
            nxt += 1
        pieces = []
        for name, (last, table) in list(active.items()):
            ids = int_column(table, "point_id")
            if np.all(np.diff(ids) > 0):  # a chunk's ids increase: the window's rows are one slice
                lo, hi = np.searchsorted(ids, [a, b])
                pieces.append(table.slice(lo, hi - lo))
            else:
                inside = np.flatnonzero((ids >= a) & (ids < b))
                pieces.append(table.take(arrow_table({"row": inside}).column("row")))
            if last < b:
                del active[name]
        out = pa.concat_tables(pieces) if pieces else None
        got = int_column(out, "point_id") if out is not None else np.zeros(0, np.int64)
        if len(got) != b - a or np.any(np.diff(got) <= 0):
            order = np.argsort(got, kind="stable")
            keep = np.ones(len(order), dtype=bool)
            keep[1:] = got[order[1:]] != got[order[:-1]]  # a point twice: its first row
            order = order[keep]
            if len(order) != b - a:
                missing = sorted(set(range(a, b)) - set(got.tolist()))
                raise SweepError(f"{pdir}: point {missing[0]} is in no recorded chunk ({len(missing)} missing); "
                                 "rerun with --resume to compute them")
            out = out.take(arrow_table({"row": order}).column("row"))
        yield out


def kept_points(pdir: Path) -> int:
    """Points that a ``resume`` of ``pdir`` will reuse: those of the recorded chunks still there."""
    if not pdir.is_dir():
        return 0
    return sum(record_size(r) for r in _chunk_records(pdir).values() if (pdir / r["file"]).is_file())
