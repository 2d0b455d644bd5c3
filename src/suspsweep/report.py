"""Reproduction report of the first paper's Fig. 4 / Fig. 5 claims (``make report``).

Runs the config's sweep (RK4), extracts the fronts, draws the figures, and runs a sensitivity study
over the values the paper does not state with the exact (Lyapunov) path, which agrees with RK4 within
the statistical error of the run length (``test_exact_agrees_with_rk4_on_a_linear_sweep``).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from suspsweep import __version__
from suspsweep.config import StudyConfig
from suspsweep.files.markdown import number
from suspsweep.physics.models import REGISTRY
from suspsweep.analysis.pareto import pareto_fronts
from suspsweep.analysis.fronts import freqresp_curves, optimal_settings, summary_table
from suspsweep.engine.sweep import run_sweep

# (claim, paper value, how to read it off the tool)
PAPER = {
    "type1_comfort": -0.15,   # comfort-optimal zc_iso of Type 1 about 15 % below standard
    "type2_comfort": -0.25,   # Type 2 about 25 % below standard
    "safety": -0.01,          # safety benefit "marginal (about 1 %)"
}


def _variant(cfg: StudyConfig, label: str, vehicle: dict | None = None, lower: float | None = None,
             method: str = "exact", road: dict | None = None) -> tuple[str, StudyConfig]:
    def edit(raw):
        raw["simulation"]["method"] = method
        if method == "exact":
            raw["simulation"]["replicates"] = 1  # no road realisation to replicate
        raw["vehicle"].update(vehicle or {})
        if road is not None:
            raw["road"] = {k: v for k, v in raw["road"].items() if k in ("iso_class", "gd_n0", "speed_kmh", "seed")}
            raw["road"].update(road)
        if lower is not None:
            for m in raw["models"]:
                for key in ("Dc", "Dc_low"):
                    axis = m["grid"].get(key)
                    if isinstance(axis, dict) and "start" in axis:
                        axis["start"] = lower
                    elif isinstance(axis, list):
                        m["grid"][key] = sorted({lower, *[v for v in axis if v >= lower]})

    return label, cfg.edited(edit)


def _gains(results: pd.DataFrame) -> dict[str, float]:
    t = summary_table(pareto_fronts(results)).set_index("model")
    out = {}
    for m in ("type1", "type2"):
        if m in t.index and "standard" in t.index:
            out[f"{m}_comfort"] = -t.loc[m, "comfort_gain"]
            out[f"{m}_safety"] = -t.loc[m, "safety_gain"]
    return out


def _extended(cfg: StudyConfig, jobs: int | None = None) -> list[str]:
    """The comfort-optimal gains on the paper's grid and after `suspsweep refine --extend` (one
    level), both on the exact path, and the bounds the front ends still lie on."""
    import tempfile

    from suspsweep.analysis.refine import refine

    _, exact = _variant(cfg, "exact")
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "grid.parquet"
        base = run_sweep(exact, out=src, jobs=jobs)
        res = refine(src, objectives=["fdyn_rms", "zc_iso_rms"], levels=1, extend=True, jobs=jobs)
    g0, g1 = _gains(base), _gains(res.frame)
    s1 = optimal_settings(pareto_fronts(res.frame))
    fmt = lambda p: ", ".join(f"{k} = {v:g}" for k, v in p.items())
    L = ["## Where the grid stops: `suspsweep refine --extend`", "",
         "The comfort-optimal end of every front lies on a lower bound of the paper's grid. "
         "`suspsweep refine --extend` moves such bounds outward one grid step at a time until the end leaves "
         "them or a limit stops it (parameter ranges, a model that is no longer stable), then refines one "
         f"level around the fronts; exact path, {len(res.frame)} points in all ({res.simulated} new).", "",
         "| model | comfort-optimal `zc_iso_rms` vs standard, paper's grid | after `--extend` | comfort setting after `--extend` |",
         "|---|---:|---:|---|"]
    for m in ("type1", "type2"):
        if f"{m}_comfort" in g0 and m in s1:
            L.append(f"| {m} | {_pct(g0[f'{m}_comfort'])} | {_pct(g1.get(f'{m}_comfort'))} | {fmt(s1[m]['comfort'])} |")
    if "standard" in s1:
        L.append(f"| standard (the reference) | | | {fmt(s1['standard']['comfort'])} |")
    L += ["", "What stopped the extension:", ""] + [f"- {r}" for r in res.reports] + [
        "", "Without a bound, the comfort-optimal end runs to ever softer settings at an ever larger `fdyn_rms`: "
        "the comfort gains at that end measure how far each model can be softened before it turns unstable, "
        "not a setting anyone would drive; the paper's gains are those of its grid.", ""]
    return L


@dataclass(frozen=True)
class Calibrated:
    """What the section "Calibrated to the published settings" is made of: the scan over the
    unknown tire (a scenario sweep), the published settings it is ranked against, and the config
    with the calibrated tire (its numbers are the section's predictions)."""

    scan: StudyConfig
    targets: Path
    calibrated: StudyConfig


#: where the section's plausibility statement comes from (docs/references.md)
TIRE_REFERENCE = ("ika (RWTH Aachen) chassis lecture, slides 15 and 17 (euromotor): wheel natural frequency "
                  "usually about 8-14 Hz; the tire's own damping ratio about 0.05, too small to damp the wheel")


def _wheel_hop(vehicle) -> tuple[float, float]:
    """Wheel-hop frequency [Hz] and modal damping ratio [-] of the passive car (its higher mode)."""
    from suspsweep.physics import linear

    modes = [linear.modal_frequency_damping(e) for e in linear.eigenvalues(vehicle, "passive") if e.imag > 0]
    return max(modes)


def _calibration(cal: Calibrated, g: dict[str, float], settings: dict[str, dict], figures: Path, rel, jobs,
                 say) -> tuple[list[str], dict, dict]:
    """The section "Calibrated to the published settings", the calibrated tire (``{"cw", "dw"}``) and
    the calibrated car's gains (:func:`_gains`, RK4)."""
    import math as _math

    from suspsweep.analysis.calibrate import calibrate, read_targets
    from suspsweep.files.nomenclature import assignments_text
    from suspsweep.plots import plot_calibration, plot_carpet, plot_fronts, road_caption

    targets = read_targets(cal.targets)
    say(f"tire scan ({cal.scan.simulation.method})")
    scan = run_sweep(cal.scan, jobs=jobs)
    axes = [k for k in (cal.scan.to_dict().get("scenarios") or {}) if k != "zip" and k in scan.columns]
    firsts = scan.drop_duplicates("scenario_id")
    scan_meta = {"config": cal.scan.to_dict(), "scenarios": [
        {"scenario_id": int(r["scenario_id"]), "assignments": {a: r[a] for a in axes}} for _, r in firsts.iterrows()]}
    ranked = calibrate(scan, scan_meta, targets, where=Path(cal.scan.source).name)
    claim = ("type2", PAPER["type2_comfort"])
    heat = plot_calibration(ranked, figures / "calibration.png", model="type2", claim=claim,
                            caption=road_caption(scan_meta))
    best, sc = ranked.best, ranked.scenarios
    ties = sc[sc["rank"] == 1]
    veh = cal.calibrated.vehicle
    tire = {"cw": float(veh.cw), "dw": float(veh.dw)}
    say(f"calibrated sweep of {Path(cal.calibrated.source).name} ({cal.calibrated.simulation.method})")
    results = run_sweep(cal.calibrated, jobs=jobs)
    fronts = pareto_fronts(results)
    cal_settings = optimal_settings(fronts)
    gc = _gains(results)
    _, exact_cfg = _variant(cal.calibrated, "exact")
    ge = _gains(run_sweep(exact_cfg, jobs=jobs))
    caption = road_caption({"config": cal.calibrated.to_dict()})
    figs = {m: plot_carpet(results, m, figures / f"calibrated_carpet_{m}.png", fronts[fronts.model == m],
                           caption=caption) for m in ("type1", "type2") if m in cal_settings}
    figs["fronts"] = plot_fronts(dict(tuple(fronts.groupby("model", sort=False))), figures / "calibrated_fronts.png",
                                 dict(tuple(results.groupby("model", sort=False))), caption=caption)
    f_hop, zeta_hop = _wheel_hop(cal.calibrated.vehicle_obj)
    d_tire = tire["dw"] / (2 * _math.sqrt(tire["cw"] * veh.mw))
    f_neutral, _ = _wheel_hop(cal.scan.vehicle_obj)
    scan_axes = {a: sorted(set(float(x) for x in scan[a])) for a in ranked.axes}
    same = all(_math.isclose(float(best[f"vehicle.{k}"]), tire[k]) for k in ("cw", "dw"))
    on_ridge = ((ties["vehicle.cw"] == tire["cw"]) & (ties["vehicle.dw"] == tire["dw"])).any()
    shown = lambda a: f"{a} {scan_axes[a][0]:g}-{scan_axes[a][-1]:g} ({len(scan_axes[a])} values)"  # noqa: E731
    per_scenario = len(scan) // max(scan["scenario_id"].nunique(), 1)
    spread = {m: (ties[f"{m}_comfort_change"].min(), ties[f"{m}_comfort_change"].max())
              for m in ("type1", "type2") if f"{m}_comfort_change" in ties.columns}
    L = ["## Calibrated to the published settings", "",
         "The paper states neither its tire's stiffness nor its damping, and those decide its numbers. It does "
         "publish its optimal settings. `suspsweep calibrate` finds the tire that puts the fronts' ends where the "
         "paper says they are: the unknowns are scenarios of one sweep "
         f"(`{Path(cal.scan.source).name}`: {shown('vehicle.cw')} N/m x {shown('vehicle.dw')} N s/m, "
         f"{per_scenario:,} points of the models' grids in each, {len(scan):,} points, {cal.scan.simulation.method} "
         "path), and each scenario's distance is the root mean square, over every published parameter, of the miss "
         f"of its front's end in units of that parameter's grid range (docs/model.md, section 8). Targets (`{cal.targets}`):",
         "", "| model | end | published setting |", "|---|---|---|"]
    L += [f"| {t.model} | {t.end} | {', '.join(f'{k} = {v:g}' for k, v in t.settings.items())} |" for t in targets.targets]
    from suspsweep.analysis.calibrate import targets_on_bounds

    bounds = targets_on_bounds(scan, targets)
    if bounds:
        L += ["", f"{len(bounds)} of the published values are bounds of the grid ({'; '.join(bounds)}): an end pushed "
              "against such a bound meets its target in every scenario, so those targets tell tires apart only where "
              "an end leaves its bound."]
    L += ["", f"![Calibration: distance and Type 2 comfort change over the tire]({rel(heat)})", ""]
    if len(ties) > 1:
        rising = np.corrcoef(ties["vehicle.cw"], ties["vehicle.dw"])[0, 1] if ties["vehicle.cw"].nunique() > 1 and \
            ties["vehicle.dw"].nunique() > 1 else 0.0
        trend = ("stiffer tires with more damping" if rising > 0 else "stiffer tires with less damping" if rising < 0
                 else "tires that differ in one value only")
        L += [f"{len(ties)} scenarios tie at distance {best['distance']:.3f}: " + "; ".join(
            f"{assignments_text({a: r[a] for a in ranked.axes})} (Type 2 comfort {_pct(r.get('type2_comfort_change'))}, "
            f"Type 1 {_pct(r.get('type1_comfort_change'))})" for _, r in ties.iterrows())
            + f". The settings pin the tire to a set of {trend}, not to one point. Over the tie the predicted Type 2 "
            f"comfort gain runs from {_pct(spread['type2'][1])} to {_pct(spread['type2'][0])}. `calibrate` lists the "
            "middle of a tie first (in units of the scan's ranges, so a wider scan can move it): "
            f"{assignments_text({a: best[a] for a in ranked.axes})}.", ""]
    else:
        L += [f"The nearest scenario, at distance {best['distance']:.3f}, is {assignments_text({a: best[a] for a in ranked.axes})}.", ""]
    hop_in = 8.0 <= f_hop <= 14.0
    damp_in = d_tire <= 2 * 0.05
    L += [f"`{Path(cal.calibrated.source).name}` runs the car with cw = {tire['cw']:,.0f} N/m, dw = {tire['dw']:g} N s/m"
          + (" (the scenario `calibrate` lists first)" if same else
             " (one of the scenarios tied at rank 1)" if on_ridge else
             " (NOT the scan's nearest scenario: regenerate it from `suspsweep calibrate`)")
          + f". Its wheel hops at {f_hop:.1f} Hz (modal damping {zeta_hop:.2f}; the neutral tire's at {f_neutral:.1f} Hz), "
          f"{'inside' if hop_in else 'outside'} the 8-14 Hz of the source below; the tire's own damping ratio "
          f"dw / (2 sqrt(cw mw)) is {d_tire:.3f}, {'within' if damp_in else 'beyond'} twice the 0.05 the same source "
          f"gives for a tire's own damping. By that test the tire is {'plausible' if hop_in and damp_in else 'NOT plausible'} "
          f"for a passenger car. Source: {TIRE_REFERENCE}.", ""]
    sim = cal.calibrated.simulation
    how = (f"{sim.method.upper()}, {len(results):,} points, one {sim.duration - sim.t_settle:g} s road" if sim.method == "rk4"
           else f"{sim.method} path, {len(results):,} points")
    wanted = {(t.model, t.end) for t in targets.targets}
    L += [f"Claims on the calibrated tire ({how}; the exact path beside it has no run-length error), next to the "
          "neutral tire of the first table. A setting is *used* where its front end is a target, everything else is "
          "*predicted*:", "",
          "| claim | paper | neutral tire | calibrated tire (RK4) | calibrated tire (exact) | to the calibration |",
          "|---|---:|---:|---:|---:|---|"]
    neutral = {c: o for c, _, o, _ in _claims(g, settings)}
    exact_rows = {c: o for c, _, o, _ in _claims(ge, cal_settings)}
    for claim_, paper, ours, ends in _claims(gc, cal_settings):
        ex = exact_rows.get(claim_, "") if not ends else "(as RK4)" if exact_rows.get(claim_) == ours else exact_rows.get(claim_, "")
        role = ("used (a target)" if any(e in wanted for e in ends) else
                "predicted" if not ends else "predicted (a setting no target names)")
        L.append(f"| {claim_} | {paper} | {neutral.get(claim_, '')} | {ours} | {ex} | {role} |")
    L += ["", f"Predicted against published: Type 2 comfort {_pct(gc.get('type2_comfort'))} (paper about "
          f"{PAPER['type2_comfort']:+.0%}), Type 1 comfort {_pct(gc.get('type1_comfort'))} (paper about "
          f"{PAPER['type1_comfort']:+.0%}), safety {_pct(gc.get('type1_safety'))} / {_pct(gc.get('type2_safety'))} "
          f"(paper about {PAPER['safety']:+.0%}). Fig. 4 of the calibrated car ({sim.method.upper()}):", ""]
    for key, title in (("type1", "Conflict diagram, Type 1, calibrated tire"), ("type2", "Conflict diagram, Type 2, calibrated tire"),
                       ("fronts", "Pareto fronts, calibrated tire")):
        if key in figs:
            L += [f"### {title}", "", f"![{title}]({rel(figs[key])})", ""]
    return L, tire, {"gains": gc, "spread": spread}


def _pct(v: float) -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:+.1%}"


def _claims(g: dict[str, float], settings: dict[str, dict]) -> list[tuple[str, str, str, str]]:
    """The first paper's claims of Sect. 3.4-3.5: (claim, paper's value, this tool's, the front ends
    ``(model, end)`` whose settings the row shows: none for a gain), from the gains ``g``
    (:func:`_gains`) and front-end ``settings``."""
    fmt = lambda p: ", ".join(f"{k} = {v:g}" for k, v in p.items())  # noqa: E731
    rows = [("Type 1 comfort-optimal `zc_iso_rms` vs standard", f"about {PAPER['type1_comfort']:+.0%}",
             _pct(g.get("type1_comfort")), ()),
            ("Type 2 comfort-optimal `zc_iso_rms` vs standard", f"about {PAPER['type2_comfort']:+.0%}",
             _pct(g.get("type2_comfort")), ()),
            ("Type 1 safety-optimal `fdyn_rms` vs standard", f"about {PAPER['safety']:+.0%} (\"marginal\")",
             _pct(g.get("type1_safety")), ()),
            ("Type 2 safety-optimal `fdyn_rms` vs standard", "(not stated)", _pct(g.get("type2_safety")), ())]
    if "type2" in settings:
        rows += [("Type 2 comfort setting (Fig. 5: q = 0)", "`fc_low` 0.8 Hz, `Dc_high` = 0",
                  fmt(settings["type2"]["comfort"]), (("type2", "comfort"),)),
                 ("Type 2 safety setting (Sect. 3.5: q -> 2)", "`fc_low` = 1.2 Hz, `Dc_low` = 0.7, `Dc_high` = 0.42",
                  fmt(settings["type2"]["safety"]), (("type2", "safety"),))]
    if "type1" in settings:
        rows += [("Type 1 COHD / SOHD (Fig. 4 upper)", "(marked, values not printed)",
                  f"{settings['type1']['comfort'].get('Dc_high', float('nan')):g} / "
                  f"{settings['type1']['safety'].get('Dc_high', float('nan')):g}", (("type1", "comfort"), ("type1", "safety")))]
    if "standard" in settings:
        rows += [("Standard safety-optimal setting", "`fc` = 1.5 Hz, `Dc` = 0.44 (Koch et al. 2011b)",
                  fmt(settings["standard"]["safety"]), (("standard", "safety"),))]
    return rows


def build_report(cfg: StudyConfig, out: str | Path, figures: str | Path, jobs: int | None = None,
                 sensitivity: bool = True, closed_loop: StudyConfig | None = None, progress=None,
                 second_paper: StudyConfig | None = None, results: pd.DataFrame | None = None,
                 calibration: Calibrated | None = None) -> Path:
    """Write the Markdown report to ``out`` and its figures into ``figures``; returns ``out``.

    ``calibration``: the tire scan, its targets and the calibrated config, for the section
    "Calibrated to the published settings" (and its closed-loop block).

    ``progress(message)`` is called at the start of every stage. ``results``: rows to report on
    (e.g. of ``suspsweep refine``) instead of running ``cfg``'s sweep.
    """
    import tempfile

    from suspsweep.errors import ConfigError

    say = progress or (lambda message: None)
    out, final = Path(out), Path(figures)
    try:  # the grid-extension section runs the config on the exact path: refuse now, not after the figures
        _variant(cfg, "exact")
    except ConfigError as exc:
        raise ConfigError(f"{exc} (the report extends the grid on the exact path)") from None
    # figures are drawn into a staging folder and moved into `final` with the report: a report that
    # stops half-way leaves no figure and no folder behind
    with tempfile.TemporaryDirectory(prefix="suspsweep-report-") as staging:
        return _build_report(cfg, out, final, Path(staging), jobs, sensitivity, closed_loop, say, second_paper,
                             results, calibration)


def _build_report(cfg, out, final, figures, jobs, sensitivity, closed_loop, say, second_paper, results,
                  calibration=None) -> Path:
    """:func:`build_report` with its figures drawn into ``figures`` (the staging folder) and moved into
    ``final`` just before the report is written."""
    import shutil

    from suspsweep.plots import plot_carpet, plot_fronts, plot_freqresp, road_caption

    if results is None:
        say(f"sweep of {Path(cfg.source).name} ({cfg.simulation.method})")
        results = run_sweep(cfg, jobs=jobs)
    caption = road_caption({"config": cfg.to_dict()})
    say("fronts and figures")
    fronts = pareto_fronts(results)
    table = summary_table(fronts)
    settings = optimal_settings(fronts)
    vehicle = cfg.vehicle_obj
    rel = lambda p: os.path.relpath(final / Path(p).name, out.parent)  # where the staged figure will be

    figs = {}
    for m in ("type1", "type2", "standard"):
        if m in settings:
            figs[f"carpet_{m}"] = plot_carpet(results, m, figures / f"carpet_{m}.png", fronts[fronts.model == m],
                                              caption=caption)
    figs["fronts"] = plot_fronts(dict(tuple(fronts.groupby("model", sort=False))), figures / "fronts.png",
                                 dict(tuple(results.groupby("model", sort=False))), caption=caption)
    figs["freqresp"] = plot_freqresp(freqresp_curves(vehicle, {m: {k: s[k] for k in ("comfort", "safety")}
                                                               for m, s in settings.items()}),
                                     figures / "freqresp.png")
    g = _gains(results)
    L = [
        "# Reproduction report: frequency-selective reference models (first paper, Fig. 4 and 5)",
        "",
        f"Generated by `make report` (suspsweep {__version__}) from `{Path(cfg.source).name}`: "
        f"{len(results)} points, RK4 at dt = {cfg.simulation.dt:g} s over {cfg.simulation.duration - cfg.simulation.t_settle:g} s "
        f"of {cfg.road.kind} road (after {cfg.simulation.t_settle:g} s settling). Do not edit by hand: regenerate.",
        "",
        "Nothing here is tuned to the paper. Where the paper does not reproduce, the numbers say so.",
        "",
        "## Claims and numbers",
        "",
        "| claim (first paper, Sect. 3.4-3.5) | paper | suspsweep |",
        "|---|---:|---:|",
    ]
    L += [f"| {claim} | {paper} | {ours} |" for claim, paper, ours, _ in _claims(g, settings)]
    L += ["", "Per model (fronts from `fdyn_rms` and `zc_iso_rms`, both minimised):", "",
          "| model | comfort-optimal zc_iso_rms (m/s²) | at fdyn_rms (N) | safety-optimal fdyn_rms (N) | at zc_iso_rms (m/s²) | front points |",
          "|---|---:|---:|---:|---:|---:|"]
    sizes = fronts.groupby("model").size()

    def pm(r, end, col, f):  # a replicated run's standard error after the value
        e = settings[r["model"]].get(f"{end}_se", {}).get(col)
        return f"{r[f'{end}_{col}']:{f}}" + (f" ± {e:{f}}" if e is not None and math.isfinite(e) else "")

    for _, r in table.iterrows():
        L.append(f"| {r['model']} | {pm(r, 'comfort', 'zc_iso_rms', '.4f')} | {pm(r, 'comfort', 'fdyn_rms', '.0f')} | "
                 f"{pm(r, 'safety', 'fdyn_rms', '.0f')} | {pm(r, 'safety', 'zc_iso_rms', '.4f')} | {sizes[r['model']]} |")
    if any("comfort_se" in s for s in settings.values()):
        how = (f"the batch means of {cfg.simulation.batches} batches of one road (`simulation.batches`"
               if cfg.simulation.road_batches else
               f"the {cfg.simulation.replicates} road replicates (`simulation.replicates`")
        L += ["", f"± : standard error over {how}, docs/sweep.md)."]
    L += ["", "Parameters along the fronts (from the comfort-optimal end, share of the front's `fdyn_rms` span "
          "walked towards the safety-optimal end):", "",
          "| model | position | fc / fc_low (Hz) | Dc / Dc_low | Dc_high | zc_iso_rms | fdyn_rms |",
          "|---|---:|---:|---:|---:|---:|---:|"]
    for m, f in fronts.groupby("model", sort=False):
        f = f.sort_values("fdyn_rms", ascending=False)
        lo, hi = f["fdyn_rms"].min(), f["fdyn_rms"].max()
        for share in (0.0, 0.25, 0.5, 0.75, 1.0):
            target = hi - share * (hi - lo)
            r = f.loc[(f["fdyn_rms"] - target).abs().idxmin()]
            selective = REGISTRY[m].frequency_selective
            freq, along = REGISTRY[m].lines
            fc, dc = r[freq], r[along]
            dh = f"{r['Dc_high']:g}" if selective else "-"
            L.append(f"| {m} | {share:.0%} | {fc:g} | {dc:g} | {dh} | {r['zc_iso_rms']:.4f} | {r['fdyn_rms']:.0f} |")
    tire, cal_lines, why_tire = None, [], ""
    if calibration is not None:  # computed here: the next paragraph names what it predicts
        say(f"calibration: {Path(calibration.scan.source).name} against {Path(calibration.targets).name}")
        cal_lines, tire, predicted = _calibration(calibration, g, settings, figures, rel, jobs, say)
        gc, spread = predicted["gains"], predicted["spread"]
        over = lambda m: (f" (exact path: {_pct(spread[m][1])} to {_pct(spread[m][0])} over the tires tied with it)"  # noqa: E731
                          if m in spread and spread[m][0] != spread[m][1] else "")
        why_tire = (f" With the tire calibrated to the paper's published settings (section \"Calibrated to the "
                    f"published settings\": cw = {tire['cw']:,.0f} N/m, dw = {tire['dw']:g} N s/m) the same models "
                    f"predict Type 2 {_pct(gc.get('type2_comfort'))}{over('type2')} and Type 1 "
                    f"{_pct(gc.get('type1_comfort'))}{over('type1')} comfort against the paper's about "
                    f"{PAPER['type2_comfort']:+.0%} and {PAPER['type1_comfort']:+.0%}.")
    L += ["", "## Why the numbers differ", "",
          "The paper's potential (15 % and 25 % comfort at the comfort-optimal end) does not reproduce with the "
          "linear reference models as docs/model.md defines them; the safety gain does (a few per cent). Candidate reasons, "
          "none of which this report adjusts to hit the paper: the paper simulated a \"simplified\" quarter car "
          "with an asymmetric damper linearised separately in compression and tension; its road roughness, tire "
          "stiffness and tire damping are not stated (the rms levels scale with roughness, the gains do not for a "
          "linear model); which stiffness `d_high` refers to is not stated; the comfort-optimal end of every front "
          "sits on the lower bounds of the grid (`fc_low` = 0.8 Hz, `Dc_low` = 0.18), so the gains there depend on "
          "those bounds (sensitivity table below)." + why_tire, ""]
    L += ["## Figures", ""]
    for key, title in (("carpet_type1", "Conflict diagram, Type 1 (cf. Fig. 4 upper)"),
                       ("carpet_type2", "Conflict diagram, Type 2"),
                       ("fronts", "Pareto fronts (cf. Fig. 4 lower)"),
                       ("freqresp", "Frequency responses of the comfort and safety settings (cf. Fig. 5)")):
        if key in figs:
            L += [f"### {title}", "", f"![{title}]({rel(figs[key])})", ""]
    page = _explore_page(cfg, results, fronts)
    if page is not None:
        L += ["### Explore the study", "",
              f"[{EXPLORE_PAGE}]({EXPLORE_PAGE}): this sweep's {len(results)} points, its fronts and the front points' "
              "frequency responses in one self-contained page to open in a browser (no network needed; "
              f"{len(page.encode('utf-8')) / 1e6:.1f} MB): hover for a point's settings and metrics, click to pin it "
              "and draw its responses, brush the parallel coordinates to filter, copy a pinned setting as a "
              "`--set` line or YAML. `suspsweep explore` writes such a page of any results file (docs/plots.md).", ""]
    else:
        L += ["### Explore the study", "", f"Not written: {EXPLORE_PAGE} needs plotly (pip install 'suspsweep[explore]').", ""]
    say("grid bounds (refine --extend, exact path)")
    L += _extended(cfg, jobs)
    say("adaptation maps")
    L += _adaptation(cfg, fronts, results, figures, rel)
    L += cal_lines
    if sensitivity:
        say("sensitivity study")
        L += _sensitivity(cfg, jobs, calibrated=tire)
    if closed_loop is not None:
        say(f"closed loop of {Path(closed_loop.source).name}")
        cl_lines, neutral_q = _closed_loop(closed_loop, figures, rel, jobs)
        L += cl_lines
        if calibration is not None:
            say(f"closed loop of {Path(closed_loop.source).name} on the calibrated tire")
            L += _closed_loop_calibrated(closed_loop, calibration.calibrated, jobs, neutral_q)
    if second_paper is not None:
        say(f"second paper, {Path(second_paper.source).name}")
        L += _second_paper(second_paper, figures, rel)
    import json

    from suspsweep.files.storage import write_text_atomic

    from suspsweep.files.storage import provenance_stamp
    from suspsweep.engine.provenance import fingerprint

    prov = {**provenance_stamp("report", cfg, with_config=False), "fingerprint": fingerprint(cfg)}
    final.mkdir(parents=True, exist_ok=True)
    for f in sorted(figures.iterdir()):
        shutil.move(str(f), str(final / f.name))
    if page is not None:
        write_text_atomic(out.parent / EXPLORE_PAGE, page)
    return write_text_atomic(out, f"<!-- suspsweep: {json.dumps(prov)} -->\n\n" + "\n".join(_escape_tables(L)) + "\n")


#: the explore page ``make report`` writes next to the report
EXPLORE_PAGE = "explore_fig4.html"


def _explore_page(cfg: StudyConfig, results: pd.DataFrame, fronts: pd.DataFrame) -> str | None:
    """The explore page of the report's sweep (HTML text), None without plotly."""
    import importlib.util

    if importlib.util.find_spec("plotly") is None:
        return None
    from suspsweep.analysis.pareto import DEFAULT_X, DEFAULT_Y
    from suspsweep.engine.provenance import fingerprint
    from suspsweep.explore import explore_frame, page_html
    from suspsweep.files.storage import provenance_stamp

    meta = {**provenance_stamp("sweep_results", cfg), "fingerprint": fingerprint(cfg)}
    data = explore_frame(results, meta, fronts, [DEFAULT_X, DEFAULT_Y], source=f"the sweep of {Path(cfg.source).name}")
    return page_html(data, title=f"suspsweep explore: {Path(cfg.source).name} (reproduction report)")


def _escape_tables(lines: list[str]) -> list[str]:
    """Escape pipes inside the cells of the report's tables: a cell is what lies between the row's
    separating `` | `` (the report writes its separators with spaces round them)."""
    from suspsweep.files.markdown import cell

    out = []
    for line in lines:
        if line.startswith("| ") and line.endswith(" |"):
            body = line[1:-1]
            while "| |" in body:  # an empty cell: give it the spaces the split needs
                body = body.replace("| |", "|  |")
            cells = [c.strip() for c in body[1:-1].split(" | ")]
            line = "| " + " | ".join(cell(c) for c in cells) + " |"
        out.append(line)
    return out


def _first_rise(maps, param: str, tol: float = 0.005) -> float:
    """Smallest qfdyn at which ``param`` leaves its comfort value by more than ``tol``."""
    import numpy as np

    q = np.linspace(0, 2, 2001)
    v = maps.qfdyn(q)[param]
    above = np.flatnonzero(np.abs(v - v[0]) > tol)
    return float(q[above[0]]) if above.size else float("nan")


def _adaptation(cfg: StudyConfig, fronts: pd.DataFrame, results: pd.DataFrame, figures: Path, rel) -> list[str]:
    """Section 3.5 of the paper against the fitted maps (``suspsweep adapt``)."""
    import numpy as np

    from suspsweep.errors import AdaptError
    from suspsweep.analysis.adapt import build_maps, schedule_losses
    from suspsweep.plots import plot_maps
    from suspsweep.engine.inputs import build_road
    from suspsweep.engine.evaluation import run_points

    L = ["## Adaptation maps (first paper, Sect. 3.5)", "",
         "Fitted by `suspsweep adapt` from the fronts above: `qfdyn` walks the front by normalised `fdyn_rms`; "
         "isotonic regression with held end points, then PCHIP (see `docs/model.md`). The schedule is "
         "re-simulated by RK4 on the sweep's road at 11 values of `qfdyn`.", ""]
    road = build_road(cfg)
    vehicle = cfg.vehicle_obj
    maps = {}
    for model in ("type2", "type1", "standard"):
        if model not in set(fronts["model"]):
            continue
        try:
            maps[model] = build_maps(fronts, results, model)
        except AdaptError:
            continue
        sim = lambda settings, m=model: run_points(vehicle, road, cfg.simulation.t_settle, [(m, p) for p in settings])
        losses = schedule_losses(maps[model], fronts, sim)
        L.append(f"- **{model}**: largest distance of a scheduled setting from the front "
                 f"{losses['front_distance'].max():.2%}; worst comfort loss at equal `fdyn_rms` "
                 f"{losses['comfort_loss'].max():+.2%}, worst safety loss at equal `zc_iso_rms` {losses['safety_loss'].max():+.2%} "
                 "(negative: the off-grid schedule beats the grid's front).")
        path = plot_maps(maps[model], figures / f"maps_{model}.png")
        L += ["", f"![Adaptation maps, {model}]({rel(path)})", ""]
    L += ["| statement (paper) | paper | suspsweep |", "|---|---|---|"]
    if "type2" in maps:
        m = maps["type2"]
        q = np.linspace(0, 2, 2001)
        sched = m.qfdyn(q)
        reach = np.flatnonzero(sched["Dc_low"] >= 0.7 - 1e-6)
        fc_at = float(sched["fc_low"][reach[0]]) if reach.size else float("nan")
        L += [f"| Type 2: `fc_low` held at 0.8 Hz until `qfdyn` about 0.8, then rising | 0.8 | held at {m.comfort['fc_low']:g} Hz until `qfdyn` = {_first_rise(m, 'fc_low'):.2f} |",
              f"| Type 2: `Dc_low` first raised (with `Dc_high`) while `fc_low` is held | yes | `Dc_low` leaves {m.comfort['Dc_low']:g} at `qfdyn` = {_first_rise(m, 'Dc_low'):.2f}, `Dc_high` leaves {m.comfort['Dc_high']:g} at {_first_rise(m, 'Dc_high'):.2f} |",
              f"| Type 2: `Dc_low` reaches 0.7 at `fc_low` about 0.9 Hz | 0.9 Hz | {'at ' + format(fc_at, 'g') + ' Hz' if reach.size else 'never'} |",
              f"| Type 2 safety end: `Dc_high`, `fc_low` | 0.42, 1.2 Hz | {m.safety['Dc_high']:g}, {m.safety['fc_low']:g} Hz |"]
    if "standard" in maps:
        m = maps["standard"]
        L += [f"| Standard safety end: `fc`, `Dc` | 1.5 Hz, 0.44 | {m.safety['fc']:g} Hz, {m.safety['Dc']:g} |"]
    L.append("")
    return L


def _sensitivity(cfg: StudyConfig, jobs: int | None = None, calibrated: dict | None = None) -> list[str]:
    """Gains of Type 1 / Type 2 over standard when the unstated values change (exact path);
    ``calibrated`` (``{"cw": ..., "dw": ...}``) adds the calibrated tire with either ``d_high_ref``."""
    v = cfg.vehicle
    # the unstated vehicle values: one scenario sweep (zip: one value changed per scenario)
    cases = [("this report's setting, exact path", {})]
    cases += [(f"tire stiffness cw = {cw:,} N/m (here {v.cw:,.0f})", {"cw": float(cw)}) for cw in (150_000, 350_000)]
    cases += [(f"tire damping dw = {dw:g} N s/m (here {v.dw:g})", {"dw": dw}) for dw in (100.0, 300.0)]
    cases += [("d_high refers to c_phys instead of c_low", {"d_high_ref": "c_phys"})]
    if calibrated is not None:
        tire = f"calibrated tire cw = {calibrated['cw']:,.0f} N/m, dw = {calibrated['dw']:g} N s/m"
        cases += [(f"{tire}, d_high refers to {ref}", {**calibrated, "d_high_ref": ref}) for ref in ("c_low", "c_phys")]
    axes = {f"vehicle.{k}": [c.get(k, getattr(v, k)) for _, c in cases] for k in ("cw", "dw", "d_high_ref")}
    # the grid's lower damping bound: a scenario axis over each range's start (lists: reruns)
    starts = {f"models[{i}].grid.{key}.start": m.grid[key].start for i, m in enumerate(cfg.models)
              for key in ("Dc", "Dc_low") if key in m.grid and hasattr(m.grid[key], "start")}
    ranged = all(not isinstance(m.grid.get(k), list) for m in cfg.models for k in ("Dc", "Dc_low"))
    lowers = (0.10, 0.25)
    if ranged and starts:
        n0 = len(cases)
        cases += [(f"lower bound of Dc, Dc_low = {lower:g} (here 0.18)", {}) for lower in lowers]
        for k in axes:
            axes[k] += [axes[k][0]] * len(lowers)
        for k, start in starts.items():
            axes[k] = [start] * n0 + list(lowers)
    _, exact = _variant(cfg, "", None)
    study = exact.edited(lambda raw: raw.update(scenarios={"zip": True, **axes}))
    by_scenario = run_sweep(study, jobs=jobs)
    scenario_rows = [(label, by_scenario[by_scenario["scenario_id"] == i]) for i, (label, _) in enumerate(cases)]
    variants = []
    if not (ranged and starts):
        for lower in lowers:
            variants.append(_variant(cfg, f"lower bound of Dc, Dc_low = {lower:g} (here 0.18)", lower=lower))
    # RK4 rows: what the exact path cannot do (a nonlinear damper, a road other than white velocity)
    for r in (2.0, 3.0):
        variants.append(_variant(cfg, f"asymmetric damper, d_tension/d_compression = {r:g} (RK4)",
                                 {"damper_asymmetry": r}, method="rk4"))
    if cfg.road.kind == "white_velocity":
        for w in (2.0, 2.5, 3.0):
            variants.append(_variant(cfg, f"ISO 8608 harmonic road, waviness w = {w:g} (RK4)", method="rk4",
                                     road={"kind": "iso8608", "waviness": w}))
    rows = ["## Sensitivity to what the paper does not state", "",
            "Each row is the whole sweep with one value changed, by the exact Lyapunov path "
            "(linear models on white road velocity, identical to RK4 within the run-length error) unless "
            "it says RK4: the asymmetric damper (the first paper's damper, linearised separately in "
            "compression and tension with the mean coefficient that Dc names) and roads of another "
            "waviness (`Gd(n) = Gd(n0) (n/n0)^-w`, same class and speed) need the time-domain kernel. "
            "The exact rows are the scenarios of one scenario sweep (`scenarios:` with `zip: true` over "
            "`vehicle.cw`, `vehicle.dw`, `vehicle.d_high_ref` and the start of every `Dc` / `Dc_low` range); "
            "the RK4 rows are reruns. Negative = better than standard.", "",
            "| variant | Type 1 comfort | Type 2 comfort | Type 1 safety | Type 2 safety |",
            "|---|---:|---:|---:|---:|"]
    runs = scenario_rows + [(label, run_sweep(c, jobs=jobs)) for label, c in variants]
    for label, results in runs:
        g = _gains(results)
        rows.append(f"| {label} | {_pct(g.get('type1_comfort'))} | {_pct(g.get('type2_comfort'))} | "
                    f"{_pct(g.get('type1_safety'))} | {_pct(g.get('type2_safety'))} |")
    rows.append("")
    return rows


# first paper, Table 1 (50 km/h): passive, standard, type 1, type 2
PAPER_TABLE1 = {
    "zc_acc_rms": (1.71, 1.24, 1.30, 1.19), "zc_iso_rms": (1.06, 0.93, 0.95, 0.90),
    "zc_acc_max": (6.33, 4.12, 4.43, 4.05), "fdyn_rms": (1158, 953, 984, 953),
    "fdyn_min": (-3327, -2657, -2820, -2747), "zcw_min": (-8.9, -6.7, -6.4, -6.5),
}
PAPER_INSIDE = {50: {"standard": 0.21, "type2": 0.06}, 75: {"standard": 0.51, "type2": 0.46}}


def _table1_rows(long: pd.DataFrame) -> list[str]:
    """The paper's Table 1 (50 km/h) beside a comparison's: passive values and benefits."""
    names = ("passive", "standard", "type1", "type2")
    sub = long[long["speed_kmh"] == 50].set_index("controller") if 50 in set(long["speed_kmh"]) else None
    if sub is None or not all(n in sub.index for n in names):
        return []
    L = ["| quantity (50 km/h) | paper: passive | paper: benefit std / T1 / T2 | suspsweep: passive | suspsweep: benefit std / T1 / T2 |",
         "|---|---:|---|---:|---|"]
    scale = {"zcw_min": 100.0}
    for col, vals in PAPER_TABLE1.items():
        pb = " / ".join(f"{1 - abs(v) / abs(vals[0]):+.1%}" for v in vals[1:])
        ours = [sub.loc[n, col] * scale.get(col, 1.0) for n in names]
        ob = " / ".join(f"{1 - abs(v) / abs(ours[0]):+.1%}" for v in ours[1:])
        L.append(f"| {col} | {vals[0]:g} | {pb} | {ours[0]:.4g} | {ob} |")
    L.append("| p_plus (W) | 0 | 55 / 44 / 62 | 0 | " + " / ".join(number(sub.loc[n, 'p_plus'], 3) for n in names[1:]) + " |")
    return L


def _table1_block(long: pd.DataFrame, runs, signals: str) -> list[str]:
    """The Table 1 rows (:func:`_table1_rows`), the share of desired damper forces inside the band
    at 50 and 75 km/h, then a blank line and the line of mean adaptation signals (``signals: ...``)."""
    L = _table1_rows(long)
    for v in (50, 75):
        t = long[long["speed_kmh"] == v].set_index("controller")
        if {"standard", "type2"} <= set(t.index):
            L.append(f"| desired damper force inside band, {v} km/h (standard / type2) | | "
                     f"{PAPER_INSIDE[v]['standard']:.0%} / {PAPER_INSIDE[v]['type2']:.0%} | | "
                     f"{t.loc['standard', 'inside_band']:.0%} / {t.loc['type2', 'inside_band']:.0%} |")
    return L + ["", f"{signals}: " + "; ".join(
        f"{r.controller} at {r.speed_kmh:g} km/h: qfdyn {r.metrics['qfdyn_mean']:.2f}, qsusp {r.metrics['qsusp_mean']:.2f}"
        for r in runs if r.controller in ("standard", "type2")) + "."]


def _mean_qfdyn(runs) -> dict[tuple[str, float], float]:
    """Mean ``qfdyn`` [-] of the standard and Type 2 controllers per (controller, speed)."""
    return {(r.controller, float(r.speed_kmh)): float(r.metrics["qfdyn_mean"]) for r in runs
            if r.controller in ("standard", "type2")}


def _closed_loop_calibrated(cl_cfg: StudyConfig, calibrated: StudyConfig, jobs: int | None = None,
                            neutral_qfdyn: dict | None = None) -> list[str]:
    """Table 1 again with the calibrated tire: the car of ``cl_cfg`` on that tire, its reference
    models scheduled through the maps of the calibrated sweep; ``neutral_qfdyn`` (:func:`_mean_qfdyn`
    of the neutral run) to say where the schedule sits against it."""
    from suspsweep.closedloop.comparison import compare, controllers, maps_from_sweep

    tire = {"cw": calibrated.vehicle.cw, "dw": calibrated.vehicle.dw}

    def edit(raw):
        raw["vehicle"].update(tire)
        raw["hybrid"]["adaptation"]["sweep"] = str(Path(calibrated.source).resolve())

    cal_cl = cl_cfg.edited(edit)
    kinds = [k for k, _ in controllers(cal_cl)]
    long, runs = compare(cal_cl, maps=maps_from_sweep(cal_cl, kinds, jobs=jobs), record_every=0)
    L = ["### On the calibrated tire", "",
         f"The same comparison with the tire of `{Path(calibrated.source).name}` (cw = {tire['cw']:,.0f} N/m, "
         f"dw = {tire['dw']:g} N s/m) in the plant and the adaptation maps of that sweep; benefits against the "
         "passive car on the same tire.", ""]
    L += _table1_block(long, runs, "Mean adaptation signals on the calibrated tire")
    here = _mean_qfdyn(runs)
    common = sorted(set(here) & set(neutral_qfdyn or {}))
    if common:
        higher = sum(here[k] > neutral_qfdyn[k] for k in common)
        L[-1] += (f" Against the neutral tire the mean `qfdyn` is higher in {higher} of {len(common)} runs "
                  f"({', '.join(f'{k[0]} {k[1]:g} km/h {neutral_qfdyn[k]:.2f} -> {here[k]:.2f}' for k in common)})"
                  + (": the schedule sits nearer the safety ends (harder settings) on the calibrated tire."
                     if higher == len(common) else "."))
    return L + [""]


def _closed_loop(cl_cfg: StudyConfig, figures: Path, rel, jobs: int | None = None) -> tuple[list[str], dict]:
    """Table 1 of the paper next to ``suspsweep compare``, and the damper band's influence; with the
    runs' mean ``qfdyn`` (:func:`_mean_qfdyn`)."""
    from suspsweep.closedloop.comparison import compare, fig6_panels, damper_band, maps_from_sweep, controllers
    from suspsweep.plots import plot_damper_forces

    kinds = [k for k, _ in controllers(cl_cfg)]
    maps = maps_from_sweep(cl_cfg, kinds, jobs=jobs)
    long, runs = compare(cl_cfg, maps=maps)
    fig = plot_damper_forces(fig6_panels(runs), damper_band(cl_cfg), figures / "table1_fig6.png")
    L = ["## Closed loop (first paper, Sect. 4, Table 1)", "",
         f"`suspsweep compare {Path(cl_cfg.source).name}`: the hybrid suspension (5 Hz spring-mount actuator, "
         "CVD with the default band and 15 ms valve response, buffers) with online `qfdyn`/`qsusp` from "
         "estimated signals, the reference models scheduled through the adaptation maps of "
         f"`{cl_cfg.hybrid.adaptation.sweep}`. Road: synthetic ISO 8608 class C profile (the paper's measured "
         "country road is not available), 60 s after settling. Benefit = `1 - |x| / |x_passive|`.", ""]
    L += _table1_block(long, runs, "Mean adaptation signals")
    L += ["", f"![Desired damper forces vs the band]({rel(fig)})", "",
        "### Sensitivity to the damper band", "",
        "`hybrid.damper.band_scale` divides the softest and multiplies the hardest characteristic; `unlimited` "
        "makes the damper an ideal force source. 50 km/h, benefits against the passive car of the same run.", "",
        "| band | type2 zc_iso benefit | type2 fdyn benefit | type2 inside band | standard zc_iso benefit | standard inside band |",
        "|---|---:|---:|---:|---:|---:|"]
    for label, over in (("0.5x (narrower)", {"band_scale": 0.5}), ("1x (default)", {}), ("2x (wider)", {"band_scale": 2.0}),
                        ("unlimited", {"unlimited": True})):
        def edit(raw, over=over):
            raw["hybrid"]["damper"].update(over)
            raw["compare"]["speeds_kmh"] = [50.0]

        lg, _ = compare(cl_cfg.edited(edit), record_every=0, maps=maps)
        t = lg.set_index("controller")
        ben = lambda n, col, t=t: 1 - abs(t.loc[n, col]) / abs(t.loc["passive", col])
        L.append(f"| {label} | {ben('type2', 'zc_iso_rms'):+.1%} | {ben('type2', 'fdyn_rms'):+.1%} | "
                 f"{t.loc['type2', 'inside_band']:.0%} | {ben('standard', 'zc_iso_rms'):+.1%} | {t.loc['standard', 'inside_band']:.0%} |")
    L.append("")
    return L, _mean_qfdyn(runs)


# --- the second paper (Whitlock, force-controlled semi-active damping, Sect. S) --------------------

def _zero_crossing_rate(x, dt: float) -> float:
    """Mean frequency [Hz] of a signal by its zero crossings (about its mean)."""
    import numpy as np

    y = np.asarray(x) - np.mean(x)
    return float(np.count_nonzero(np.diff(np.signbit(y)))) / (2.0 * len(y) * dt)


def second_paper_study(cfg: StudyConfig, ratios=(0.0, 1.0, 2.0, 3.0, 4.0), window: float = 10.0,
                       f_max: float = float("inf")) -> pd.DataFrame:
    """The second paper's Sect. S quantities for ``sa_force`` at ``Ba/Bp`` in ``ratios`` on the
    config's road: whole-run rms of body and wheel velocity, travel and damper velocity, the
    largest actuator force ``Ba V1``, and over the last ``window`` [s] (the paper's 10 s figures)
    the peak-to-peak body and wheel positions, their rms about the window mean and the mean
    frequencies of wheel and body motion."""
    import numpy as np

    from suspsweep.engine.inputs import build_road
    from suspsweep.engine.single import simulate_one

    road = build_road(cfg)
    rows = []
    for r in ratios:
        res = simulate_one(cfg, "sa_force", {"Ba_ratio": r, "F_max": f_max}, record=True, road=road)
        ts = res.timeseries
        w = ts[ts["t"] >= ts["t"].iloc[-1] - window]
        m = res.metrics
        zc, zw = w["zc"].to_numpy(), w["zw"].to_numpy()
        rows.append({
            "Ba_ratio": r, "vc_rms": m["vc_rms"], "vw_rms": m["vw_rms"], "zcw_rms": m["zcw_rms"],
            "vcw_rms": m["vcw_rms"], "zc_acc_rms": m["zc_acc_rms"], "fa_max": m["fa_max"],
            "zc_p2p": float(np.ptp(zc)), "zw_p2p": float(np.ptp(zw)),
            "zc_rms_window": float(np.std(zc)), "zw_rms_window": float(np.std(zw)),
            "vc_p2p": float(np.ptp(w["vc"])), "vw_p2p": float(np.ptp(w["vw"])),
            "f_body": _zero_crossing_rate(w["vc"], road.dt), "f_wheel": _zero_crossing_rate(w["vw"], road.dt),
            "_record": w,
        })
    return pd.DataFrame(rows)


def _monotone_down(v) -> bool:
    import numpy as np

    return bool(np.all(np.diff(np.asarray(v, dtype=float)) < 0))


def _second_paper(cfg: StudyConfig, figures: Path, rel) -> list[str]:
    """Each claim of the second paper's Sect. S next to this tool's numbers, with a verdict."""
    import numpy as np

    from suspsweep.plots import plot_timeseries

    t = second_paper_study(cfg)
    rec = pd.concat([row["_record"].assign(run=f"Ba = {row['Ba_ratio']:g} Bp") for _, row in t.iterrows()],
                    ignore_index=True)
    fig = plot_timeseries(rec, figures / "whitlock_fig_s4.png", layout="motion",
                          title="Force-controlled semi-active damping, Ba = 0..4 Bp (cf. second paper, Fig. S-4)")
    r = cfg.road
    roughness = f"ISO 8608 class {r.iso_class}" if getattr(r, "iso_class", None) else f"Gd(n0) = {getattr(r, 'gd_n0', float('nan')):g} m^3"
    L = ["## Second paper: force-controlled semi-active damping (Whitlock, Sect. S)", "",
         f"`{Path(cfg.source).name}`: the paper's car (its Table 1), the force-controlled law `sa_force` (eq. 5) at "
         f"`Ba/Bp` = 0..4 on a {r.kind.replace('_', '-')} road at {getattr(r, 'speed_kmh', float('nan')):g} km/h, "
         f"RK4 over {cfg.simulation.duration - cfg.simulation.t_settle:g} s after settling. The paper gives no "
         f"roughness: {roughness} is assumed (its effect is tabled below). The road height of random slopes is a "
         "random walk, so absolute positions have no stationary rms: like the paper's figures, positions are "
         "taken over the last 10 s (peak-to-peak and rms about that window's mean); velocities, travel and "
         "damper velocity are rms over the whole run.", "",
         "| Ba/Bp | rms vc (m/s) | rms vw (m/s) | rms zcw (mm) | rms vcw (m/s) | 10 s: p-p zc (cm) | p-p zw (cm) | "
         "rms zc, zw about mean (cm) | p-p vc, vw (m/s) | rms zc'' (m/s²) | max Ba V1 (N) |",
         "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for _, row in t.iterrows():
        L.append(f"| {row['Ba_ratio']:g} | {row['vc_rms']:.4f} | {row['vw_rms']:.4f} | {1000 * row['zcw_rms']:.2f} | "
                 f"{row['vcw_rms']:.4f} | {100 * row['zc_p2p']:.2f} | {100 * row['zw_p2p']:.2f} | "
                 f"{100 * row['zc_rms_window']:.2f}, {100 * row['zw_rms_window']:.2f} | {row['vc_p2p']:.3f}, {row['vw_p2p']:.3f} | "
                 f"{row['zc_acc_rms']:.3f} | {row['fa_max']:.0f} |")
    vc, vw, zcw, vcw = (t[c].to_numpy() for c in ("vc_rms", "vw_rms", "zcw_rms", "vcw_rms"))
    gains = -np.diff(vc) / vc[0]
    vw_change = float(np.max(np.abs(vw / vw[0] - 1)))
    zw_change = float(np.max(np.abs(t["zw_p2p"].to_numpy() / t["zw_p2p"].iloc[0] - 1)))
    f_ratio = float(t["f_wheel"].iloc[0] / t["f_body"].iloc[0])
    zc_drop = 1 - t["zc_rms_window"].iloc[1] / t["zc_rms_window"].iloc[0]
    verdict = lambda ok: "holds" if ok else "does not hold"
    best_zcw = t.loc[t["zcw_rms"].idxmin(), "Ba_ratio"]
    best_vcw = t.loc[t["vcw_rms"].idxmin(), "Ba_ratio"]
    fa4 = float(t.loc[t["Ba_ratio"] == 4.0, "fa_max"].iloc[0]) if (t["Ba_ratio"] == 4.0).any() else float("nan")
    L += ["", "| claim (second paper) | paper | suspsweep | verdict |", "|---|---|---|---|",
          f"| Fig. S-2: the wheel moves at about ten times the body's frequency | about 10x | {f_ratio:.1f}x (zero crossings of vw and vc, Ba = 0) | "
          f"{verdict(5 <= f_ratio <= 20)} (within a factor 2) |",
          f"| Fig. S-3: Ba = Bp attenuates the body's heave, little effect on the wheel | qualitative | body rms about the window mean "
          f"{-zc_drop:+.1%}, wheel rms vw {vw[1] / vw[0] - 1:+.1%} | {verdict(zc_drop > 0.05 and abs(vw[1] / vw[0] - 1) < 0.05)} |",
          f"| Fig. S-4a: a smoother body velocity as Ba rises | monotone | rms vc {', '.join(f'{v:.3f}' for v in vc)} m/s | "
          f"{verdict(_monotone_down(vc))} |",
          f"| Fig. S-4a: the largest gain from 0 to 1 Bp, little from 3 to 4 Bp | qualitative | rms vc steps {', '.join(f'{-g:+.1%}' for g in gains)} | "
          f"{verdict(gains[0] == gains.max() and gains[-1] == gains.min())} |",
          f"| Fig. S-4b: the wheel virtually unchanged | qualitative | rms vw within {vw_change:.1%} over the run (p-p of zw in "
          f"the 10 s window within {zw_change:.1%}) | {verdict(vw_change < 0.05)} |",
          f"| Hence suspension travel attenuated as Ba rises | monotone | rms zcw {', '.join(f'{1000 * v:.2f}' for v in zcw)} mm, "
          f"smallest at Ba = {best_zcw:g} Bp | {verdict(_monotone_down(zcw))} |",
          f"| Hence relative velocity attenuated as Ba rises | monotone | rms vcw {', '.join(f'{v:.3f}' for v in vcw)} m/s, "
          f"smallest at Ba = {best_vcw:g} Bp | {verdict(_monotone_down(vcw))} |",
          f"| Fig. S-5: the actuator force Ba V1 between 0 and about 2500 N at Ba = 4 Bp | 2500 N | {fa4:.0f} N | "
          f"{'same order' if 0.5 <= fa4 / 2500 <= 2 else 'differs'} (depends on the roughness, not stated) |", ""]
    L += ["Where a claim does not hold, why: the force-controlled law adds `Ba V1` when the body velocity and the "
          "damper velocity share a sign, which pulls the body towards its own inertial path (skyhook). That keeps "
          "lowering the body velocity, and the relative velocity with it, but a body that follows the road's slow "
          "height changes less leaves them to the suspension: below the body resonance skyhook damping costs "
          "deflection, the textbook trade-off of skyhook control. So travel falls from 0 to about 2 `Bp` and rises "
          "again. The paper inferred travel from position plots of 10 s; the rms here covers the whole run, and "
          "the table shows the same trend for every roughness.", ""]
    # roughness: sa_force without F_max is positively homogeneous (F(k x) = k F(x)) and the road scales with
    # sqrt(Gd): every trend is the same on every class
    L += ["### The unstated roughness", "",
          "`sa_force` without a force limit is positively homogeneous (doubling every state doubles its force), and "
          "the road of one seed scales with `sqrt(Gd(n0))`; so every ratio in the table is the same on every class. "
          "Checked by rerunning classes B and D:", "",
          "| class | rms vc at Ba/Bp = 0, 1, 2, 3, 4 relative to Ba = 0 | rms zcw relative to Ba = 0 | max Ba V1 at 4 Bp (N) |",
          "|---|---|---|---:|"]
    for cls in ("B", getattr(r, "iso_class", None) or "C", "D"):
        other = cfg.edited(lambda raw, cls=cls: raw["road"].update(iso_class=cls, gd_n0=None)) if hasattr(r, "iso_class") else cfg
        tt = t if cls == getattr(r, "iso_class", None) else second_paper_study(other)
        L.append(f"| {cls} | {', '.join(f'{v:.3f}' for v in tt['vc_rms'] / tt['vc_rms'].iloc[0])} | "
                 f"{', '.join(f'{v:.3f}' for v in tt['zcw_rms'] / tt['zcw_rms'].iloc[0])} | {tt['fa_max'].iloc[-1]:.0f} |")
    f_lim = 1500.0
    L += ["", f"With a force limit the law is no longer homogeneous, and the trends move with the roughness. Here the "
          f"damper force is clipped at `F_max` = {f_lim:g} N (a solenoid of that size; the paper states none):", "",
          "| class | rms vc relative to Ba = 0 | rms zcw relative to Ba = 0 | travel smallest at | largest F - Bp vcw in size at 4 Bp (N) |",
          "|---|---|---|---:|---:|"]
    for cls in ("B", "C", "D"):
        other = cfg.edited(lambda raw, cls=cls: raw["road"].update(iso_class=cls, gd_n0=None)) if hasattr(r, "iso_class") else cfg
        tt = second_paper_study(other, f_max=f_lim)
        L.append(f"| {cls} | {', '.join(f'{v:.3f}' for v in tt['vc_rms'] / tt['vc_rms'].iloc[0])} | "
                 f"{', '.join(f'{v:.3f}' for v in tt['zcw_rms'] / tt['zcw_rms'].iloc[0])} | "
                 f"Ba = {tt.loc[tt['zcw_rms'].idxmin(), 'Ba_ratio']:g} Bp | {tt['fa_max'].iloc[-1]:.0f} |")
    L += ["", "The clip takes away more of the controlled force on rougher roads, so the body-velocity gains shrink "
          "with roughness; the verdicts above stay (the body still gets smoother, travel is still smallest near 2 Bp). "
          "The last column is the damper force beyond its passive part, which the clip can turn against it.", "",
          f"![Body and wheel motion, Ba = 0..4 Bp]({rel(fig)})", ""]
    return L
