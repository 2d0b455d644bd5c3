"""``suspsweep explore``: the page's data contract (no browser) and bad input.

The browser tests of the page itself are in tests/test_explore_browser.py.
"""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from suspsweep.cli import app
from suspsweep.explore import DATA_ID, FORMAT, explore_data, explore_frame, read_page_data
from suspsweep.files.results import load_results, vehicle_of
from suspsweep.physics import linear
from suspsweep.physics.models import params_of_row

from conftest import write_config

pytest.importorskip("plotly")
runner = CliRunner()

#: a small first-paper study on the exact path (a second to run): three models, carpet axes, and
#: settings on both sides of the safety limit
STUDY = {
    "name": "explore_test",
    "vehicle": {"mc": 500, "mw": 70, "cw": 250000, "dw": 0, "fc_phys": 1.1, "Dc_phys": 0.21, "f_cut": 5.0},
    "road": {"kind": "white_velocity", "iso_class": "B", "speed_kmh": 180, "seed": 1},
    "simulation": {"method": "exact", "dt": 0.001, "duration": 105, "t_settle": 5},
    "models": [{"kind": "standard", "grid": {"fc": [0.8, 1.0, 1.2, 1.4, 1.6], "Dc": [0.18, 0.3, 0.45, 0.6, 0.7]}},
               {"kind": "type1", "grid": {"fc_low": [0.8, 1.1, 1.4], "Dc_low": [0.18, 0.35, 0.5, 0.7],
                                          "Dc_high": [0.0, 0.2, 0.4]}},
               {"kind": "type2", "grid": {"fc_low": [0.8, 1.0, 1.2, 1.4], "Dc_low": [0.18, 0.3, 0.45, 0.6, 0.7],
                                          "Dc_high": [0.0, 0.1, 0.3, 0.5]}},
               # a semi-active law: F_max = inf (no force limit), Ba computed from Ba_ratio
               {"kind": "skyhook_active", "grid": {"Ba_ratio": [0.0, 1.0, 2.0, 3.0]}}],
}


def invoke(*args):
    res = runner.invoke(app, [str(a) for a in args])
    return res.exit_code, res.output


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """Results and fronts of :data:`STUDY`, and of its scenario twin (two car masses)."""
    d = tmp_path_factory.mktemp("explore")
    cfg = write_config(d, STUDY, "study.yaml")
    assert invoke("run", cfg, "--out", d / "r.parquet")[0] == 0
    assert invoke("pareto", d / "r.parquet", "--out", d / "f.parquet")[0] == 0
    scen = write_config(d, {**STUDY, "models": [STUDY["models"][0], STUDY["models"][2]], "scenarios": {"vehicle.mc": [400, 600]}},
                        "scen.yaml")
    assert invoke("run", scen, "--out", d / "s.parquet")[0] == 0
    assert invoke("pareto", d / "s.parquet", "--out", d / "sf.parquet")[0] == 0
    return {"dir": d, "cfg": cfg, "results": d / "r.parquet", "fronts": d / "f.parquet",
            "scen": d / "s.parquet", "scen_fronts": d / "sf.parquet"}


def test_the_page_embeds_every_point_and_the_fronts_file_exactly(study, tmp_path):
    code, out = invoke("explore", study["results"], study["fronts"], "--out", tmp_path / "p.html")
    assert code == 0, out
    data = read_page_data(tmp_path / "p.html")
    assert data["format"] == FORMAT
    results, _ = load_results(study["results"])
    fronts, _ = load_results(study["fronts"], kinds=("fronts",), what="fronts")
    # every ok point, each with its model's parameters and every metric, values as in the file
    assert sorted(p["point_id"] for p in data["points"]) == sorted(results["point_id"])
    row = results.set_index("point_id")
    for p in data["points"][::17]:
        assert set(params_of_row(row.loc[p["point_id"]].to_dict() | {"model": p["model"]})) <= set(p)
        for m in data["metrics"]:
            v = row.loc[p["point_id"], m]
            assert (p[m] is None and not math.isfinite(v)) or p[m] == v
        assert p["safety_ok"] == bool(row.loc[p["point_id"], "safety_ok"])
    # the fronts: the fronts file's ids per model, in its front order, and flagged in the points
    for f in data["fronts"]:
        g = fronts[fronts["model"] == f["model"]].sort_values("front_index")
        assert f["point_ids"] == g["point_id"].tolist()
    assert {p["point_id"] for p in data["points"] if p["front"]} == set(fronts["point_id"])
    assert data["provenance"]["results"]["fingerprint"] == load_results(study["results"])[1]["fingerprint"]
    assert data["provenance"]["page"]["fronts"].endswith("f.parquet")
    assert not data["decimation"]["decimated"]
    # the exact path computes no extremes: not offered as axes, not in the rows
    assert "zcw_max" not in data["metrics"] and not any("zcw_max" in p for p in data["points"])
    # an infinite parameter is the string "inf" (JSON has no infinity); Ba or Ba_ratio to set, not both
    sky = next(p for p in data["points"] if p["model"] == "skyhook_active")
    assert sky["F_max"] == "inf" and data["models"]["skyhook_active"]["set_params"] == ["Ba", "Bp", "F_max"]
    # the safety limit of the study's car: Fstat/3
    assert data["limits"]["all"]["fdyn_limit"] == pytest.approx((500 + 70) * 9.81 / 3, rel=1e-3)


def test_stored_frequency_responses_are_the_linear_models_for_every_front_point(study):
    """Stored to 5 significant digits (what a plot shows): the analytic responses within half a unit
    of the 5th digit, 5e-5 relative at most (a mantissa of 1.0000)."""
    data = explore_data(study["results"], study["fronts"])
    results, meta = load_results(study["results"])
    freq = np.array(data["freqresp"]["freq_hz"])
    assert freq[0] == pytest.approx(0.1) and freq[-1] == pytest.approx(30.0)
    front_ids = {i for f in data["fronts"] for i in f["point_ids"]}
    assert set(map(int, data["freqresp"]["points"])) == front_ids
    row = results.set_index("point_id")
    for pid in sorted(front_ids)[::5]:
        r = row.loc[pid].to_dict() | {"model": row.loc[pid, "model"]}
        for out, key in (("zc_acc", "acc"), ("fdyn", "fdyn")):
            want = np.abs(linear.frequency_response(vehicle_of(meta), r["model"], params_of_row(r), freq, out))
            np.testing.assert_allclose(data["freqresp"]["points"][str(pid)][key], want, rtol=5e-5)


def test_pins_add_their_responses_and_an_unknown_pin_is_one_line(study, tmp_path):
    fronts, _ = load_results(study["fronts"], kinds=("fronts",), what="fronts")
    other = int(next(i for i in range(200) if i not in set(fronts["point_id"])))
    data = explore_data(study["results"], study["fronts"], pins=[other])
    assert str(other) in data["freqresp"]["points"]
    code, out = invoke("explore", study["results"], "--pin", 99999, "--out", tmp_path / "p.html")
    assert (code, out.strip().splitlines()[-1]) == (2, f"suspsweep: error: --pin 99999: no point 99999 in {study['results']}")
    assert not (tmp_path / "p.html").exists()
    # a point that is not ok has no metrics: refused, not drawn as an empty row
    df, meta = load_results(study["results"])
    from suspsweep.files.storage import write_parquet_atomic

    write_parquet_atomic(df.assign(status=np.where(df["point_id"] == other, "unstable", df["status"])),
                         tmp_path / "r.parquet", meta)
    code, out = invoke("explore", tmp_path / "r.parquet", "--pin", other, "--out", tmp_path / "p.html")
    assert code == 2 and f"--pin {other}: point {other} of" in out and "is unstable, not ok" in out, out
    assert not (tmp_path / "p.html").exists()


def test_a_decimated_page_keeps_every_front_point_and_whole_carpet_lines(study):
    """The faint cloud thinned to about 60 points: every front point stays, the kept cloud is whole
    carpet lines (every value of the line's varying parameter), and the page says what it kept."""
    data = explore_data(study["results"], study["fronts"], cloud_points=60)
    results, _ = load_results(study["results"])
    fronts, _ = load_results(study["fronts"], kinds=("fronts",), what="fronts")
    dec = data["decimation"]
    assert dec["decimated"] and dec["rows"] == len(results)
    assert {p["point_id"] for p in data["points"] if p["front"]} == set(fronts["point_id"])
    cloud = pd.DataFrame([p for p in data["points"] if not p["front"]])
    assert len(cloud) <= 60 + 25  # whole lines: a line's worth over the budget at most
    thinned = 0
    for model, spec in data["models"].items():
        c = spec["carpet"]
        if c is None:  # a law without carpet axes: thinned by points, checked by the budget above
            continue
        line = [c["freq"]] + ([c["colour"]] if c["colour"] else [])
        full = results[results["model"] == model].groupby(line)[c["along"]].nunique()
        page = pd.DataFrame([p for p in data["points"] if p["model"] == model])
        have = page.groupby(line)[c["along"]].nunique()
        # a line with a cloud point is there whole (its front points count in); the others only
        # by their front points
        with_cloud = set(page.loc[~page["front"], line].itertuples(index=False, name=None))
        # the lines the page draws (carpet_line) are exactly the whole ones: a dropped line's front
        # points are not drawn as a line of two or three points
        drawn = set(page.loc[page["carpet_line"], line].itertuples(index=False, name=None))
        assert with_cloud <= drawn, (model, with_cloud - drawn)
        for key in drawn:
            assert have.loc[key if len(key) > 1 else key[0]] == full.loc[key if len(key) > 1 else key[0]], (model, key)
        # spread over both line values, not one colour (a stride dividing their number)
        if c["colour"] and len(drawn) > 1:
            assert len({k[1] for k in drawn}) > 1, (model, drawn)
        for key, n in have.items():
            key = key if isinstance(key, tuple) else (key,)
            if key in with_cloud:
                assert n == full.loc[key if len(key) > 1 else key[0]], (model, key)
        thinned += len(with_cloud) < len(full)
    assert thinned  # some model lost lines


def test_fronts_grouped_otherwise_than_the_page_are_refused(study, tmp_path):
    """The page draws one front per model: fronts per model and Dc_high would be drawn as one."""
    assert invoke("pareto", study["results"], "--by", "model,Dc_high", "--out", tmp_path / "f.parquet")[0] == 0
    code, lines, written = _bad(tmp_path, study["results"], tmp_path / "f.parquet")
    assert code == 2 and len(lines) == 1 and "fronts by model,Dc_high; the page draws one front per model" in lines[0], lines
    assert not written


def test_fronts_of_other_results_of_the_same_study_are_refused(study, tmp_path):
    """A refined file keeps its source's fingerprint: its source's fronts are not its fronts."""
    refined = tmp_path / "refined.parquet"
    assert invoke("refine", study["results"], "--out", refined, "--levels", 1)[0] == 0
    code, lines, written = _bad(tmp_path, refined, study["fronts"])
    assert code == 2 and len(lines) == 1 and "not the fronts of" in lines[0] and not written, lines
    assert invoke("pareto", refined, "--out", tmp_path / "rf.parquet")[0] == 0
    assert invoke("explore", refined, tmp_path / "rf.parquet", "--out", tmp_path / "p.html")[0] == 0
    assert {p.get("level") for p in read_page_data(tmp_path / "p.html")["points"]} == {0, 1}


def test_the_report_path_builds_the_same_contract_as_the_file_path(study):
    """explore_frame (the report's sweep in memory) and explore_data (a file) agree but for the
    file names they state."""
    results, meta = load_results(study["results"])
    fronts, _ = load_results(study["fronts"], kinds=("fronts",), what="fronts")
    a = explore_data(study["results"], study["fronts"])
    b = explore_frame(results, meta, fronts, ["fdyn_rms", "zc_iso_rms"], source="in memory")
    for key in ("points", "fronts", "limits", "freqresp", "decimation", "models", "columns", "metrics"):
        assert a[key] == b[key], key


def test_a_scenario_study_has_fronts_and_limits_per_scenario(study, tmp_path):
    data = explore_data(study["scen"], study["scen_fronts"])
    assert {(f["model"], f["scenario_id"]) for f in data["fronts"]} == {(m, s) for m in ("standard", "type2") for s in (0, 1)}
    assert [s["assignments"] for s in data["scenarios"]] == [{"vehicle.mc": 400}, {"vehicle.mc": 600}]
    # each scenario's own car: Fstat/3 of its mass
    assert data["limits"]["0"]["fdyn_limit"] == pytest.approx((400 + 70) * 9.81 / 3, rel=1e-3)
    assert data["limits"]["1"]["fdyn_limit"] == pytest.approx((600 + 70) * 9.81 / 3, rel=1e-3)


def test_the_page_is_self_contained(study, tmp_path):
    """No script, style or image from elsewhere: it must open from a USB stick with no network."""
    import re

    assert invoke("explore", study["results"], "--out", tmp_path / "p.html")[0] == 0
    html = (tmp_path / "p.html").read_text(encoding="utf-8")
    assert not re.search(r"<(script|img|iframe)[^>]*\ssrc=", html, re.I)
    assert not re.search(r"<link[^>]*href=", html, re.I)
    assert html.count(f'<script type="application/json" id="{DATA_ID}">') == 1


def _bad(tmp_path, *args):
    out = tmp_path / "page.html"
    code, text = invoke("explore", *args, "--out", out)
    lines = text.strip().splitlines()
    return code, lines, out.exists()


def test_bad_input_is_one_line_exit_2_and_no_page(study, tmp_path):
    other = tmp_path / "other.parquet"
    pq.write_table(pa.table({"a": [1, 2]}), other)
    text = tmp_path / "notes.parquet"
    text.write_text("not parquet")
    empty = tmp_path / "empty.parquet"
    df, meta = load_results(study["results"])
    from suspsweep.files.storage import write_parquet_atomic

    write_parquet_atomic(df.iloc[:0], empty, meta)
    unstable = tmp_path / "unstable.parquet"
    write_parquet_atomic(df.assign(status="unstable"), unstable, meta)
    scen_fronts = study["scen_fronts"]
    cases = {
        "not a suspsweep file": ((other,), "not a suspsweep results file"),
        "not Parquet": ((text,), "not a readable Parquet file"),
        "no such file": ((tmp_path / "missing.parquet",), "no such results file"),
        "fronts given as results": ((study["fronts"],), "is a fronts file, not sweep results"),
        "fronts of another study": ((study["results"], scen_fronts), "fronts of another study"),
        "results given as fronts": ((study["results"], study["results"]), "not a fronts file"),
        "empty study": ((empty,), "no ok points"),
        "no ok point": ((unstable,), "no ok points"),
    }
    for name, (args, words) in cases.items():
        code, lines, written = _bad(tmp_path, *args)
        assert code == 2 and len(lines) == 1 and words in lines[0] and not written, (name, lines)


def test_an_existing_page_is_kept_without_force(study, tmp_path):
    page = tmp_path / "p.html"
    page.write_text("mine")
    code, out = invoke("explore", study["results"], "--out", page)
    assert code == 2 and page.read_text() == "mine"
    assert invoke("explore", study["results"], "--out", page, "--force")[0] == 0
    assert read_page_data(page)["format"] == FORMAT


def test_explore_runs_as_a_command_and_says_what_it_wrote(study, tmp_path):
    res = subprocess.run([sys.executable, "-m", "suspsweep", "explore", str(study["results"]), str(study["fronts"]),
                          "--out", str(tmp_path / "p.html")], capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr
    first, page = res.stdout.strip().splitlines()
    n = len(load_results(study["results"])[0])
    assert first.startswith(f"all {n} ok points;") and "front points in 4 fronts" in first
    assert page.startswith(f"page: {tmp_path / 'p.html'} (") and page.endswith(" MB)")
