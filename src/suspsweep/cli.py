"""Command-line interface (thin: parse, call the library, print).

Exit codes: 0 ok, 1 environment or internal error, 2 bad input (one line naming the file, key or
value), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
"""
from __future__ import annotations

import math
import os
import signal
import sys
import time
from enum import Enum
from pathlib import Path
from typing import Optional

import typer

from . import __version__
from .errors import SuspsweepError, one_line
from .models import LINEAR_KINDS, MODEL_KINDS, REFERENCE_MODELS
from .storage import EnvironmentFailure, check_output, check_outputs


def load_config(*args, **kwargs):
    """:func:`suspsweep.config.load_config`, imported on first use: pydantic and the config models
    take about 0.3 s to import, which ``--help`` and ``--version`` do not need."""
    from .config import load_config as load

    return load(*args, **kwargs)


HELP = f"suspsweep {__version__}: conflict diagrams for passive, frequency-selective and semi-active quarter cars."
app = typer.Typer(no_args_is_help=True, help=HELP)

ModelKind = Enum("ModelKind", {k: k for k in MODEL_KINDS}, type=str)
ReferenceKind = Enum("ReferenceKind", {k: k for k in REFERENCE_MODELS if k != "passive"}, type=str)


class Method(str, Enum):
    rk4 = "rk4"
    exact = "exact"


def _version(value: bool) -> None:
    if value:
        typer.echo(f"suspsweep {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, metavar="",
                                       help="Print the version and exit.")) -> None:
    """Conflict diagrams for passive, frequency-selective and semi-active quarter cars."""


BAD_INPUT = (SuspsweepError,)  # exit 2; anything else is an internal error (exit 1)


def _flag(name: str, help: str, *short: str):
    return typer.Option(False, name, *short, help=help, metavar="")


def _force():
    return _flag("--force", "Replace existing output files.")


def _quiet():
    return _flag("--quiet", "No progress output.", "-q")


def _fail(message: str, code: int = 2) -> None:
    typer.echo(f"suspsweep: error: {one_line(message, 400)}", err=True)
    raise typer.Exit(code)


def _say(message: str, quiet: bool = False) -> None:
    if not quiet:
        typer.echo(message, err=True)


class Progress:
    """Progress of a long step on stderr: a rich bar on a terminal, a plain line every few seconds
    otherwise, nothing with ``quiet``."""

    def __init__(self, label: str, quiet: bool = False, every: float = 5.0, header: str | None = None):
        self.label, self.quiet, self.every, self.header = label, quiet, every, header
        self.bar = None
        self.done = 0
        self.total = 0
        self._last = 0.0
        self._t0 = time.monotonic()

    def __enter__(self):
        if not self.quiet and sys.stderr is not None and sys.stderr.isatty():  # None: started without one
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress as Bar, TextColumn, TimeRemainingColumn

            self.bar = Bar(TextColumn(self.label), BarColumn(), MofNCompleteColumn(), TextColumn("ETA"),
                           TimeRemainingColumn(), console=Console(stderr=True))
            self.bar.__enter__()
            self.task = self.bar.add_task(self.label, total=None)
        return self

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.__exit__(*exc)
        return False

    def __call__(self, done: int, total: int) -> None:
        first = self.total == 0
        self.done, self.total = done, total
        if self.quiet:
            return
        if first and self.header:
            (self.bar.console.print if self.bar is not None else lambda m: typer.echo(m, err=True))(self.header)
        if self.bar is not None:
            self.bar.update(self.task, completed=done, total=total)
            return
        now = time.monotonic()
        if first or done >= total or now - self._last >= self.every:
            self._last = now
            elapsed = now - self._t0
            rate = done / elapsed if elapsed > 0 and done else 0.0
            eta = f", ETA {(total - done) / rate:.0f} s" if rate and done < total else ""
            typer.echo(f"{self.label}: {done}/{total} ({done / max(total, 1):.0%}){eta}", err=True)


def _split_sets(sets: list[str]) -> tuple[list[str], dict[str, float], tuple[str, list[float]] | None]:
    """``--set`` items with a dot are config overrides, the others model parameters; one parameter
    may take several comma-separated values (one run each)."""
    overrides, params, sweep = [], {}, None
    for item in sets:
        if "=" not in item:
            _fail(f"--set {item!r}: expected KEY=VALUE")
        key, value = item.split("=", 1)
        if "." in key or "[" in key:
            overrides.append(item)
            continue
        try:
            values = [float(v) for v in value.split(",")]
        except ValueError:
            _fail(f"--set {key}: expected a number (or numbers separated by commas), got {value!r}")
        if len(values) > 1:
            if sweep is not None:
                _fail(f"--set {key}: only one parameter may take several values ({sweep[0]} does already)")
            sweep = (key.strip(), values)
        else:
            params[key.strip()] = values[0]
    return overrides, params, sweep


def _print_metrics(title: str, metrics: dict, params: dict) -> None:
    typer.echo(title)
    width = max(len(k) for k in list(metrics) + list(params))
    for k, v in params.items():
        typer.echo(f"  {k:<{width}}  {v:.6g}" if isinstance(v, float) else f"  {k:<{width}}  {v}")
    typer.echo("  " + "-" * (width + 14))
    for k, v in metrics.items():
        if isinstance(v, float):
            typer.echo(f"  {k:<{width}}  {v:.6g}" if math.isfinite(v) else f"  {k:<{width}}  {v}")
        else:
            typer.echo(f"  {k:<{width}}  {v}")


def _written(paths: dict) -> None:
    for what, p in paths.items():
        typer.echo(f"{what}: {p}")


@app.command()
def simulate(
    config: Path = typer.Argument(..., help="YAML config (vehicle, road, simulation); - reads standard input."),
    model: ModelKind = typer.Option("passive", "--model", help="Model kind."),
    set_: list[str] = typer.Option([], "--set", help="fc_low=0.8 (model parameter) or simulation.dt=0.0005 (config key)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Write the time series to this Parquet file."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Plot the time series (PNG/SVG/PDF)."),
    force: bool = _force(),
) -> None:
    """Simulate one point and print its metrics."""
    from .simulate import simulate_one

    kind = model.value
    try:
        check_outputs([out, plot], force)
        overrides, params, several = _split_sets(set_)
        cfg = load_config(config, overrides)
        from .simulate import build_road

        road = build_road(cfg)
        runs = [({}, None)] if several is None else [({several[0]: v}, f"{several[0]}={v:g}") for v in several[1]]
        results = [(simulate_one(cfg, kind, {**params, **extra}, record=out is not None or plot is not None, road=road),
                    label) for extra, label in runs]
    except BAD_INPUT as exc:
        _fail(str(exc))
    where = f"{kind} on {cfg.road.kind} road, {cfg.simulation.duration:g} s (after {cfg.simulation.t_settle:g} s settling)"
    for result, label in results:
        _print_metrics(f"{where}{', ' + label if label else ''}:", result.metrics, result.params)
    if out is not None:
        from .simulate import write_timeseries

        write_timeseries(cfg, results, out)
        typer.echo(f"time series: {out}")
    if plot is not None:
        from .plots import plot_timeseries
        from .simulate import stacked_timeseries

        title = f"{kind}: " + ", ".join(f"{k}={v:g}" for k, v in results[0][0].params.items()
                                        if several is None or k != several[0])
        plot_timeseries(stacked_timeseries(results), plot, title=title,
                        layout="motion" if several is not None else "ride")
        typer.echo(f"plot: {plot}")


def _resume_command(config: Path, out: Optional[Path], sets: list[str]) -> str:
    parts = ["suspsweep", "run", str(config), "--resume"]
    if out is not None:
        parts += ["--out", str(out)]
    for s in sets:
        parts += ["--set", s]
    import shlex

    return " ".join(shlex.quote(p) for p in parts)


@app.command()
def run(
    config: Path = typer.Argument(..., help="YAML sweep config; - reads standard input."),
    out: Optional[Path] = typer.Option(None, "--out", help="Results Parquet (default: the config's output)."),
    jobs: Optional[int] = typer.Option(None, "--jobs", min=1, help="Parallel workers (default: execution.jobs or all cores)."),
    resume: bool = _flag("--resume", "Continue an interrupted run: compute only the missing points."),
    force: bool = _force(),
    set_: list[str] = typer.Option([], "--set", help="Override any config key: simulation.dt=0.0005."),
    method: Optional[Method] = typer.Option(None, "--method", help="Overrides simulation.method."),
    quiet: bool = _quiet(),
) -> None:
    """Run every point of a sweep and write one results Parquet file."""
    from .sweep import kept_points, parts_dir, run_sweep_detailed, sweep_size

    overrides = list(set_) + ([f"simulation.method={method.value}"] if method else [])
    try:
        cfg = load_config(config, overrides)
        target = out if out is not None else (cfg.resolve_path(cfg.output) if cfg.output else None)
        if target is None:
            _fail(f"{config}: output: no output path; give --out or set output in the config")
        check_output(target, force or resume)
        from .config import scenarios_of

        n_scen = len(scenarios_of(cfg))
        size = {k: v * max(n_scen, 1) for k, v in sweep_size(cfg).items()}
        n_jobs = jobs or cfg.execution.jobs or os.cpu_count()
        # said once the sweep is set up (checked, output locked), before the first chunk
        header = (f"sweep: {size['total']} points (" + ", ".join(f"{k} {v}" for k, v in size.items() if k != "total")
                  + (f"; {n_scen} scenarios" if n_scen else "")
                  + f"), {cfg.simulation.method}, {n_jobs} job{'s' if n_jobs != 1 else ''} -> {target}")
        progress = Progress("sweep", quiet, header=header)
        try:
            with progress:
                res = run_sweep_detailed(cfg, out=target, jobs=jobs, resume=resume, force=force, progress=progress,
                                         log=lambda message: _say(f"suspsweep: {message}", quiet))
        except KeyboardInterrupt as exc:
            code = 143 if isinstance(exc, Terminated) else 130
            pdir = parts_dir(Path(target))
            kept = kept_points(pdir)
            typer.echo(f"suspsweep: {'terminated' if code == 143 else 'interrupted'}: {kept} of {size['total']} points "
                       f"are kept in {pdir}; continue with: {_resume_command(config, out, overrides)}", err=True)
            raise typer.Exit(code) from None
    except BAD_INPUT as exc:  # SweepError is a ValueError
        _fail(str(exc))
    except EnvironmentFailure as exc:
        _fail(str(exc), code=1)
    counts = res.status_counts()
    typer.echo(f"{size['total']} points ({', '.join(f'{k}: {v}' for k, v in size.items() if k != 'total')}) "
               f"in {res.seconds:.1f} s (" + ", ".join(f"{k} {v:.2f}" for k, v in res.phases.items())
               + f" s); computed {res.computed}, reused {res.reused}; "
               + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    typer.echo(f"results: {res.path}")


@app.command()
def validate(config: Path = typer.Argument(..., help="YAML sweep config; - reads standard input."),
             set_: list[str] = typer.Option([], "--set", help="Override any config key.")) -> None:
    """Check a config without running it (the checks of `run`: every point's step size, the road
    file); print the size of the sweep."""
    from .config import scenarios_of
    from .points import preflight, sweep_size

    try:
        cfg = load_config(config, set_)
        scen = scenarios_of(cfg)
        configs = [s.config for s in scen] or [cfg]
        size = sweep_size(cfg)
        unstable = sum(int((~preflight(c).stable).sum()) for c in configs)
    except BAD_INPUT as exc:
        _fail(str(exc))
    steps = int(round(cfg.simulation.duration / cfg.simulation.dt))
    per = ", ".join(f"{k} {v}" for k, v in size.items() if k != "total")
    head = (f"{len(scen)} scenarios x {size['total']} points = {len(scen) * size['total']} points ({per} per scenario)"
            if scen else f"{size['total']} points ({per})")
    typer.echo(f"{config}: ok: {head}; {cfg.simulation.method}, {steps} steps of {cfg.simulation.dt:g} s per point; "
               f"road {cfg.road.kind}" + (f"; {unstable} unstable points (not simulated)" if unstable else ""))


def _group_label(by: list[str], scenarios: dict | None = None):
    """``key -> "type2, vehicle.mc=400"`` for groups of a groupby over ``by`` (the model bare; a
    scenario by its assignments when ``scenarios`` maps ids to them)."""
    def one(b, v) -> str:
        if b == "model":
            return str(v)
        if b == "scenario_id" and scenarios and int(v) in scenarios:
            return ", ".join(f"{k.split('.')[-1]}={w:g}" if isinstance(w, float) else f"{k.split('.')[-1]}={w}"
                             for k, w in scenarios[int(v)].items())
        return f"{b}={v:g}" if isinstance(v, float) else f"{b}={v}"

    def label(key) -> str:
        key = key if isinstance(key, tuple) else (key,)
        return ", ".join(one(b, v) for b, v in zip(by, key))
    return label


def _default_png(src: Path, suffix: str) -> Path:
    return src.with_name(f"{src.stem}_{suffix}.png")


def _infeasible_ends(fronts, by_cols: list[str], x: str, y: str) -> list[str]:
    """A note for each front end (comfort- or safety-optimal) that fails ``safety_ok`` or ``travel_ok``."""
    from .pareto import front_extremes

    notes = []
    label = _group_label(by_cols)
    for key, g in fronts.groupby(by_cols if len(by_cols) > 1 else by_cols[0], sort=False):
        for end, row in zip(("comfort-optimal", "safety-optimal"), front_extremes(g, x, y)):
            failed = [c for c in ("safety_ok", "travel_ok") if not bool(row[c])]
            if failed:
                notes.append(f"note: {label(key)}: the {end} end fails {' and '.join(failed)} ({x}={row[x]:.4g}, "
                             f"{y}={row[y]:.4g}); --feasible-only leaves the infeasible points out")
    return notes


@app.command()
def pareto(
    results: Path = typer.Argument(..., help="Results Parquet of a sweep."),
    x: str = typer.Option("fdyn_rms", "--x", help="First objective (minimised)."),
    y: str = typer.Option("zc_iso_rms", "--y", help="Second objective (minimised)."),
    by: Optional[str] = typer.Option(None, "--by", help="One front per value of these columns, comma-separated "
                                     "(default: model, and scenario_id for a scenario sweep)."),
    objective: list[str] = typer.Option([], "--objective", help="Further objectives, e.g. zcw_rms."),
    feasible_only: bool = _flag("--feasible-only", "Drop points failing safety_ok or travel_ok."),
    out: Optional[Path] = typer.Option(None, "--out", help="Write the front points to this Parquet file."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Plot the fronts (PNG/SVG/PDF)."),
    force: bool = _force(),
) -> None:
    """Pareto fronts per model; prints comfort- and safety-optimal points and gains vs standard."""
    from .postprocess import format_summary, load_results, make_fronts, optimal_settings, summary_table, write_fronts

    from .pareto import by_columns, front_extremes

    try:
        check_outputs([out, plot], force)
        if by is not None and not by_columns(by):
            _fail(f"--by {by!r}: give one or more column names, comma-separated")
        df, meta = load_results(results)
        by_cols = by_columns(by) if by is not None else ["model"] + (["scenario_id"] if "scenario_id" in df.columns else [])
        fronts, fmeta = make_fronts(df, meta, results, x=x, y=y, extra=objective, by=by_cols,
                                    feasible_only=feasible_only)
    except BAD_INPUT as exc:
        _fail(str(exc))
    if fronts.empty:
        _fail(f"{results}: no {'feasible ' if feasible_only else ''}ok points to build a front from")
    groups = fronts.groupby(by_cols if len(by_cols) > 1 else by_cols[0], sort=False)
    typer.echo(f"{len(fronts)} front points of {len(df)} ({', '.join(f'{_group_label(by_cols)(k)}: {len(g)}' for k, g in groups)})")
    if by_cols == ["model"]:
        typer.echo(format_summary(summary_table(fronts, x, y), optimal_settings(fronts, x, y), x, y))
    else:
        from .models import params_of_row

        for key, g in groups:
            c, s_ = front_extremes(g, x, y)
            name = ", ".join(f"{b}={v}" for b, v in zip(by_cols, key if isinstance(key, tuple) else (key,)))
            fmt = lambda r: ", ".join(f"{k}={v:g}" for k, v in params_of_row(r).items()) if "model" in r else ""
            typer.echo(f"{name}: comfort-optimal {y}={c[y]:.4g} at {x}={c[x]:.4g} ({fmt(c)}); "
                       f"safety-optimal {x}={s_[x]:.4g} at {y}={s_[y]:.4g} ({fmt(s_)})")
    if not feasible_only and {"safety_ok", "travel_ok"} <= set(fronts.columns):
        for line in _infeasible_ends(fronts, by_cols, x, y):
            typer.echo(line)
    by = by_cols
    from .pareto import front_hypervolumes

    objectives = [x, y] + [c for c in objective if c not in (x, y)]
    ref, hvs = front_hypervolumes(fronts, objectives, by)
    typer.echo(f"hypervolume (reference {', '.join(f'{o}={r:.4g}' for o, r in zip(objectives, ref))}): "
               + ", ".join(f"{k} {v:.6g}" for k, v in hvs.items()))
    if out is not None:
        write_fronts(fronts, fmeta, out)
        typer.echo(f"fronts: {out}")
    if plot is not None:
        from .plots import plot_fronts, road_caption

        label = _group_label(by, {int(e["scenario_id"]): e.get("assignments", {}) for e in meta.get("scenarios", [])})
        key = by if len(by) > 1 else by[0]
        groups = {label(k): g for k, g in fronts.groupby(key, sort=False)}
        pts = {label(k): g for k, g in df.groupby(key, sort=False)} if by == ["model"] else None
        plot_fronts(groups, plot, pts, x=x, y=y, caption=road_caption(meta))
        typer.echo(f"plot: {plot}")


@app.command()
def refine(
    results: Path = typer.Argument(..., help="Results Parquet of a sweep (`suspsweep run`)."),
    out: Path = typer.Option(..., "--out", help="Refined results Parquet (the source rows plus the new ones, with a level column)."),
    levels: int = typer.Option(2, "--levels", help="Refinement levels, 1 to 16 (each bisects the grid around the front)."),
    budget: Optional[int] = typer.Option(None, "--budget", help="Most new points in all, shared by the models "
                                         "(nearest to a front first)."),
    x: str = typer.Option("fdyn_rms", "--x", help="First objective (minimised)."),
    y: str = typer.Option("zc_iso_rms", "--y", help="Second objective (minimised)."),
    objective: list[str] = typer.Option([], "--objective", help="Further objectives, e.g. zcw_rms."),
    tol: float = typer.Option(1e-4, "--tol", help="Stop a model once its front's hypervolume changes by less "
                              "(relative, 0 to below 1)."),
    extend: bool = _flag("--extend", "Move grid bounds that a front end lies on outward, one grid step at a time."),
    feasible_only: bool = _flag("--feasible-only", "Refine (and extend) the front of the points that pass safety_ok "
                                "and travel_ok only."),
    jobs: Optional[int] = typer.Option(None, "--jobs", min=1, help="Parallel workers (default: execution.jobs or all cores)."),
    resume: bool = _flag("--resume", "Continue an interrupted refinement: reuse its finished levels."),
    force: bool = _force(),
    quiet: bool = _quiet(),
) -> None:
    """Put new points where the Pareto front is: refine each model's grid around its front."""
    from .refine import refine as refine_results

    objectives = [x, y] + [c for c in objective if c not in (x, y)]
    try:
        check_output(out, force or resume)
        with Progress("refine", quiet, header=f"refine: {results} -> {out}, {levels} levels") as progress:
            res = refine_results(results, objectives=objectives, levels=levels, budget=budget, tol=tol, extend=extend,
                                 jobs=jobs, out=out, resume=resume, force=force, progress=progress,
                                 log=lambda message: _say(f"refine: {message}", quiet), feasible_only=feasible_only)
    except BAD_INPUT as exc:
        _fail(str(exc))
    except EnvironmentFailure as exc:
        _fail(str(exc), code=1)
    for line in res.reports:
        typer.echo(line)
    for kind, hist in res.models.items():
        steps = "; ".join(f"level {h['level']}: {h['points']} points, front {h['front']}, hypervolume {h['hypervolume']:.6g}"
                          for h in hist)
        typer.echo(f"{kind}: {steps}")
    typer.echo(f"{res.simulated} new points simulated in {res.seconds:.1f} s")
    typer.echo(f"results: {out}")


@app.command()
def robust(
    results: Path = typer.Argument(..., help="Results Parquet of a scenario sweep."),
    model: ReferenceKind = typer.Option("type2", "--model", help="Model whose settings to rank."),
    x: str = typer.Option("fdyn_rms", "--x", help="Safety objective (minimised)."),
    y: str = typer.Option("zc_iso_rms", "--y", help="Comfort objective (minimised)."),
    feasible_only: bool = _flag("--feasible-only", "Only settings that pass safety_ok and travel_ok everywhere; "
                                "a scenario without a feasible point is skipped."),
    top: int = typer.Option(5, "--top", min=1, help="How many of the most robust settings to print."),
    out: Optional[Path] = typer.Option(None, "--out", help="Every setting's regrets as Parquet (or .csv)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Regret against the settings (PNG/SVG/PDF)."),
    force: bool = _force(),
) -> None:
    """Robust settings: each setting's worst regret over the scenarios (additive epsilon indicator
    against each scenario's front, in units of that front's ranges: docs/sweep.md)."""
    from .postprocess import load_results
    from .robust import own_optimum_regrets, regret_table

    kind = model.value
    try:
        check_outputs([out, plot], force)
        df, meta = load_results(results)
        table = regret_table(df, kind, x, y, feasible_only, log=lambda message: _say(f"robust: {message}"))
        own = own_optimum_regrets(df, table, kind, x, y)
    except BAD_INPUT as exc:
        _fail(str(exc))
    labels = {int(e["scenario_id"]): ", ".join(f"{k}={v}" for k, v in e.get("assignments", {}).items())
              for e in meta.get("scenarios", [])}
    params = [c for c in table.columns if not c.startswith("regret_") and c not in ("worst_regret", "worst_scenario")]
    typer.echo(f"{kind}: {len(table)} settings in {len(labels) or df['scenario_id'].nunique()} scenarios; "
               f"most robust (worst regret: what a setting gives away in {x} or {y} to the best of a scenario's "
               "front, in units of that front's range):")
    for _, r in table.head(top).iterrows():
        typer.echo(f"  {', '.join(f'{p}={r[p]:g}' for p in params)}: worst regret {r['worst_regret']:.3f} "
                   f"(scenario {int(r['worst_scenario'])}: {labels.get(int(r['worst_scenario']), '')})")
    typer.echo("each scenario's own optimum elsewhere:")
    for _, r in own.iterrows():
        typer.echo(f"  scenario {int(r['scenario_id'])} {r['end']}-optimal ({', '.join(f'{p}={r[p]:g}' for p in params)}): "
                   f"worst regret elsewhere {r['worst_regret_elsewhere']:.3f} (scenario {int(r['in_scenario'])})")
    if out is not None:
        from .storage import provenance_stamp, write_csv_atomic, write_parquet_atomic

        prov = {**provenance_stamp("robust"), "results": str(results), "model": kind, "objectives": [x, y],
                "regret": "additive epsilon indicator against each scenario's front, in units of its ranges",
                "feasible_only": feasible_only, "scenarios": meta.get("scenarios")}
        if out.suffix.lower() == ".csv":
            write_csv_atomic(table, out, prov)
        else:
            write_parquet_atomic(table, out, prov)
        typer.echo(f"regrets: {out}")
    if plot is not None:
        from .plots import plot_regret, road_caption

        plot_regret(table, plot, kind, labels, road_caption(meta))
        typer.echo(f"plot: {plot}")


plot_app = typer.Typer(no_args_is_help=True, help="Carpet plots, front comparisons, frequency responses, time series.")
app.add_typer(plot_app, name="plot")


@plot_app.command("carpet")
def plot_carpet_cmd(
    results: Path = typer.Argument(..., help="Results Parquet of a sweep."),
    model: ReferenceKind = typer.Option("type1", "--model", help="Model whose conflict diagram to draw."),
    out: Optional[Path] = typer.Option(None, "--out", help="Image file (default: next to the results)."),
    scenario: Optional[int] = typer.Option(None, "--scenario", help="Scenario id of a scenario sweep."),
    force: bool = _force(),
) -> None:
    """Conflict diagram of one model (first paper, Fig. 4 upper)."""
    from .pareto import pareto_fronts
    from .plots import plot_carpet, road_caption
    from .postprocess import load_results, require_columns, select_scenario

    kind = model.value
    target = out or _default_png(results, f"carpet_{kind}")
    try:
        check_output(target, force)
        df, meta = select_scenario(*load_results(results), scenario, results)
        require_columns(df, results, ["fc", "Dc"] if kind == "standard" else ["fc_low", "Dc_low", "Dc_high"],
                        numeric=True, rows=df["model"] == kind)
        front = pareto_fronts(df[df["model"] == kind])
        path = plot_carpet(df, kind, target, front, caption=road_caption(meta))
    except BAD_INPUT as exc:
        _fail(str(exc))
    typer.echo(f"plot: {path}")


@plot_app.command("fronts")
def plot_fronts_cmd(
    results: list[Path] = typer.Argument(..., help="One or more results Parquet files."),
    model: list[str] = typer.Option([], "--model", help="Models to show (default: all)."),
    by: Optional[str] = typer.Option(None, "--by", help="One front per value of this column within each model, "
                                     "e.g. vehicle.mc of a scenario sweep (default: scenario_id if present)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Image file (default: next to the first results)."),
    force: bool = _force(),
) -> None:
    """Fronts of several models, files or scenarios overlaid (first paper, Fig. 4 lower)."""
    from .pareto import pareto_fronts
    from .plots import plot_fronts, road_caption
    from .postprocess import load_results

    fronts, points = {}, {}
    target = out or _default_png(results[0], "fronts")
    caption = ""
    try:
        check_output(target, force)
        for r in results:
            df, meta = load_results(r)
            caption = caption or road_caption(meta)
            split = by or ("scenario_id" if "scenario_id" in df.columns else None)
            if split is not None and split not in df.columns:
                _fail(f"{r}: no column {split!r} to split the fronts by")
            for kind, g in df.groupby("model", sort=False):
                if model and kind not in model:
                    continue
                label = kind if len(results) == 1 else f"{kind} ({r.stem})"
                if split is None:
                    fronts[label] = pareto_fronts(g)
                    points[label] = g
                    continue
                for value, h in g.groupby(split, sort=True):  # per scenario: no thin per-frequency lines
                    shown = f"{value:g}" if isinstance(value, float) else str(value)
                    fronts[f"{label}, {split} = {shown}"] = pareto_fronts(h, by=None if split == "model" else "model")
        if not fronts:
            _fail(f"{results[0]}: none of the models {', '.join(model)} in the results")
        path = plot_fronts(fronts, target, points, caption=caption)
    except BAD_INPUT as exc:
        _fail(str(exc))
    typer.echo(f"plot: {path}")


@plot_app.command("freqresp")
def plot_freqresp_cmd(
    config: Path = typer.Argument(..., help="YAML config (its vehicle and models)."),
    results: Optional[Path] = typer.Option(None, "--results", help="Take q=0 / q=2 settings from this sweep's fronts."),
    set_: list[str] = typer.Option([], "--set", help="MODEL.PARAM=VALUE, e.g. type2.fc_low=0.8 (one setting per model)."),
    f_max: float = typer.Option(30.0, "--f-max", help="Upper frequency [Hz]."),
    out: Optional[Path] = typer.Option(None, "--out", help="Image file."),
    scenario: Optional[int] = typer.Option(None, "--scenario", help="Scenario id of a scenario sweep (its vehicle)."),
    force: bool = _force(),
) -> None:
    """|H zg->zc''| and |H zg->Fdyn| (first paper, Fig. 5)."""
    from .models import resolve_params
    from .pareto import pareto_fronts
    from .plots import plot_freqresp
    from .postprocess import freqresp_curves, load_results, optimal_settings

    target = out or _default_png(config, "freqresp")
    try:
        check_output(target, force)
        cfg = load_config(config)
        if scenario is not None:
            from .config import scenarios_of

            scen = scenarios_of(cfg)
            if not 0 <= scenario < len(scen):
                _fail(f"{config}: no scenario {scenario} (it has {len(scen)})")
            cfg = scen[scenario].config
        vehicle = cfg.vehicle_obj
        settings: dict[str, dict] = {}
        if results is not None:
            from .postprocess import select_scenario

            df, _ = select_scenario(*load_results(results), scenario, results)
            lin = df[df["model"].isin(LINEAR_KINDS)]
            if not (lin["status"] == "ok").any():
                _fail(f"{results}: no ok points of a linear model ({', '.join(LINEAR_KINDS)}) to take the "
                      "q=0 / q=2 settings from")
            settings = {m: {k: v for k, v in s.items() if k in ("comfort", "safety")}
                        for m, s in optimal_settings(pareto_fronts(lin)).items()}
        manual: dict[str, dict] = {}
        for item in set_:
            key, _, value = item.partition("=")
            mdl, _, param = key.partition(".")
            if not param or not value:
                _fail(f"--set {item!r}: expected MODEL.PARAM=VALUE")
            manual.setdefault(mdl, {})[param] = float(value)
        for mdl, params in manual.items():
            if mdl not in LINEAR_KINDS:
                _fail(f"--set {mdl}: frequency responses need a linear model ({', '.join(LINEAR_KINDS)})")
            settings[mdl] = {"comfort": resolve_params(vehicle, mdl, params)}
        if not settings:
            settings = {m.kind: {"comfort": resolve_params(vehicle, m.kind, {})}
                        for m in cfg.models if m.kind in LINEAR_KINDS}
        path = plot_freqresp(freqresp_curves(vehicle, settings, f_max), target, f_max,
                             None if results is not None else "Frequency responses")
    except BAD_INPUT as exc:
        _fail(str(exc))
    typer.echo(f"plot: {path}")


class Layout(str, Enum):
    ride = "ride"
    motion = "motion"


@plot_app.command("timeseries")
def plot_timeseries_cmd(
    timeseries: list[Path] = typer.Argument(..., help="Time-series Parquet files from `suspsweep simulate --out`."),
    window: float = typer.Option(10.0, "--window", help="Show the last WINDOW seconds."),
    layout: Optional[Layout] = typer.Option(None, "--layout", help="ride: zc'', Fdyn, zcw; motion: body and wheel "
                                            "position and velocity (second paper, Fig. S-4). Default: motion for "
                                            "several runs."),
    out: Optional[Path] = typer.Option(None, "--out", help="Image file."),
    force: bool = _force(),
) -> None:
    """A simulated point over time; several runs (one file with runs, or several files) overlaid."""
    import pandas as pd

    from .plots import plot_timeseries
    from .postprocess import load_timeseries

    target = out or _default_png(timeseries[0], "plot")
    frames = []
    try:
        check_output(target, force)
        for path in timeseries:
            ts, meta = load_timeseries(path)
            if "run" not in ts.columns:
                ts = ts.assign(run=path.stem if len(timeseries) > 1 else "")
            elif len(timeseries) > 1:
                ts = ts.assign(run=path.stem + ": " + ts["run"].astype(str))
            frames.append(ts)
    except BAD_INPUT as exc:
        _fail(str(exc))
    ts = pd.concat(frames, ignore_index=True)
    several = ts["run"].nunique() > 1
    title = f"{meta.get('model', '')}: " + ", ".join(f"{k}={v:g}" for k, v in meta.get("params", {}).items()
                                                     if not several or k not in str(ts["run"].iloc[0]))
    path = plot_timeseries(ts, target, title=title, window=window,
                           layout=(layout.value if layout else ("motion" if several else "ride")))
    typer.echo(f"plot: {path}")


@app.command()
def report(
    config: Path = typer.Argument(..., help="YAML sweep config (e.g. configs/paper_fig4.yaml)."),
    out: Path = typer.Option(Path("docs/reproduction.md"), "--out", help="Markdown report to write."),
    figures: Optional[Path] = typer.Option(None, "--figures", help="Folder for the figures (default: <out dir>/figures)."),
    jobs: Optional[int] = typer.Option(None, "--jobs", min=1, help="Parallel workers for the sweep (threads, or processes per execution.backend)."),
    results: Optional[Path] = typer.Option(None, "--results", help="Use these results (e.g. refined ones) instead of "
                                           "running the config's sweep."),
    no_sensitivity: bool = _flag("--no-sensitivity", "Skip the sensitivity study."),
    closed_loop: Optional[Path] = typer.Option(None, "--closed-loop", help="Closed-loop config for the Table 1 section."),
    second_paper: Optional[Path] = typer.Option(None, "--second-paper", help="Semi-active config for the second paper's "
                                                "section (e.g. configs/whitlock_semiactive.yaml)."),
    force: bool = _force(),
    quiet: bool = _quiet(),
) -> None:
    """Reproduction report: the paper's claims next to this tool's numbers, figures, sensitivity."""
    from .report import build_report

    try:
        check_output(out, force)
        cfg = load_config(config)
        cl_cfg = load_config(closed_loop) if closed_loop is not None else None
        sp_cfg = load_config(second_paper) if second_paper is not None else None
        given = None
        if results is not None:
            from .postprocess import load_results

            given = load_results(results)[0]
        t0 = time.monotonic()
        path = build_report(cfg, out, figures or out.parent / "figures", jobs=jobs, sensitivity=not no_sensitivity,
                            closed_loop=cl_cfg, second_paper=sp_cfg, results=given,
                            progress=lambda msg: _say(f"report: {msg} ({time.monotonic() - t0:.0f} s)", quiet))
    except BAD_INPUT as exc:
        _fail(str(exc))
    typer.echo(f"report: {path}")


@app.command()
def adapt(
    fronts: Path = typer.Argument(..., help="Fronts Parquet from `suspsweep pareto --out`."),
    model: ReferenceKind = typer.Option("type2", "--model", help="Reference model to schedule."),
    results: Optional[Path] = typer.Option(None, "--results", help="The sweep results (default: the fronts' source)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Maps as JSON (with provenance)."),
    table: Optional[Path] = typer.Option(None, "--table", help="Maps on a q grid as CSV."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Plot of the parameters against q."),
    scenario: Optional[int] = typer.Option(None, "--scenario", help="Scenario id of a scenario sweep."),
    force: bool = _force(),
) -> None:
    """Fit the qfdyn / qsusp adaptation maps of a model from its Pareto front."""
    from .adapt import qfdyn_map
    from .postprocess import adaptation_maps, load_results
    from .storage import write_csv_atomic

    kind = model.value
    try:
        check_outputs([out, table, plot], force)
        maps, losses, method = adaptation_maps(fronts, kind, results, scenario)
    except BAD_INPUT as exc:  # AdaptError is a ValueError
        _fail(str(exc))
    typer.echo(f"{kind}: comfort-optimal (q=0) {maps.comfort}, safety-optimal (q=2) {maps.safety}")
    tab = maps.table(9)
    typer.echo(tab.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    typer.echo(f"schedule vs front (re-simulated by {method} at 11 q): distance to the front max "
               f"{losses['front_distance'].max():.2%}; comfort loss at equal fdyn_rms max {losses['comfort_loss'].max():+.2%}; "
               f"safety loss at equal zc_iso_rms max {losses['safety_loss'].max():+.2%}")
    if out is not None:
        maps.save(out)
        typer.echo(f"maps: {out}")
    if table is not None:
        write_csv_atomic(maps.table(41), table, {**maps.provenance, "kind": "maps_table"})
        typer.echo(f"table: {table}")
    if plot is not None:
        from .plots import plot_maps

        fr, _ = load_results(fronts, kinds=("fronts",), what="fronts")
        if scenario is not None and "scenario_id" in fr.columns:
            fr = fr[fr["scenario_id"] == scenario]
        plot_maps(maps, plot, qfdyn_map(fr, kind)[1])
        typer.echo(f"plot: {plot}")


@app.command("compare")
def compare_cmd(
    config: Path = typer.Argument(..., help="Closed-loop config (e.g. configs/table1_country_road.yaml)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output prefix for .md, .csv and _fig6.png (default: compare.output)."),
    set_: list[str] = typer.Option([], "--set", help="Override any config key: hybrid.damper.band_scale=2."),
    force: bool = _force(),
    quiet: bool = _quiet(),
) -> None:
    """Passive, standard, Type 1, Type 2 (and semi-active laws) in the closed loop: the paper's Table 1."""
    from .compare import compare, format_markdown, output_paths, table1, write_outputs

    try:
        cfg = load_config(config, set_)
        prefix = out if out is not None else (cfg.resolve_path(cfg.compare.output) if cfg.compare.output else None)
        if prefix is None:
            _fail(f"{config}: compare.output: no output prefix; give --out or set compare.output")
        check_outputs(output_paths(prefix).values(), force)
        progress = Progress("closed loop", quiet)
        with progress:
            long, runs = compare(cfg, progress=progress, log=lambda m: _say(f"compare: {m}", quiet))
    except BAD_INPUT as exc:
        _fail(str(exc))
    for v in sorted(long["speed_kmh"].unique()):
        typer.echo(format_markdown(table1(long, v), f"v_veh = {v:g} km/h"))
    _written(write_outputs(cfg, long, runs, prefix))


@app.command()
def info(
    file: Path = typer.Argument(..., help="A file suspsweep wrote: results, fronts, time series (Parquet), maps (JSON), "
                                "tables (CSV, Markdown); or a YAML config (what `run` would compute)."),
    as_json: bool = _flag("--json", "Print the summary and provenance as JSON."),
    config: bool = _flag("--config", "Print the YAML config that reproduces the file."),
) -> None:
    """What a file is, how many points of which model and status it holds, and where it came from."""
    import json

    from .postprocess import describe_file, reproducing_config

    try:
        if file.suffix.lower() in (".yaml", ".yml"):
            if config:
                _fail(f"{file}: is a config already; --config prints the config of a file suspsweep wrote")
            from .postprocess import describe_config

            summary = describe_config(file)
        else:
            summary = describe_file(file)
        if config:
            import yaml

            typer.echo(yaml.safe_dump(reproducing_config(summary), sort_keys=False), nl=False)
            return
    except BAD_INPUT as exc:
        _fail(str(exc))
    if as_json:
        typer.echo(json.dumps(summary, indent=2, default=str))
        return
    prov = summary.get("provenance", {})
    name = summary.get("name") or summary["kind"].replace("_", " ")
    what = "points" if summary["kind"] == "config" else "rows"
    typer.echo(f"{file}: {name.removeprefix('a ').removeprefix('an ')}, {summary.get('rows', '-')} {what}")
    if summary["kind"] == "config":
        _info_config(summary)
        return
    for model, counts in summary.get("models", {}).items():
        typer.echo(f"  {model}: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    if summary.get("columns"):
        typer.echo("  columns: " + ", ".join(summary["columns"]))
    if summary.get("knots"):
        typer.echo(f"  model: {summary.get('model')}; knots per parameter: "
                   + ", ".join(f"{k} {v}" for k, v in summary["knots"].items()))
    if summary["kind"] == "timeseries":
        runs = summary.get("runs", [])
        typer.echo(f"  model: {summary.get('model')}, {len(runs)} run{'s' if len(runs) != 1 else ''}"
                   + (f", {summary['duration_s']:g} s each" if "duration_s" in summary else ""))
        for r in runs:
            shown = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in r["params"].items())
            typer.echo(f"    {r['run'] + ': ' if r['run'] else ''}{shown or 'passive values'}")
    for key in ("version", "fingerprint", "seed", "source"):
        if prov.get(key) is not None:
            typer.echo(f"  {key}: {prov[key]}")
    if prov.get("versions"):
        typer.echo("  versions: " + ", ".join(f"{k} {v}" for k, v in prov["versions"].items()))
    if prov.get("scenarios"):
        keys = list(prov["scenarios"][0].get("assignments", {}))
        typer.echo(f"  scenarios: {len(prov['scenarios'])} over {', '.join(keys)} (road below: scenario 0's)")
        _info_scenarios(prov["scenarios"])
    if prov.get("refine"):
        ref = prov["refine"]
        typer.echo(f"  refined from: {ref['source']['path']} ({', '.join(f'{k} {len(v) - 1} levels' for k, v in ref['models'].items())})")
    if prov.get("road"):
        road = {k: v for k, v in prov["road"].items() if k != "units"}
        units = prov["road"].get("units", {})
        typer.echo("  road: " + ", ".join(f"{k} {v:.6g}{' ' + units[k] if k in units else ''}" if isinstance(v, float)
                                           else f"{k} {v}" for k, v in road.items()))
    cfg = prov.get("config") or {}
    if cfg.get("simulation"):
        sim = cfg["simulation"]
        typer.echo(f"  simulation: {sim.get('method')}, dt {sim.get('dt')} s, {sim.get('duration')} s "
                   f"(t_settle {sim.get('t_settle')} s)")


def _info_scenarios(scenarios: list[dict], most: int = 50) -> None:
    """One line per scenario: its id and values (the first ``most``)."""
    for e in scenarios[:most]:
        values = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                           for k, v in (e.get("assignments") or {}).items())
        typer.echo(f"    {e.get('scenario_id')}: {values}")
    if len(scenarios) > most:
        typer.echo(f"    ... and {len(scenarios) - most} more (--json lists them all)")


def _info_config(summary: dict) -> None:
    """`info CONFIG.yaml`: what `run` would compute."""
    per = ", ".join(f"{k} {v}" for k, v in summary["points_per_model"].items())
    scen = summary["scenarios"]
    typer.echo(f"  points: {per}" + (f" per scenario, {len(scen)} scenarios" if scen else ""))
    steps = f", {summary['steps']} steps of {summary['dt']:g} s" if summary["steps"] else ""
    typer.echo(f"  simulation: {summary['method']}{steps} per point; road {summary['road']}")
    if scen:
        typer.echo(f"  scenarios: {len(scen)} over {', '.join(scen[0]['assignments'])}")
        _info_scenarios(scen)
    typer.echo(f"  output: {summary['output'] or '(none: give --out to run)'}")


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C (finished parts are kept) but with exit code 143."""


def _on_sigterm(signum, frame):
    raise Terminated()


def main() -> None:
    signal.signal(signal.SIGTERM, _on_sigterm)
    debug = "--debug" in sys.argv
    if debug:
        sys.argv.remove("--debug")
    def kind_of(exc, name: str) -> bool:
        # click's exception classes, whether typer uses click itself or a copy of it
        return any(c.__name__ == name for c in type(exc).__mro__)

    try:
        code = app(standalone_mode=False)
    except SystemExit:
        raise
    except (KeyboardInterrupt, Exception) as exc:
        if kind_of(exc, "NoArgsIsHelpError"):
            exc.show()
            sys.exit(exc.exit_code)
        if kind_of(exc, "UsageError"):
            ctx = getattr(exc, "ctx", None)
            where = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
            typer.echo(f"suspsweep: error: {one_line(exc.format_message())}{where}", err=True)
            sys.exit(2)
        if kind_of(exc, "ClickException"):
            typer.echo(f"suspsweep: error: {one_line(exc.format_message())}", err=True)
            sys.exit(exc.exit_code)
        if isinstance(exc, KeyboardInterrupt) or kind_of(exc, "Abort"):
            terminated = isinstance(exc, Terminated) or isinstance(exc.__cause__ or exc.__context__, Terminated)
            typer.echo(f"suspsweep: {'terminated' if terminated else 'interrupted'}", err=True)
            sys.exit(143 if terminated else 130)
        _internal(exc, debug)
    sys.exit(code if isinstance(code, int) else 0)


def _internal(exc: BaseException, debug: bool) -> None:
    """Environment failures (exit 1, the OS's reason and the file) and internal errors (exit 1)."""
    try:
        raise exc
    except EnvironmentFailure as exc:
        typer.echo(f"suspsweep: error: {one_line(exc)}", err=True)
        sys.exit(1)
    except OSError as exc:  # the environment: disk full, permissions, ...
        if debug:
            raise
        where = f" while writing {exc.filename}" if getattr(exc, "filename", None) else ""
        typer.echo(f"suspsweep: error: {one_line(exc.strerror or str(exc))}{where}", err=True)
        sys.exit(1)
    except Exception as exc:  # internal error: short line, code 1
        if debug:
            raise
        typer.echo(f"suspsweep: internal error: {exc.__class__.__name__}: {one_line(exc)} (rerun with --debug "
                   "for the traceback)", err=True)
        sys.exit(1)


if __name__ == "__main__":
    main()
