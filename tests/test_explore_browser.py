"""The explore page in a real browser: headless Chromium (Debian's ``chromium`` package) driven by
playwright, the page opened from ``file://`` as a user would open it from a USB stick.

Every view's screenshot is kept under ``results/test-artefacts/explore`` (or
``$SUSPSWEEP_ARTEFACTS``) to be looked at. Without Chromium the tests are skipped, unless
``SUSPSWEEP_REQUIRE_BROWSER=1`` (set by ``.ci/run``, which installs it), where they fail.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from suspsweep.cli import app
from suspsweep.explore import FREQUENCIES, read_page_data
from suspsweep.files.results import load_results

from conftest import write_config
from test_explore import STUDY

pytest.importorskip("plotly")
# one worker runs them all (make test: --dist loadgroup): one Chromium, the pages built once
pytestmark = pytest.mark.xdist_group("browser")
REQUIRED = os.environ.get("SUSPSWEEP_REQUIRE_BROWSER") == "1"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARTEFACTS = Path(os.environ.get("SUSPSWEEP_ARTEFACTS", Path(__file__).resolve().parents[1] / "results" / "test-artefacts"))
#: Chromium's flags where the network is closed and there is no GPU (WebGL in software)
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--no-first-run", "--disable-default-apps"]
#: how long the page may take to draw (plotly.js in software WebGL on a busy 2-core machine) [ms]
DRAW_MS = 90_000


def _missing(what: str):
    if REQUIRED:
        pytest.fail(f"{what} (SUSPSWEEP_REQUIRE_BROWSER=1)")
    pytest.skip(what)


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing("playwright is not installed (pip install 'suspsweep[test]')")
    if CHROMIUM is None:
        _missing("no chromium on PATH (apt-get install chromium)")
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """Pages of :data:`STUDY` (with its fronts file) and of a two-scenario twin."""
    runner = CliRunner()
    d = tmp_path_factory.mktemp("explore_browser")

    def ok(*args):
        res = runner.invoke(app, [str(a) for a in args])
        assert res.exit_code == 0, res.output

    ok("run", write_config(d, STUDY, "study.yaml"), "--out", d / "r.parquet")
    ok("pareto", d / "r.parquet", "--out", d / "f.parquet")
    ok("explore", d / "r.parquet", d / "f.parquet", "--out", d / "study.html")
    scen = {**STUDY, "models": [STUDY["models"][0], STUDY["models"][2]], "scenarios": {"vehicle.mc": [400, 600]}}
    ok("run", write_config(d, scen, "scen.yaml"), "--out", d / "s.parquet")
    ok("explore", d / "s.parquet", "--out", d / "scen.html")
    return {"study": d / "study.html", "fronts": d / "f.parquet", "scen": d / "scen.html"}


class Opened:
    """A page opened from file://, with what it logged and asked of the network."""

    def __init__(self, browser, path: Path):
        self.page = browser.new_page(viewport={"width": 1400, "height": 1500})
        self.errors, self.requests = [], []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(path.resolve().as_uri(), timeout=DRAW_MS)
        self.page.wait_for_function("window.suspsweepExplore && window.suspsweepExplore.ready", timeout=DRAW_MS)

    def js(self, expr: str, arg=None):
        return self.page.evaluate(expr, arg)

    def draws(self) -> int:
        return self.js("window.suspsweepExplore.draws.diagram")

    def redrawn(self, before: int) -> None:
        """Wait until the diagram has been redrawn since ``before`` (its draw count then)."""
        self.page.wait_for_function(f"window.suspsweepExplore.draws.diagram > {before}", timeout=DRAW_MS)

    def select(self, selector: str, value: str) -> None:
        """Pick ``value`` in a select and wait for the redraw (none when it is already picked)."""
        if self.page.locator(selector).input_value() == value:
            return
        before = self.draws()
        self.page.select_option(selector, value)
        self.redrawn(before)

    def reset(self) -> None:
        """The page as it opened (a test that failed half-way leaves nothing to the next)."""
        before = self.draws()
        self.js("window.suspsweepExplore.reset()")
        self.redrawn(before)

    def point(self, pid: int) -> dict:
        return self.js("(id) => window.suspsweepExplore.pixelOf(id)", pid)

    def shot(self, selector: str, name: str, coloured: bool = False) -> Path:
        """A screenshot of one view, kept as an artefact; fails if it is one flat colour, or, when
        ``coloured`` (a diagram: its points and lines have colour, its axes and text are grey),
        if it has no colour."""
        import numpy as np
        from PIL import Image

        ARTEFACTS.mkdir(parents=True, exist_ok=True)
        path = ARTEFACTS / f"explore_{name}.png"
        self.page.locator(selector).screenshot(path=str(path))
        rgb = np.asarray(Image.open(path).convert("RGB"), dtype=float)
        pixels = rgb.mean(axis=2)
        dark = (pixels < 128).mean()  # ink: axes, text, lines, markers
        colour = (rgb.max(axis=2) - rgb.min(axis=2) > 60).mean()
        assert pixels.std() > 10 and 0.002 < dark < 0.6 and (colour > 0.001 or not coloured), (name, pixels.std(), dark, colour)
        return path


@pytest.fixture(scope="module")
def opened_study(browser, pages):
    opened = Opened(browser, pages["study"])
    yield opened
    opened.page.close()


@pytest.fixture
def study_page(opened_study):
    opened_study.reset()
    return opened_study


def test_the_page_loads_from_a_file_with_no_console_error_and_no_network(study_page):
    assert study_page.errors == []
    assert study_page.requests and all(u.startswith("file://") for u in study_page.requests), study_page.requests


def test_the_drawn_front_points_are_the_fronts_file(study_page, pages):
    fronts, _ = load_results(pages["fronts"], kinds=("fronts",), what="fronts")
    drawn = study_page.js("window.suspsweepExplore.drawnFrontIds()")
    assert sorted(drawn) == sorted(fronts["point_id"])
    for model, g in fronts.groupby("model"):
        study_page.select("#model", model)
        assert sorted(study_page.js("window.suspsweepExplore.drawnFrontIds()")) == sorted(g["point_id"])
    study_page.select("#model", "all")


def test_hovering_a_front_point_shows_its_parameters_with_units(study_page, pages):
    fronts, _ = load_results(pages["fronts"], kinds=("fronts",), what="fronts")
    study_page.select("#model", "type2")
    row = fronts[fronts["model"] == "type2"].sort_values("front_index").iloc[3]
    xy = study_page.point(int(row["point_id"]))
    study_page.page.mouse.move(xy["x"], xy["y"])
    study_page.page.wait_for_selector("#diagram .hoverlayer .hovertext", timeout=10_000)
    text = study_page.js("document.querySelector('#diagram .hoverlayer').textContent")
    assert f"point {int(row['point_id'])}" in text
    for name, unit in (("fc_low", " Hz"), ("Dc_low", ""), ("Dc_high", "")):
        assert f"{name} = {float(f'{row[name]:.4g}'):g}{unit}" in text, (name, text)
    assert f"fdyn_rms = {float(f'{row.fdyn_rms:.4g}'):g} N" in text
    study_page.page.mouse.move(5, 5)
    study_page.select("#model", "all")


def test_clicking_a_point_pins_it_and_adds_its_frequency_response(study_page, pages):
    fronts, _ = load_results(pages["fronts"], kinds=("fronts",), what="fronts")
    study_page.select("#model", "type1")
    pid = int(fronts[fronts["model"] == "type1"].sort_values("front_index")["point_id"].iloc[2])
    before = study_page.js("document.getElementById('freqresp').data.length")
    xy = study_page.point(pid)
    study_page.page.mouse.click(xy["x"], xy["y"])
    study_page.page.wait_for_function(f"window.suspsweepExplore.state.pins.includes({pid})", timeout=10_000)
    traces = study_page.js("document.getElementById('freqresp').data.map(t => [t.meta.role, t.meta.id, t.y.length])")
    assert len(traces) == before + 2
    assert sorted(t[0] for t in traces if t[1] == pid) == ["acc", "fdyn"]
    assert all(n == FREQUENCIES for _, _, n in traces)
    row = study_page.page.locator(f"#pin-table tr[data-point-id='{pid}']")
    assert row.count() == 1
    # the pinned setting copied as a --set line: the exact grid values
    row.locator("button[data-copy=set]").click()
    copied = study_page.page.locator("#copy-area").input_value()
    p = next(q for q in read_page_data(pages["study"])["points"] if q["point_id"] == pid)
    assert copied.startswith("suspsweep simulate ") and f"--model type1 --set fc_low={p['fc_low']!r}" in copied
    study_page.shot("#freqresp", "freqresp")
    study_page.shot("#pins", "pins")
    study_page.shot("#diagram", "diagram_type1_pinned", coloured=True)
    study_page.select("#model", "all")


def test_a_semi_active_setting_copies_as_a_command_simulate_takes(study_page, pages):
    """F_max = inf copies as `inf` (YAML `.inf`), and Ba alone (simulate refuses Ba with Ba_ratio)."""
    fronts, _ = load_results(pages["fronts"], kinds=("fronts",), what="fronts")
    study_page.select("#model", "skyhook_active")
    pid = int(fronts[fronts["model"] == "skyhook_active"]["point_id"].iloc[0])
    xy = study_page.point(pid)
    study_page.page.mouse.click(xy["x"], xy["y"])
    study_page.page.wait_for_function(f"window.suspsweepExplore.state.pins.includes({pid})", timeout=10_000)
    row = study_page.page.locator(f"#pin-table tr[data-point-id='{pid}']")
    row.locator("button[data-copy=set]").click()
    line = study_page.page.locator("#copy-area").input_value()
    assert "--model skyhook_active --set Ba=" in line and "--set F_max=inf" in line and "Ba_ratio" not in line, line
    row.locator("button[data-copy=yaml]").click()
    import yaml

    entry = yaml.safe_load(study_page.page.locator("#copy-area").input_value())["models"][0]
    assert entry["kind"] == "skyhook_active" and entry["grid"]["F_max"] == [float("inf")]
    # the parallel coordinates leave out the axis with no finite value
    labels = study_page.js("document.getElementById('parcoords').data[0].dimensions.map(d => d.label)")
    assert "F_max [N]" not in labels and "Ba [N s/m]" in labels
    row.locator("button[data-unpin]").click()
    study_page.select("#model", "all")


def _dimension_box(page, label: str) -> dict:
    """The screen box of a parallel-coordinates axis' brush area, found by its title."""
    return page.js("""(label) => {
        const groups = [...document.querySelectorAll('#parcoords g.y-axis')];
        const boxes = [...document.querySelectorAll('#parcoords rect.background')];
        const i = groups.findIndex((g) => g.querySelector('.axis-title').textContent === label);
        const r = boxes[i].getBoundingClientRect();
        return {x: r.left + r.width / 2, top: r.top, height: r.height};
    }""", label)


def _title_centre(page, label: str) -> dict:
    """The screen centre of a parallel-coordinates axis' title (where a drag moves the axis)."""
    return page.js("""(label) => {
        const title = [...document.querySelectorAll('#parcoords g.y-axis .axis-title')].find((t) => t.textContent === label);
        const r = title.getBoundingClientRect();
        return {x: r.left + r.width / 2, y: r.top + r.height / 2};
    }""", label)


def test_brushing_a_parameter_range_filters_the_diagram(study_page):
    study_page.select("#model", "type2")
    before = study_page.js("window.suspsweepExplore.drawnIds()")
    box = _dimension_box(study_page, "fc_low [Hz]")
    mouse = study_page.page.mouse
    # the axis runs upward: drag over its lower 40% (fc_low about 0.8 to 1.04 Hz)
    mouse.move(box["x"], box["top"] + 0.98 * box["height"])
    mouse.down()
    mouse.move(box["x"], box["top"] + 0.6 * box["height"], steps=10)
    mouse.up()
    study_page.page.wait_for_function("Object.keys(window.suspsweepExplore.state.brush).length > 0", timeout=10_000)
    brush = study_page.js("window.suspsweepExplore.state.brush.fc_low")
    lo, hi = brush[0] if isinstance(brush[0], list) else brush
    after = study_page.js("window.suspsweepExplore.drawnIds()")
    points = {p["point_id"]: p for p in study_page.js("window.suspsweepExplore.data.points")}
    assert 0 < len(after) < len(before)
    assert all(lo <= points[i]["fc_low"] <= hi for i in after)
    assert {i for i in before if lo <= points[i]["fc_low"] <= hi} == set(after)
    study_page.shot("#parcoords", "parcoords_brushed")
    study_page.shot("#diagram", "diagram_brushed", coloured=True)
    # drag the brushed axis by its title to the right of Dc_high: the dimensions are reordered in
    # place, and the brush must stay on fc_low (it moved to another column when read by position)
    title = _title_centre(study_page, "fc_low [Hz]")
    target = _title_centre(study_page, "Dc_high [-]")
    mouse.move(title["x"], title["y"])
    mouse.down()
    mouse.move(target["x"] + 40, title["y"], steps=15)
    mouse.up()
    study_page.page.wait_for_function(
        "document.getElementById('parcoords').data[0].dimensions.map(d => d.label).indexOf('fc_low [Hz]') > 0", timeout=10_000)
    assert list(study_page.js("window.suspsweepExplore.state.brush")) == ["fc_low"]
    assert sorted(study_page.js("window.suspsweepExplore.drawnIds()")) == sorted(after)
    study_page.page.click("#clear-brush")
    assert sorted(study_page.js("window.suspsweepExplore.drawnIds()")) == sorted(before)
    study_page.select("#model", "all")


def test_the_safety_filter_keeps_only_safe_points_and_the_limit_is_drawn(study_page):
    study_page.select("#model", "type2")
    points = {p["point_id"]: p for p in study_page.js("window.suspsweepExplore.data.points")}
    before = study_page.js("window.suspsweepExplore.drawnIds()")
    assert not all(points[i]["safety_ok"] for i in before)  # the study crosses the limit
    study_page.page.check("#only-safety")
    after = study_page.js("window.suspsweepExplore.drawnIds()")
    assert after and all(points[i]["safety_ok"] for i in after) and len(after) < len(before)
    shapes = study_page.js("document.getElementById('diagram').layout.shapes.map(s => [s.x0, s.x1])")
    limit = study_page.js("window.suspsweepExplore.data.limits.all.fdyn_limit")
    assert [limit, limit] in shapes
    study_page.shot("#diagram", "diagram_safety_ok", coloured=True)
    study_page.page.uncheck("#only-safety")
    study_page.select("#model", "all")
    study_page.shot("#diagram", "diagram_all", coloured=True)
    assert study_page.errors == []


def test_the_scenario_selector_shows_each_scenarios_own_front(browser, pages):
    opened = Opened(browser, pages["scen"])
    try:
        data = read_page_data(pages["scen"])
        for sid in (0, 1):
            opened.select("#scenario", str(sid))
            want = sorted(i for f in data["fronts"] if f["scenario_id"] == sid for i in f["point_ids"])
            assert sorted(opened.js("window.suspsweepExplore.drawnFrontIds()")) == want
            title = opened.js("document.getElementById('diagram').layout.title.text")
            assert f"scenario {sid} (vehicle.mc={[400, 600][sid]} kg)" in title
        opened.shot("#diagram", "diagram_scenario_1", coloured=True)
        assert opened.errors == []
    finally:
        opened.page.close()
