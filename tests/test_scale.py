"""Studies larger than memory: points built from their ids, results streamed to disk a row group at a
time, fronts merged batch by batch, ``info`` from the footer. Each against the whole-table path."""
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from suspsweep import load_config
from suspsweep.engine import parts
from suspsweep.engine.points import point_columns, point_grid
from suspsweep.engine.sweep import run_sweep, run_sweep_detailed

from conftest import interrupted_parts


ROOT = Path(__file__).resolve().parents[1]
SCAN = ROOT / "tests" / "data" / "quick_tire_scan.yaml"  # 4 scenarios x 25 points, exact path


def _whole_grid(cfg) -> dict:
    """The points of a config built the way every sweep built them before chunks were built from
    their ids: each model's axes expanded with meshgrid, models concatenated."""
    from suspsweep.config import axis_values
    from suspsweep.physics.models import ALL_PARAMS, MODEL_PARAMS, resolve_columns

    kinds = [m.kind for m in cfg.models]
    columns = [p for p in ALL_PARAMS if any(p in MODEL_PARAMS[k] for k in kinds)]
    blocks = []
    for m in cfg.models:
        names = list(m.grid)
        axes = [axis_values(m.grid[n]).astype(float) for n in names]
        mesh = np.meshgrid(*axes, indexing="ij")
        n = int(np.prod([a.size for a in axes]))
        blocks.append((m.kind, n, resolve_columns(cfg.vehicle_obj, m.kind, {k: g.ravel() for k, g in zip(names, mesh)}, n)))
    out = {"model": np.concatenate([np.full(n, k, dtype=object) for k, n, _ in blocks])}
    for c in columns:
        out[c] = np.concatenate([full.get(c, np.full(n, np.nan)) for _, n, full in blocks])
    return out


@pytest.mark.parametrize("config", ["paper_fig4.yaml", "whitlock_semiactive.yaml", "load_cases.yaml"])
def test_points_built_from_any_ids_equal_the_expanded_grid(config):
    cfg = load_config(ROOT / "configs" / config)
    whole = _whole_grid(cfg)
    grid = point_grid(cfg)
    assert grid.size == len(whole["model"])
    rng = np.random.default_rng(7)
    for ids in (np.arange(grid.size), np.sort(rng.choice(grid.size, size=min(grid.size, 97), replace=False)),
                np.array([grid.size - 1])):
        got = grid.columns(ids)
        assert list(got) == grid.column_names
        np.testing.assert_array_equal(got["point_id"], ids)
        for c, v in whole.items():
            np.testing.assert_array_equal(got[c], v[ids], err_msg=c)  # NaN == NaN here, bit for bit otherwise


def test_point_columns_is_the_grid_built_for_every_id():
    cfg = load_config(ROOT / "configs" / "paper_fig4.yaml")
    cols = point_columns(cfg)
    whole = _whole_grid(cfg)
    for c, v in whole.items():
        np.testing.assert_array_equal(cols[c], v, err_msg=c)


def test_a_results_file_streamed_in_row_groups_equals_the_sweep_in_memory(tmp_path, monkeypatch):
    """The file is written from the parts a row group at a time (here 7 rows, so chunks of 3 cross
    row-group bounds); read back it is the in-memory sweep, value for value, and pyarrow.dataset and
    duckdb read it directly."""
    cfg = load_config(SCAN, ["execution.chunk_size=3"])
    monkeypatch.setattr(parts, "ROW_GROUP_ROWS", 7)
    monkeypatch.setattr(parts.merged_parts, "__defaults__", (7,))
    out = tmp_path / "r.parquet"
    res = run_sweep_detailed(cfg, out=out, jobs=2)
    assert res.held is None  # nothing assembled in memory
    f = pq.ParquetFile(out)
    assert f.metadata.num_row_groups == -(-100 // 7) and f.metadata.num_rows == 100
    written = pd.read_parquet(out)
    in_memory = run_sweep(cfg, jobs=1)
    pd.testing.assert_frame_equal(written, in_memory, check_exact=True)
    assert res.status_counts() == {"ok": 100}
    import duckdb
    import pyarrow.dataset as ds

    assert ds.dataset(out).count_rows() == 100
    got = duckdb.sql(f"select model, count(*) as n, min(point_id) as lo, max(point_id) as hi "
                     f"from read_parquet('{out}') group by model order by model").fetchall()
    assert got == [("standard", 36, 0, 83), ("type1", 16, 9, 87), ("type2", 48, 13, 99)]


def test_a_resume_with_another_chunk_size_writes_the_same_file(tmp_path):
    """Chunks kept from a run cut into 5s, the rest computed in 8s (so partly finished ranges give
    chunks of the ids left): the file is an uninterrupted run's, every point once, and its
    provenance differs only in the execution block it records."""
    cfg = load_config(SCAN, ["execution.chunk_size=5"])
    out, clean = tmp_path / "r.parquet", tmp_path / "clean.parquet"
    run_sweep(cfg, out=clean, jobs=1)
    interrupted_parts(cfg, out, 4, jobs=1)
    kept = sorted(parts.parts_dir(out).glob("chunk-*.parquet"))
    assert len(kept) == 4
    res = run_sweep_detailed(load_config(SCAN, ["execution.chunk_size=8"]), out=out, jobs=1, resume=True)
    assert (res.reused, res.computed) == (20, 80)
    a, b = pq.read_table(out), pq.read_table(clean)
    assert a.replace_schema_metadata(None).equals(b.replace_schema_metadata(None), check_metadata=True)
    ma, mb = (json.loads(t.schema.metadata[b"suspsweep"]) for t in (a, b))
    assert ma["config"].pop("execution")["chunk_size"] == 8 and mb["config"].pop("execution")["chunk_size"] == 5
    assert ma == mb
    ids = pd.read_parquet(out, columns=["point_id"])["point_id"].to_numpy()
    np.testing.assert_array_equal(ids, np.arange(100))


def test_the_part_log_records_a_run_of_ids_as_its_ends(tmp_path):
    cfg = load_config(SCAN, ["execution.chunk_size=10"])
    out = tmp_path / "r.parquet"
    interrupted_parts(cfg, out, 2, jobs=1)
    recs = [json.loads(line) for line in (parts.parts_dir(out) / parts.CHUNK_LOG).read_text().splitlines()]
    assert [(r["first"], r["stop"]) for r in recs] == [(0, 10), (10, 20)] and all("point_ids" not in r for r in recs)
    assert parts.kept_points(parts.parts_dir(out)) == 20


def test_a_missing_chunk_stops_the_final_write_in_one_line(tmp_path):
    """A part removed between its record and the final write (a bug, or a hand in the folder) is
    named; no results file appears."""
    from suspsweep.errors import SweepError

    pdir = tmp_path / "r.parquet.parts"
    pdir.mkdir()
    with pytest.raises(SweepError, match="point 0 is in no recorded chunk"):
        list(parts.merged_parts(pdir, 10))


@pytest.mark.parametrize("by,objectives,feasible", [
    (["model", "scenario_id"], ["fdyn_rms", "zc_iso_rms"], False),
    (["model"], ["fdyn_rms", "zc_iso_rms", "zcw_rms"], False),
    (["model", "scenario_id"], ["fdyn_rms", "zc_iso_rms"], True),
    ([], ["fdyn_rms", "zc_iso_rms"], False),
])
def test_fronts_merged_batch_by_batch_equal_the_fronts_in_memory(tmp_path, by, objectives, feasible):
    """A front of a union is the front of the union of the fronts: batches of 6 rows (groups split
    across batches), row for row the in-memory fronts (order, front_index, every column)."""
    from suspsweep.analysis.fronts import scan_fronts
    from suspsweep.analysis.pareto import pareto_fronts

    out = tmp_path / "r.parquet"
    run_sweep(load_config(SCAN), out=out, jobs=1)
    whole = pd.read_parquet(out)
    expected = pareto_fronts(whole, objectives, by=by or None, feasible_only=feasible)
    for rows in (6, 1000):
        got, meta, scan = scan_fronts(out, objectives, by, feasible, batch_rows=rows)
        pd.testing.assert_frame_equal(got, expected, check_exact=True)
        assert scan.rows == 100 and scan.statuses == {"ok": 100}
    assert len(expected) > 4


def test_the_fronts_plot_background_of_a_large_file_is_exact_where_it_draws_lines(tmp_path):
    """The constant-frequency lines of `pareto --plot` are fronts per fc: kept exactly from the
    batches (the front of each frequency), whatever the batch size."""
    from suspsweep.analysis.fronts import scan_fronts
    from suspsweep.analysis.pareto import front_mask_2d

    out = tmp_path / "r.parquet"
    run_sweep(load_config(ROOT / "configs" / "paper_fig4.yaml", ["simulation.method=exact"]), out=out, jobs=1)
    whole = pd.read_parquet(out)
    _, _, scan = scan_fronts(out, ["fdyn_rms", "zc_iso_rms"], ["model"], cloud=True, batch_rows=500)
    for (kind,), cloud in scan.cloud.items():
        line = {"standard": "fc", "type1": "fc_low", "type2": "fc_low"}[kind]
        for f, g in whole[whole["model"] == kind].groupby(line):
            front = g[front_mask_2d(g["fdyn_rms"].to_numpy(), g["zc_iso_rms"].to_numpy())]
            kept = cloud[cloud[line] == f]
            assert sorted(kept["fdyn_rms"]) == sorted(front["fdyn_rms"]), (kind, f)
    assert scan.stride == 1


def test_info_of_a_results_file_reads_its_footer_only(tmp_path, monkeypatch):
    """`info` says a results file's rows and points per model and status from its provenance,
    reading no row (a file larger than memory answers at once); a file without the counts (older,
    or written by hand) is counted a batch of two columns at a time, to the same answer."""
    from suspsweep.analysis import describe

    out = tmp_path / "r.parquet"
    run_sweep(load_config(SCAN), out=out, jobs=1)
    expected = {"standard": {"ok": 36}, "type1": {"ok": 16}, "type2": {"ok": 48}}

    def no_rows(*a, **kw):
        raise AssertionError("read rows")

    with monkeypatch.context() as m:
        m.setattr(pq, "read_table", no_rows)
        m.setattr(pd, "read_parquet", no_rows)
        m.setattr(pq.ParquetFile, "iter_batches", no_rows)
        m.setattr(pq.ParquetFile, "read", no_rows)
        got = describe.describe_file(out)
    assert got["rows"] == 100 and got["models"] == expected
    table = pq.read_table(out)
    meta = json.loads(table.schema.metadata[b"suspsweep"])
    del meta["counts"]
    old = tmp_path / "old.parquet"
    pq.write_table(table.replace_schema_metadata({b"suspsweep": json.dumps(meta).encode()}), old)
    assert describe.describe_file(old)["models"] == expected


def test_a_stop_during_the_final_write_acts_at_once_and_keeps_the_parts(tmp_path, monkeypatch):
    """SIGINT while the results file is written from the parts (minutes for a large study) is acted
    on at once, not held until the write ends: the temporary file is removed, the parts stay, and
    --resume writes the file of an uninterrupted run."""
    import signal

    from suspsweep.engine import sweep

    cfg = load_config(SCAN)
    clean = tmp_path / "clean.parquet"
    run_sweep(cfg, out=clean, jobs=1)
    real = sweep.merged_parts

    def stopped_after_one_row_group(pdir, total, *args):
        tables = real(pdir, total, 30)
        yield next(tables)
        signal.raise_signal(signal.SIGINT)  # held, it would only act after the rename
        yield from tables

    monkeypatch.setattr(sweep, "merged_parts", stopped_after_one_row_group)
    out = tmp_path / "r.parquet"
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_sweep_detailed(cfg, out=out, jobs=1)
    finally:
        signal.signal(signal.SIGINT, old)
    assert not out.exists() and parts.kept_points(parts.parts_dir(out)) == 100
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []
    monkeypatch.setattr(sweep, "merged_parts", real)
    res = run_sweep_detailed(cfg, out=out, jobs=1, resume=True)
    assert (res.reused, res.computed) == (100, 0)
    a, b = pq.read_table(out), pq.read_table(clean)
    assert a.equals(b, check_metadata=True)


def test_pareto_of_a_table_saved_without_point_ids_reads_it_whole(tmp_path):
    """A results table a user saved without `point_id` cannot be merged batch by batch (the second
    pass finds rows by id): it gets the whole-file fronts."""
    from suspsweep.analysis.fronts import scan_fronts
    from suspsweep.analysis.pareto import pareto_fronts

    out = tmp_path / "r.parquet"
    run_sweep(load_config(SCAN), out=out, jobs=1)
    table = pq.read_table(out)
    bare = tmp_path / "bare.parquet"
    pq.write_table(table.drop_columns(["point_id"]), bare)
    got, _, scan = scan_fronts(bare, ["fdyn_rms", "zc_iso_rms"], ["model", "scenario_id"])
    expected = pareto_fronts(pd.read_parquet(bare), ["fdyn_rms", "zc_iso_rms"], by=["model", "scenario_id"])
    pd.testing.assert_frame_equal(got, expected, check_exact=True)
    assert scan.rows == 100 and len(scan.ok_groups) == 12


def test_merged_parts_orders_parts_whose_ids_are_not_increasing(tmp_path):
    """Parts out of order, inside and across row groups: the tables come back in id order."""
    from suspsweep.files.storage import arrow_table, write_table_atomic

    pdir = tmp_path / "p.parts"
    pdir.mkdir()
    for name, ids in (("chunk-a.parquet", [2, 1, 0]), ("chunk-b.parquet", [3, 5, 4])):
        part = write_table_atomic(arrow_table({"point_id": np.array(ids, dtype=np.int64),
                                               "x": np.array(ids, dtype=float) / 2}), pdir / name)
        parts.record_part(pdir, part, ids)
    got = list(parts.merged_parts(pdir, 6, 2))
    assert [t.column("point_id").to_pylist() for t in got] == [[0, 1], [2, 3], [4, 5]]
    assert [t.column("x").to_pylist() for t in got][1] == [1.0, 1.5]
    (pdir / "chunk-b.parquet").unlink()
    from suspsweep.errors import SweepError

    with pytest.raises(SweepError, match="recorded but gone"):
        list(parts.merged_parts(pdir, 6, 2))


def test_info_of_a_refined_file_counts_its_own_rows(tmp_path):
    """A refined file's provenance starts from its source's: `info` counts the refined file itself,
    not the source's recorded counts."""
    from suspsweep.analysis import describe
    from suspsweep.analysis.refine import refine

    src = tmp_path / "r.parquet"
    run_sweep(load_config(ROOT / "configs" / "quick.yaml", ["simulation.method=exact"]), out=src, jobs=1)
    out = tmp_path / "refined.parquet"
    refine(src, objectives=["fdyn_rms", "zc_iso_rms"], out=out, levels=1, jobs=1)
    rows = pd.read_parquet(out)
    got = describe.describe_file(out)
    assert got["rows"] == len(rows) > 25
    assert {m: sum(c.values()) for m, c in got["models"].items()} == rows["model"].value_counts().to_dict()


def test_a_damaged_data_page_is_one_line_for_the_streamed_readers(tmp_path):
    """Bytes flipped inside the row data (the footer intact): `pareto`, which reads by batches,
    refuses the file in one line naming it, exit 2, as the whole-file readers do."""
    from typer.testing import CliRunner

    from suspsweep.cli import app

    out = tmp_path / "r.parquet"
    run_sweep(load_config(SCAN), out=out, jobs=1)
    data = bytearray(out.read_bytes())
    for i in range(200, 4200):  # the first column chunks' page headers and data
        data[i] ^= 0x5A
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(bytes(data))
    res = CliRunner().invoke(app, ["pareto", str(bad)])
    assert res.exit_code == 2, res.output
    assert res.output.strip().splitlines() == [f"suspsweep: error: {bad}: not a readable Parquet file "
                                               f"({res.output.split('(')[-1].split(')')[0]})"]


def test_a_row_filtered_read_checks_every_row_and_keeps_only_the_asked_ones(tmp_path):
    """What `robust` and `plot carpet` read: a batch at a time, only the model's rows kept, but a
    damaged row of another model still refused in one line, as by the whole-file readers."""
    from suspsweep.errors import StorageError
    from suspsweep.files import results as rfiles

    out = tmp_path / "r.parquet"
    run_sweep(load_config(SCAN), out=out, jobs=1)
    whole, _ = rfiles.load_results(out)
    kept, meta = rfiles.load_results(out, columns=["point_id", "fdyn_rms"], rows=lambda b: b["model"] == "type1")
    assert list(kept.columns) == ["point_id", "model", "fdyn_rms", "status"]
    pd.testing.assert_frame_equal(kept, whole.loc[whole["model"] == "type1", list(kept.columns)].reset_index(drop=True))
    assert meta["counts"]["type1"] == {"ok": 16}
    table = pq.read_table(out)
    values = table.column("zc_iso_rms").to_numpy().copy()
    values[int(np.flatnonzero(table.column("model").to_numpy(zero_copy_only=False) == "standard")[-1])] = np.inf
    bad = tmp_path / "bad.parquet"
    pq.write_table(table.set_column(table.schema.get_field_index("zc_iso_rms"), "zc_iso_rms", [values]), bad)
    with pytest.raises(StorageError, match="damaged file: zc_iso_rms is inf"):
        rfiles.load_results(bad, rows=lambda b: b["model"] == "type1")
