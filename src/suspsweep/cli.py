"""Command-line interface (thin: parse, call the library, print).

Exit codes: 0 ok, 1 environment or internal error, 2 bad input (one line naming the file, key or
value), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
"""
from __future__ import annotations

import math
import os
import sys
import time
from enum import Enum
from pathlib import Path
from typing import Optional

import typer

from suspsweep import __version__
from suspsweep.errors import SuspsweepError, one_line
from suspsweep.interrupt import install as install_signal_handlers, signal_received, stop_code, stop_word
from suspsweep.physics.models import LINEAR_KINDS, MODEL_KINDS, REFERENCE_MODELS
from suspsweep.errors import EnvironmentFailure, StorageError
from suspsweep.files.storage import OutputLock, check_outputs


def load_config(*args, **kwargs):
    """:func:`suspsweep.config.load_config`, imported on first use: pydantic and the config models
    take about 0.3 s to import, which ``--help`` and ``--version`` do not need."""
    from suspsweep.config import load_config as load

    return load(*args, **kwargs)


HELP = f"suspsweep {__version__}: conflict diagrams for passive, frequency-selective and semi-active quarter cars."
app = typer.Typer(no_args_is_help=True, help=HELP)


def _kind_parser(reference: bool):
    """A ``--model`` value checked against the registry when parsed (not at import), so that a
    model registered later is accepted; ``reference``: a reference model with parameters."""
    def parse(value: str) -> str:
        kinds = [k for k in (REFERENCE_MODELS if reference else MODEL_KINDS) if not reference or k != "passive"]
        if value not in kinds:
            raise typer.BadParameter(f"{value!r} is not one of {', '.join(map(repr, kinds))}.")
        return value
    return parse


ModelKind = _kind_parser(reference=False)
ReferenceKind = _kind_parser(reference=True)


class Method(str, Enum):
    rk4 = "rk4"
    exact = "exact"


def _version(value: bool) -> None:
    if value:
        typer.echo(f"suspsweep {__version__}")
        raise typer.Exit()


#: the common options of every command (given before or after the command name)
COMMON = {"quiet": False, "debug": False, "json": False}
QUIET_HELP = "No progress output or notices on stderr (results and errors still print)."
DEBUG_HELP = "Show the full traceback of an internal error."
_command_context: list = []


@app.callback()
def _root(ctx: typer.Context,
          version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, metavar="",
                                       help="Print the version and exit."),
          quiet: bool = typer.Option(False, "--quiet", "-q", metavar="", help=QUIET_HELP),
          debug: bool = typer.Option(False, "--debug", metavar="", help=DEBUG_HELP)) -> None:
    """Conflict diagrams for passive, frequency-selective and semi-active quarter cars."""
    COMMON.update(quiet=quiet, debug=debug, json=False)  # every invocation anew (tests run many in one process)
    OutputLock.owner = ctx.invoked_subcommand or "run"  # named to a second writer of the same output
    _command_context[:] = [ctx]  # where a command's output locks live until it ends


BAD_INPUT = (SuspsweepError,)  # exit 2; anything else is an internal error (exit 1)


# what each kind of output is written as (its name must say so: the format follows no other rule)
TABLE = (".parquet", ".pq")
IMAGE = (".png", ".svg", ".pdf")
FORMATS = {TABLE: "Parquet", IMAGE: "an image (PNG, SVG or PDF)", (".json",): "JSON", (".csv",): "CSV",
           (".md",): "Markdown", TABLE + (".csv",): "Parquet or CSV", (".html",): "an HTML page"}


def outputs(force: bool, *named: tuple[str, Optional[Path], Optional[tuple]], lock: bool = True) -> None:
    """Check a command's outputs before any work, then hold their locks until the command ends.

    ``named``: (option, path or None, suffixes it may have or None). A suffix the command does not
    write, two options naming one file, a directory, a file where a folder should be or an existing
    file without ``force`` is a one-line :class:`StorageError`. Each output is then locked
    (:class:`OutputLock`, released when the command returns): a second writer of the same file,
    this command or ``run``, is refused with the holder's PID.
    """
    given = [(opt, Path(p), kinds) for opt, p, kinds in named if p is not None]
    check_outputs([p for _, p, _ in given], force)
    seen: dict[Path, str] = {}
    for opt, p, kinds in given:
        if kinds is not None and p.suffix.lower() not in kinds:
            raise StorageError(f"{p}: {opt} writes {FORMATS.get(kinds, '/'.join(kinds))}; give a name ending in "
                               + " or ".join(kinds))
        key = p.resolve()
        if key in seen:
            raise StorageError(f"{p}: given to both {seen[key]} and {opt}; give each its own file")
        seen[key] = opt
    if not lock:
        return
    ctx = _command_context[0]  # closed (locks released) once the command has returned or failed
    for _, p, _ in given:
        ctx.with_resource(OutputLock(p))
    check_outputs([p for _, p, _ in given], force)  # another writer may have finished one meanwhile


def _flag(name: str, help: str, *short: str):
    return typer.Option(False, name, *short, help=help, metavar="")


def _force():
    return _flag("--force", "Replace existing output files.")


def _quiet():
    return _flag("--quiet", QUIET_HELP, "-q")


def _fail(message: str, code: int = 2) -> None:
    typer.echo(f"suspsweep: error: {one_line(message, 400)}", err=True)
    raise typer.Exit(code)


def _say(message: str, quiet: bool = False) -> None:
    """A notice on stderr, silenced by the command's or the common ``--quiet``."""
    if not (quiet or COMMON["quiet"]):
        typer.echo(message, err=True)


def _compile_notice(kernels, quiet: bool = False) -> None:
    """Say beforehand that numba will compile (minutes, once per installation and source change)
    when its cache lacks one of ``kernels`` (:data:`suspsweep.physics.jit.KERNELS`)."""
    if quiet or COMMON["quiet"] or not kernels:
        return
    from suspsweep.physics.jit import compile_notice

    notice = compile_notice(kernels)
    if notice:
        typer.echo(f"suspsweep: {notice}", err=True)


def _stopped(exc: KeyboardInterrupt, kept: str, again: list[str], verb: str = "continue with") -> None:
    """The one line of a Ctrl-C / SIGTERM that stopped a long command: what is kept and the command
    that goes on from there; exit 130 / 143."""
    import shlex

    code = stop_code(exc)
    typer.echo(f"suspsweep: {stop_word(code)}: {one_line(kept, 300)}; {verb}: {shlex.join(map(str, again))}", err=True)
    raise typer.Exit(code)


def _options(given: dict, defaults: dict) -> list[str]:
    """``--name value`` words for the options of ``given`` that differ from ``defaults`` (flags bare,
    lists repeated)."""
    words: list[str] = []
    for name, value in given.items():
        if value == defaults.get(name) or value is None or value is False:
            continue
        if value is True:
            words.append(name)
        else:
            for v in value if isinstance(value, list) else [value]:
                words += [name, str(v)]
    return words


class Progress:
    """Progress of a long step on stderr: a rich bar on a terminal, a plain line every few seconds
    otherwise, nothing with ``quiet``."""

    def __init__(self, label: str, quiet: bool = False, every: float = 5.0, header: str | None = None):
        self.label, self.quiet, self.every, self.header = label, quiet, every, header
        self.bar = None
        self.done = 0
        self.total = 0
        self._last = 0.0
        self._since: tuple[float, int] | None = None  # (time, points done) at the first finished chunk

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
        if self._since is None and not first:
            # the rate counts from the first finished chunk: the time before it (numba compiling
            # or loading the kernels, workers starting) would make the ETA minutes too long
            self._since = (now, done)
        if first or done >= total or now - self._last >= self.every:
            self._last = now
            t_from, done_from = self._since or (now, done)
            rate = (done - done_from) / (now - t_from) if now > t_from and done > done_from else 0.0
            eta = f", ETA {(total - done) / rate:.0f} s" if rate and done < total else ""
            typer.echo(f"{self.label}: {done}/{total} ({done / max(total, 1):.0%}){eta}", err=True)


def _split_sets(sets: list[str], kind: str, config: Path) -> tuple[list[str], dict[str, float], tuple[str, list[float]] | None]:
    """``--set`` items with a dot are config overrides, the others parameters of model ``kind``
    (checked as a grid axis of ``config`` is: the same functions); one parameter may take several
    comma-separated values (one run each)."""
    from suspsweep.config import check_parameter_name, check_parameter_values, parse_numbers

    overrides, params, sweep = [], {}, None
    for item in sets:
        if "=" not in item:
            _fail(f"--set {item!r}: expected KEY=VALUE")
        key, value = item.split("=", 1)
        if "." in key or "[" in key:
            overrides.append(item)
            continue
        where = f"{_shown(config)}: --set {_shown(item)}"
        check_parameter_name(kind, key.strip(), where)
        values = parse_numbers(value, f"--set {key}")  # the grammar of every --set value: 0.8, 0.8,1.2, [0.8, 1.2]
        check_parameter_values(key.strip(), values, where)  # a negative fc ran as |fc|
        if len(values) > 1:
            if sweep is not None:
                _fail(f"--set {key}: only one parameter may take several values ({sweep[0]} does already)")
            sweep = (key.strip(), values)
        else:
            params[key.strip()] = values[0]
    return overrides, params, sweep


def _print_metrics(title: str, metrics: dict, params: dict) -> None:
    """Parameters, then metrics, one per line: name, value and unit (:mod:`suspsweep.files.nomenclature`)."""
    from suspsweep.files.nomenclature import unit_of

    typer.echo(title)
    width = max(len(k) for k in list(metrics) + list(params))
    for k, v in list(params.items()) + [(None, None)] + list(metrics.items()):
        if k is None:
            typer.echo("  " + "-" * (width + 14))
            continue
        unit = unit_of(k) if isinstance(v, (int, float)) and not isinstance(v, bool) else ""
        shown = f"{v:.6g}" if isinstance(v, float) and math.isfinite(v) else str(v)
        typer.echo(f"  {k:<{width}}  {shown}{' ' + unit if unit else ''}")


def _written(paths: dict) -> None:
    for what, p in paths.items():
        typer.echo(f"{what}: {p}")


def _echo_json(doc) -> None:
    """Under ``--json``: the table a command prints, as one JSON document on stdout (NaN as
    null), while the command's text goes to stderr; nothing otherwise."""
    import json

    if COMMON["json"] is False:
        return

    def plain(v):
        if isinstance(v, dict):
            return {str(k): plain(w) for k, w in v.items()}
        if isinstance(v, (list, tuple)):
            return [plain(w) for w in v]
        if hasattr(v, "item"):  # numpy scalars
            v = v.item()
        return None if isinstance(v, float) and not math.isfinite(v) else v

    COMMON["json"].write(json.dumps(plain(doc), indent=2, default=str) + "\n")


@app.command()
def simulate(
    config: Path = typer.Argument(..., help="YAML config (vehicle, road, simulation); - reads standard input."),
    model: str = typer.Option("passive", "--model", parser=ModelKind, help="Model kind."),
    set_: list[str] = typer.Option([], "--set", help="fc_low=0.8 (model parameter) or simulation.dt=0.0005 (config key)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Write the time series to this Parquet file."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Plot the time series (PNG/SVG/PDF)."),
    force: bool = _force(),
) -> None:
    """Simulate one point and print its metrics."""
    from suspsweep.engine.single import simulate_one

    kind = model
    try:
        outputs(force, ("--out", out, TABLE), ("--plot", plot, IMAGE))
        overrides, params, several = _split_sets(set_, kind, config)
        cfg = load_config(config, overrides)
        from suspsweep.engine.inputs import build_road

        road = build_road(cfg)
        runs = [({}, None)] if several is None else [({several[0]: v}, f"{several[0]}={v:g}") for v in several[1]]
        from suspsweep.physics.linear import check_point
        from suspsweep.physics.models import resolve_params

        for extra, _ in runs:  # an unstable setting is refused before anything compiles or runs
            resolved = resolve_params(cfg.vehicle_obj, kind, {**params, **extra})
            if not check_point(cfg.vehicle_obj, kind, resolved, road.dt)[0]:
                _unstable(config, kind, resolved)
        _compile_notice(["point" if out is not None or plot is not None else "lanes"])
        results = [(simulate_one(cfg, kind, {**params, **extra}, record=out is not None or plot is not None, road=road),
                    label) for extra, label in runs]
    except BAD_INPUT as exc:
        _fail(str(exc))
    for result, _ in results:  # no stationary response to simulate: a bad setting, nothing written
        if result.metrics["status"] == "unstable":
            _unstable(config, kind, result.params)
    sim = cfg.simulation  # duration counts the settling time too: the metrics cover the rest
    where = f"{kind} on {cfg.road.kind} road, {sim.duration - sim.t_settle:g} s measured after {sim.t_settle:g} s settling"
    _echo_json({"model": kind, "road": cfg.road.kind, "duration_s": cfg.simulation.duration,
                "runs": [{"run": label or "", "params": r.params, "metrics": r.metrics} for r, label in results]})
    for result, label in results:
        _print_metrics(f"{where}{', ' + label if label else ''}:", result.metrics, result.params)
        if result.metrics["status"] == "unsettled":
            _say(f"note: {label or kind} has not settled in the run (status unsettled, docs/model.md section 3): "
                 "its rms values fall short of the stationary ones")
    if out is not None:
        from suspsweep.engine.single import write_timeseries

        write_timeseries(cfg, results, out)
        typer.echo(f"time series: {out}")
    if plot is not None:
        from suspsweep.plots import plot_timeseries, timeseries_title
        from suspsweep.engine.single import stacked_timeseries

        # the swept parameter first: it names the runs, the others that vary follow from it
        title = timeseries_title([(kind, ({several[0]: r.params[several[0]]} if several else {}) | r.params)
                                  for r, _ in results])
        plot_timeseries(stacked_timeseries(results), plot, title=title,
                        layout="motion" if several is not None else "ride")
        typer.echo(f"plot: {plot}")


def _unstable(config: Path, kind: str, params: dict) -> None:
    shown = ", ".join(f"{k}={v:g}" for k, v in params.items())
    _fail(f"{config}: {kind} ({shown}) is unstable: a mode does not decay (docs/model.md section 3), "
          "so there is nothing to simulate")


def _shell_word(word: str) -> str:
    """``word`` quoted for a POSIX shell on one line: control characters (a newline in a path)
    as ``$'...'`` escapes."""
    import shlex

    if not any(ord(ch) < 32 or ord(ch) == 127 for ch in word):
        return shlex.quote(word)
    body = "".join({"\\": "\\\\", "'": "\\'", "\n": "\\n", "\t": "\\t"}.get(ch)
                   or (f"\\x{ord(ch):02x}" if ord(ch) < 32 or ord(ch) == 127 else ch) for ch in word)
    return f"$'{body}'"


def _shown(path) -> str:
    """A path in a one-line message: control characters (a newline) escaped, not printed."""
    return "".join(f"\\x{ord(ch):02x}" if ord(ch) < 32 or ord(ch) == 127 else ch for ch in str(path))


def resume_command(config: Path, out: Optional[Path], sets: list[str], jobs: Optional[int] = None,
                    quiet: bool = False) -> str:
    """The `suspsweep run ... --resume` that continues this run with the same options."""
    parts = ["suspsweep", "run", str(config), "--resume"]
    if out is not None:
        parts += ["--out", str(out)]
    if jobs is not None:
        parts += ["--jobs", str(jobs)]
    for s in sets:
        parts += ["--set", s]
    if quiet:
        parts.append("--quiet")
    return " ".join(_shell_word(p) for p in parts)


def _chunk_threads_alive() -> bool:
    """Whether a sweep's worker thread still computes a chunk (a running kernel cannot be stopped)."""
    import threading

    return any(t.name.startswith("suspsweep-chunk") and t.is_alive() for t in threading.enumerate())


def _exit_now(code: int) -> None:
    """Exit with ``code``; while a chunk thread still computes, without waiting for it: its result
    is not wanted, and the main thread has written or removed every file already. Every line
    written to stderr before, by whatever code, reaches the real one (:func:`kernel.unpipe_stderr`)."""
    if _chunk_threads_alive():
        sys.stdout.flush()
        sys.stderr.flush()
        # a chunk may be loading the lane kernel, fd 2 piped; a module still being imported (no
        # such function yet) has not piped it
        unpipe = getattr(sys.modules.get("suspsweep.physics.compiler"), "unpipe_stderr", None)
        if unpipe is not None:
            unpipe()
        os._exit(code)
    raise typer.Exit(code)


def _identity(path: Path):
    try:
        st = path.stat()
    except OSError:
        return None
    return st.st_ino, st.st_mtime_ns, st.st_size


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
    from suspsweep.errors import WorkerLost
    from suspsweep.engine.sweep import finished_output, run_sweep_detailed, sweep_plan
    from suspsweep.engine.parts import kept_points, parts_dir
    from suspsweep.engine.points import sweep_size

    if resume and force:
        _fail("--resume and --force contradict each other: --resume continues an interrupted run's parts, "
              "--force discards them; give one")
    overrides = list(set_) + ([f"simulation.method={method.value}"] if method else [])
    try:
        cfg = load_config(config, overrides)
        target = out if out is not None else (cfg.resolve_path(cfg.output) if cfg.output else None)
        if target is None:
            _fail(f"{config}: output: no output path; give --out or set output in the config")
        if resume and finished_output(cfg, Path(target)):
            typer.echo(f"nothing to resume: {_shown(target)} is complete (computed from this config)")
            return
        outputs(force or resume, ("--out", target, TABLE), lock=False)  # the sweep locks it
        from suspsweep.config import scenarios_of

        n_scen = len(scenarios_of(cfg))
        size = {k: v * max(n_scen, 1) for k, v in sweep_size(cfg).items()}
        plan = sweep_plan(cfg, jobs)  # what the executor will do, not what was asked
        n_jobs = plan.n_workers
        jobs_note = f" (in process: too little work for {plan.asked})" if plan.in_process and plan.asked > 1 else ""
        # said once the sweep is set up (checked, output locked), before the first chunk
        header = (f"sweep: {size['total']} points (" + ", ".join(f"{k} {v}" for k, v in size.items() if k != "total")
                  + (f"; {n_scen} scenarios" if n_scen else "")
                  + f"), {cfg.simulation.method}"
                  + (f" x {cfg.simulation.replicates} road replicates" if cfg.simulation.road_replicates > 1
                     else " (simulation.replicates ignored: the exact path has no road realisation)"
                     if cfg.simulation.replicates > 1 else "")
                  + (f", errors from {cfg.simulation.batches} batches" if cfg.simulation.road_batches else "")
                  + f", {n_jobs} job{'s' if n_jobs != 1 else ''}{jobs_note} -> {_shown(os.path.abspath(target))}")
        progress = Progress("sweep", quiet, header=header)
        _compile_notice(["lanes"] if cfg.simulation.method == "rk4" else [], quiet)
        before = _identity(Path(target))
        pdir = parts_dir(Path(target))
        resume_cmd = resume_command(config, out, overrides, jobs, quiet)
        try:
            with progress:
                res = run_sweep_detailed(cfg, out=target, jobs=jobs, resume=resume, force=force, progress=progress,
                                         log=lambda message: _say(f"suspsweep: {message}", quiet))
        except KeyboardInterrupt as exc:
            code = stop_code(exc)
            word = stop_word(code)
            if not pdir.exists() and _identity(Path(target)) not in (None, before):
                # the signal came after the final rename: this run's output is whole
                typer.echo(f"suspsweep: {word} after the run completed: results: {_shown(target)} "
                           "(complete, nothing to resume)", err=True)
            else:
                typer.echo(f"suspsweep: {word}: {kept_points(pdir)} of {size['total']} points are kept in "
                           f"{_shown(pdir)}; continue with: {resume_cmd}", err=True)
            _exit_now(code)
        except WorkerLost as exc:
            typer.echo(f"suspsweep: error: {exc}; {kept_points(pdir)} of {size['total']} points are kept in "
                       f"{_shown(pdir)}; continue with: {resume_cmd}", err=True)
            _exit_now(1)  # a stuck chunk thread is not waited for
    except BAD_INPUT as exc:  # SweepError is a ValueError
        _fail(str(exc))
    except EnvironmentFailure as exc:
        _fail(str(exc), code=1)
    counts = res.status_counts()
    typer.echo(f"{size['total']} points ({', '.join(f'{k}: {v}' for k, v in size.items() if k != 'total')}) "
               f"in {res.seconds:.1f} s (" + ", ".join(f"{k} {v:.2f}" for k, v in res.phases.items())
               + f" s); computed {res.computed}, reused {res.reused}; "
               + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    typer.echo(f"results: {_shown(res.path)}")


@app.command()
def validate(config: Path = typer.Argument(..., help="YAML sweep config; - reads standard input."),
             set_: list[str] = typer.Option([], "--set", help="Override any config key.")) -> None:
    """Check a config without running it and print the size of its sweep.

    The checks of `run`: every key and value, every point's step size, the road file."""
    from suspsweep.config import scenarios_of
    from suspsweep.engine.points import preflight, sweep_size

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


def _group_text(by: list[str], scenarios: dict | None = None):
    """``key -> "type2, scenario 3 (vehicle.mc=600 kg, road.iso_class=C)"``: a group of a groupby
    over ``by`` as printed (the model bare, a scenario by its id and values with their units, other
    columns as ``name=value unit``; ``scenarios`` maps ids to their assignments)."""
    from suspsweep.files.nomenclature import assignment_text, assignments_text

    def one(b, v) -> str:
        if b == "model":
            return str(v)
        if b == "scenario_id":
            values = (scenarios or {}).get(int(v))
            return f"scenario {int(v)}" + (f" ({assignments_text(values)})" if values else "")
        return assignment_text(b, v)

    def label(key) -> str:
        key = key if isinstance(key, tuple) else (key,)
        return ", ".join(one(b, v) for b, v in zip(by, key))
    return label


def _scenario_caption(meta: dict, scenario: int | None) -> str:
    """The road caption of a results file, led by the scenario's assignments when one is picked
    (instead of the whole study's 'N scenarios over ...')."""
    from suspsweep.plots import road_caption

    if scenario is None:
        return road_caption(meta)
    entry = next((e for e in meta.get("scenarios", []) if e.get("scenario_id") == scenario), {})
    named = ", ".join(_assignment_text(k, v).replace(" = ", "=") for k, v in entry.get("assignments", {}).items())
    rest = road_caption({k: v for k, v in meta.items() if k != "scenarios"})
    return f"scenario {scenario}" + (f": {named}" if named else "") + (f"\n{rest}" if rest else "")


def _default_png(src: Path, suffix: str) -> Path:
    return src.with_name(f"{src.stem}_{suffix}.png")


def _infeasible_ends(fronts, by_cols: list[str], x: str, y: str, scenarios: dict | None = None) -> list[str]:
    """A note for each front end (comfort- or safety-optimal) that fails ``safety_ok`` or ``travel_ok``."""
    from suspsweep.files.nomenclature import with_unit
    from suspsweep.analysis.pareto import front_extremes

    notes = []
    label = _group_text(by_cols, scenarios)
    for key, g in fronts.groupby(by_cols if len(by_cols) > 1 else by_cols[0], sort=False):
        for end, row in zip(("comfort-optimal", "safety-optimal"), front_extremes(g, x, y)):
            failed = [c for c in ("safety_ok", "travel_ok") if not bool(row[c])]
            if failed:
                notes.append(f"note: {label(key)}: the {end} end fails {' and '.join(failed)} ({x}={with_unit(x, row[x])}, "
                             f"{y}={with_unit(y, row[y])}); --feasible-only leaves the infeasible points out")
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
    """Pareto fronts per model: comfort- and safety-optimal points, gains vs standard, hypervolumes."""
    from suspsweep.analysis.fronts import (format_summary, fronts_provenance, optimal_settings, scan_fronts,
                                           summary_table, with_se, write_fronts)
    from suspsweep.files.results import file_columns

    from suspsweep.physics.models import params_of_row
    from suspsweep.analysis.pareto import by_columns, front_extremes

    try:
        outputs(force, ("--out", out, TABLE), ("--plot", plot, IMAGE))
        if by is not None and not by_columns(by):
            _fail(f"--by {by!r}: give one or more column names, comma-separated")
        names = file_columns(results)
        by_cols = by_columns(by) if by is not None else ["model"] + (["scenario_id"] if "scenario_id" in names else [])
        if not by_cols:
            _fail(f"--by {by!r}: no column names (give e.g. --by model,scenario_id)")
        objectives = [x, y] + [c for c in objective if c not in (x, y)]
        # a batch at a time: the file may be larger than memory
        fronts, meta, scan = scan_fronts(results, objectives, by_cols, feasible_only, cloud=plot is not None and by_cols == ["model"])
        fmeta = fronts_provenance(meta, results, objectives, by_cols, feasible_only)
    except BAD_INPUT as exc:
        _fail(str(exc))
    scen_values = {int(e["scenario_id"]): e.get("assignments", {}) for e in meta.get("scenarios", [])}
    if fronts.empty:
        _fail(f"{results}: no {'feasible ' if feasible_only else ''}ok points to build a front from")
    groups = fronts.groupby(by_cols if len(by_cols) > 1 else by_cols[0], sort=False)
    if feasible_only:  # a group with no feasible point has no front: say so
        drawn = set(map(tuple, fronts[by_cols].drop_duplicates().to_numpy().tolist()))
        for key in scan.ok_groups:
            if tuple(key) not in drawn:
                _say(f"note: {_group_text(by_cols, scen_values)(tuple(key))}: no feasible ok point; no front")
    typer.echo(f"{len(fronts)} front points of {scan.rows} ({'; '.join(f'{_group_text(by_cols, scen_values)(k)}: {len(g)}' for k, g in groups)})")
    unsettled = scan.statuses.get("unsettled", 0)
    if unsettled:
        typer.echo(f"{unsettled} unsettled points left out: their slowest mode had not settled in the run "
                   "(docs/model.md section 3); a longer run or more damping")
    if by_cols == ["model"]:
        typer.echo(format_summary(summary_table(fronts, x, y), optimal_settings(fronts, x, y), x, y))
    else:
        from suspsweep.physics.models import params_of_row
        from suspsweep.files.nomenclature import assignments_text

        for key, g in groups:
            c, s_ = front_extremes(g, x, y)
            name = _group_text(by_cols, scen_values)(key)
            fmt = lambda r: assignments_text(params_of_row(r)) if "model" in r else ""  # noqa: E731
            se = lambda r, col: r.get(f"{col}_se")  # noqa: E731  (replicated runs only)
            typer.echo(f"{name}: comfort-optimal {with_se(y, c[y], se(c, y))} at {with_se(x, c[x], se(c, x))} ({fmt(c)}); "
                       f"safety-optimal {with_se(x, s_[x], se(s_, x))} at {with_se(y, s_[y], se(s_, y))} ({fmt(s_)})")
    if not feasible_only and {"safety_ok", "travel_ok"} <= set(fronts.columns):
        for line in _infeasible_ends(fronts, by_cols, x, y, scen_values):
            _say(line)  # a notice: stderr, and --quiet silences it
    by = by_cols
    from suspsweep.analysis.pareto import front_hypervolumes

    ref, hvs = front_hypervolumes(fronts, objectives, by)
    _echo_json({"points": scan.rows, "reference": dict(zip(objectives, ref)), "fronts": [
        {"group": _group_label(by_cols)(k), "points": len(g), "hypervolume": hvs.get(k),
         **{f"{end}_optimal": {**params_of_row(r), x: r[x], y: r[y],
                               **{f"{c}_se": r[f"{c}_se"] for c in (x, y) if f"{c}_se" in r}}
            for end, r in zip(("comfort", "safety"), front_extremes(g, x, y))}}
        for k, g in groups]})
    from suspsweep.files.nomenclature import product_unit

    typer.echo(_reference_line(dict(zip(objectives, ref))))
    typer.echo(f"hypervolume [{product_unit(objectives)}]: "
               + "; ".join(f"{_group_text(by_cols, scen_values)(k)} {v:.6g}" for k, v in hvs.items()))
    if out is not None:
        write_fronts(fronts, fmeta, out)
        typer.echo(f"fronts: {out}")
    if plot is not None:
        from suspsweep.plots import plot_fronts, road_caption

        label = _group_label(by, {int(e["scenario_id"]): e.get("assignments", {}) for e in meta.get("scenarios", [])})
        key = by if len(by) > 1 else by[0]
        groups = {label(k): g for k, g in fronts.groupby(key, sort=False)}
        pts = {label(k[0]): g for k, g in scan.cloud.items()} if scan.cloud is not None else None
        caption = road_caption(meta)
        if pts is not None and scan.stride > 1:  # a large file: the faint cloud is every n-th point, the fronts are whole
            caption = f"{caption}; grey: every {scan.stride}th point" if caption else f"grey: every {scan.stride}th point"
        plot_fronts(groups, plot, pts, x=x, y=y, caption=caption)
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
    from suspsweep.analysis.refine import refine as refine_results

    objectives = [x, y] + [c for c in objective if c not in (x, y)]
    try:
        outputs(force or resume, ("--out", out, TABLE), lock=False)  # refine locks it
        _numeric_columns(results, objectives)
        with Progress("refine", quiet, header=f"refine: {results} -> {out}, {levels} levels") as progress:
            res = refine_results(results, objectives=objectives, levels=levels, budget=budget, tol=tol, extend=extend,
                                 jobs=jobs, out=out, resume=resume, force=force, progress=progress,
                                 log=lambda message: _say(f"refine: {message}", quiet), feasible_only=feasible_only)
    except KeyboardInterrupt as exc:
        _stopped(exc, _refine_kept(out), ["suspsweep", "refine", results, "--out", out, "--resume"] + _options(
            {"--levels": levels, "--budget": budget, "--x": x, "--y": y, "--objective": objective, "--tol": tol,
             "--extend": extend, "--feasible-only": feasible_only, "--jobs": jobs, "--quiet": quiet},
            {"--levels": 2, "--x": "fdyn_rms", "--y": "zc_iso_rms", "--objective": [], "--tol": 1e-4}))
    except BAD_INPUT as exc:
        _fail(str(exc))
    except EnvironmentFailure as exc:
        _fail(str(exc), code=1)
    for line in res.reports:  # notices (grid bounds, extensions): stderr, silenced by --quiet
        _say(f"refine: note: {line}", quiet)
    _say(f"refine: {res.simulated} new points simulated in {res.seconds:.1f} s", quiet)
    import pandas as pd

    from suspsweep.files.nomenclature import product_unit

    rows = [{"model": kind, **h} for kind, hist in res.models.items() for h in hist]
    _echo_json({"reference": res.reference, "hypervolume_unit": product_unit(objectives), "levels": rows,
                "notes": res.reports, "simulated": res.simulated, "results": str(out)})
    if rows:
        typer.echo(_reference_line(res.reference))
        table = pd.DataFrame(rows).rename(columns={"hypervolume": f"hypervolume [{product_unit(objectives)}]"})
        typer.echo(table.to_string(index=False, float_format=lambda v: f"{v:.6g}"))
    typer.echo(f"results: {out}")


def _reference_line(reference: dict) -> str:
    """The hypervolume reference point as `pareto` and `refine` print it: the rule and its values
    with units (one rule, :func:`suspsweep.analysis.pareto.fronts_reference`, so their numbers compare)."""
    from suspsweep.files.nomenclature import with_unit
    from suspsweep.analysis.pareto import REFERENCE_RULE

    return (f"hypervolume reference ({REFERENCE_RULE}, docs/sweep.md): "
            + ", ".join(f"{o}={with_unit(o, float(v))}" for o, v in reference.items()))


def _numeric_columns(path: Path, columns: list[str]) -> None:
    """Refuse objectives that are columns of ``path`` but not numbers (``status``, ``model``); a
    file that cannot be read is left to the command to report."""
    try:
        import pyarrow.parquet as pq

        schema = pq.read_schema(path)
    except Exception:  # noqa: BLE001 - not readable here: the command names the problem
        return
    import pyarrow as pa

    for c in columns:
        if c in schema.names:
            t = schema.field(c).type
            if not (pa.types.is_integer(t) or pa.types.is_floating(t)):
                raise StorageError(f"{path}: column {c!r} is not numeric ({t}): it cannot be an objective")


def _refine_kept(out: Path) -> str:
    """What an interrupted refinement keeps: the batches of new points in its part directory."""
    import pyarrow.parquet as pq

    from suspsweep.engine.parts import parts_dir

    pdir = parts_dir(out)
    batches = sorted(pdir.glob("batch-*.parquet")) if pdir.is_dir() else []
    if not batches:
        return "no finished batch of new points is kept yet"
    points = sum(pq.read_metadata(b).num_rows for b in batches)
    return f"{points} new points in {len(batches)} finished batch{'es' if len(batches) != 1 else ''} are kept in {pdir}"


@app.command()
def robust(
    results: Path = typer.Argument(..., help="Results Parquet of a scenario sweep."),
    model: str = typer.Option("type2", "--model", parser=ReferenceKind, help="Model whose settings to rank."),
    x: str = typer.Option("fdyn_rms", "--x", help="Safety objective (minimised)."),
    y: str = typer.Option("zc_iso_rms", "--y", help="Comfort objective (minimised)."),
    feasible_only: bool = _flag("--feasible-only", "Only settings that pass safety_ok and travel_ok everywhere; "
                                "a scenario without a feasible point is skipped."),
    top: int = typer.Option(5, "--top", min=1, help="How many of the most robust settings to print."),
    out: Optional[Path] = typer.Option(None, "--out", help="Every setting's regrets as Parquet (or .csv)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Regret against the settings (PNG/SVG/PDF)."),
    force: bool = _force(),
) -> None:
    """Rank a model's settings by their worst regret over the scenarios of a scenario sweep.

    The regret is the additive epsilon indicator against each scenario's front, in units of that
    front's ranges (docs/sweep.md)."""
    from suspsweep.files.results import load_results
    from suspsweep.analysis.robust import own_optimum_regrets, regret_table

    kind = model
    try:
        outputs(force, ("--out", out, TABLE + (".csv",)), ("--plot", plot, IMAGE))
        from suspsweep.files.results import file_columns, results_columns

        # the model's rows, with the point columns and the two objectives: every row checked a batch at a time
        df, meta = load_results(results, columns=results_columns(file_columns(results), [x, y]),
                                rows=lambda batch: batch["model"] == kind)
        if "scenario_id" not in df.columns:  # the file is what is wrong: name it
            _fail(f"{_shown(results)}: not a scenario sweep (no column 'scenario_id'); robust compares the "
                  "scenarios of a config with a scenarios: block")
        table = regret_table(df, kind, x, y, feasible_only, log=lambda message: _say(f"robust: {message}"))
        own = own_optimum_regrets(df, table, kind, x, y)
    except BAD_INPUT as exc:
        _fail(str(exc))
    from suspsweep.files.nomenclature import assignments_text

    labels = {int(e["scenario_id"]): assignments_text(e.get("assignments", {})) for e in meta.get("scenarios", [])}
    params = [c for c in table.columns if not c.startswith("regret_") and c not in ("worst_regret", "worst_scenario")]
    _echo_json({"model": kind, "scenarios": labels, "most_robust": table.head(top).to_dict("records"),
                "own_optima": own.to_dict("records")})
    typer.echo(f"{kind}: {len(table)} settings in {len(labels) or df['scenario_id'].nunique()} scenarios; "
               f"most robust (worst regret: what a setting gives away in {x} or {y} to the best of a scenario's "
               "front, in units of that front's range):")
    from suspsweep.files.nomenclature import unit_of

    regret_unit = unit_of("worst_regret")  # in units of a front's range: dimensionless
    setting = lambda r: assignments_text({p: r[p] for p in params})  # noqa: E731
    for _, r in table.head(top).iterrows():
        typer.echo(f"  {setting(r)}: worst regret {r['worst_regret']:.3f} [{regret_unit}] "
                   f"(scenario {int(r['worst_scenario'])}: {labels.get(int(r['worst_scenario']), '')})")
    typer.echo("each scenario's own optimum elsewhere:")
    for _, r in own.iterrows():
        typer.echo(f"  scenario {int(r['scenario_id'])} ({labels.get(int(r['scenario_id']), '')}) {r['end']}-optimal "
                   f"({setting(r)}): worst regret elsewhere {r['worst_regret_elsewhere']:.3f} [{regret_unit}] "
                   f"(scenario {int(r['in_scenario'])}: {labels.get(int(r['in_scenario']), '')})")
    if out is not None:
        from suspsweep.files.storage import provenance_stamp, write_csv_atomic, write_parquet_atomic

        prov = {**provenance_stamp("robust"), "results": str(results), "model": kind, "objectives": [x, y],
                "regret": "additive epsilon indicator against each scenario's front, in units of its ranges",
                "feasible_only": feasible_only, "scenarios": meta.get("scenarios")}
        if out.suffix.lower() == ".csv":
            write_csv_atomic(table, out, prov)
        else:
            write_parquet_atomic(table, out, prov)
        typer.echo(f"regrets: {out}")
    if plot is not None:
        from suspsweep.plots import plot_regret, road_caption

        plot_regret(table, plot, kind, labels, road_caption(meta))
        typer.echo(f"plot: {plot}")


def _claim(value: str) -> tuple[str, float]:
    """``MODEL=VALUE``: a published comfort change in percent (``type2=-25`` or ``type2=-25%``)."""
    name, sep, number = value.partition("=")
    try:
        if not sep or not name.strip():
            raise ValueError
        claimed = float(number.strip().removesuffix("%")) / 100
        if not math.isfinite(claimed):
            raise ValueError
        return name.strip(), claimed
    except ValueError:
        from suspsweep.errors import CalibrationError

        raise CalibrationError(f"--claim {value}: give MODEL=PERCENT, e.g. type2=-25") from None


@app.command()
def calibrate(
    results: Path = typer.Argument(..., help="Results Parquet of a scenario sweep over the unknown parameters."),
    targets: Path = typer.Option(..., "--targets", help="YAML of published optimal settings (docs/sweep.md)."),
    out: Optional[Path] = typer.Option(None, "--out", help="One row per scenario, target and parameter (Parquet or .csv)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Distance and comfort change over two scenario axes (PNG/SVG/PDF)."),
    x: Optional[str] = typer.Option(None, "--x", help="Scenario axis across the plot (default: the first)."),
    y: Optional[str] = typer.Option(None, "--y", help="Scenario axis up the plot (default: the second)."),
    model: str = typer.Option("type2", "--model", help="Model whose comfort change the plot's second panel shows."),
    claim: Optional[str] = typer.Option(None, "--claim", help="Published comfort change MODEL=PERCENT, drawn as a contour."),
    top: int = typer.Option(5, "--top", min=1, help="How many of the nearest scenarios to print."),
    force: bool = _force(),
) -> None:
    """Rank the scenarios of a sweep by how near their front ends come to published optimal settings.

    The distance is the root mean square, over every parameter of every target, of the miss in units
    of that parameter's grid range; rank 1 is the nearest scenario (docs/model.md, section 8)."""
    import pandas as pd

    from suspsweep.analysis.calibrate import calibrate as rank_scenarios, read_targets
    from suspsweep.errors import did_you_mean
    from suspsweep.files.nomenclature import assignments_text
    from suspsweep.files.results import load_results
    from suspsweep.files.storage import provenance_stamp

    try:
        outputs(force, ("--out", out, TABLE + (".csv",)), ("--plot", plot, IMAGE))
        claimed = _claim(claim) if claim is not None else None
        wanted = read_targets(targets)
        from suspsweep.files.results import file_columns, results_columns

        df, meta = load_results(results, columns=results_columns(file_columns(results), list(wanted.objectives.values())))
        cal = rank_scenarios(df, meta, wanted, where=_shown(results))
        axes = list(cal.axes)
        if x is None and y is not None:  # the first axis other than --y goes across
            x = next((a for a in axes if a != y), None)
        for opt, axis in (("--x", x), ("--y", y)):
            if axis is not None and axis not in axes:
                _fail(f"{opt} {axis}: not a scenario axis of {_shown(results)}{did_you_mean(axis, axes)} "
                      f"(axes: {', '.join(axes)})")
        held = sorted(set(df["model"].astype(str)))
        if model not in held:
            _fail(f"--model {model}: {_shown(results)} holds no {model} points{did_you_mean(model, held)} "
                  f"(models: {', '.join(held)})")
        if model == "standard":
            _fail("--model standard: the comfort change is taken against the standard model; give another model")
        if x is not None and x == y:
            _fail(f"--x and --y both name {x}; give two different scenario axes")
        if claimed is not None and claimed[0] != model:
            _fail(f"--claim {claim}: the contour is drawn on --model's panel ({model}); give --model {claimed[0]} "
                  f"or a claim of {model}")
        if claimed is not None and f"{claimed[0]}_comfort_change" not in cal.scenarios.columns:
            _fail(f"--claim {claim}: {_shown(results)} has no comfort change of {claimed[0]!r} against the standard model")
    except BAD_INPUT as exc:
        _fail(str(exc))
    from suspsweep.analysis.calibrate import targets_on_bounds

    for bound in targets_on_bounds(df, wanted):
        _say(f"calibrate: note: target {bound} is a bound of the grid: an end on that bound meets it in every scenario")
    prov = {**provenance_stamp("calibration"), "results": str(results), "targets": str(targets),
            **wanted.to_dict(), "axes": axes, "scenarios": meta.get("scenarios"),
            "distance": "sqrt(mean(((achieved - target) / span)^2)) over every target parameter"}
    if out is not None:  # files first: a closed stdout must not cost one
        from suspsweep.files.storage import write_csv_atomic, write_parquet_atomic

        (write_csv_atomic if out.suffix.lower() == ".csv" else write_parquet_atomic)(cal.rows, out, prov)
    if plot is not None:
        from suspsweep.plots import plot_calibration, road_caption

        plot_calibration(cal, plot, x=x, y=y, model=model, claim=claimed, caption=road_caption(meta))
    best = cal.scenarios.head(top)
    changes = [c for c in cal.scenarios.columns if c.endswith("_change") and not c.startswith("standard_")]
    _echo_json({"targets": wanted.to_dict(), "axes": axes, "nearest": best.to_dict("records"),
                "best_settings": cal.rows[cal.rows["scenario_id"] == int(cal.best["scenario_id"])][
                    ["model", "end", "param", "target", "achieved"]].to_dict("records")})
    typer.echo(f"calibrate: {len(cal.scenarios)} scenarios against {sum(len(t.settings) for t in wanted.targets)} "
               f"published settings of {len(wanted.targets)} front ends; nearest (distance: rms miss in units of each "
               "parameter's grid range, -):")
    for _, r in best.iterrows():
        shown = "  ".join(f"{c.replace('_change', '').replace('_', ' ')} {r[c]:+.1%}" for c in changes
                          if pd.notna(r[c]))
        typer.echo(f"  {int(r['rank']) if pd.notna(r['rank']) else '-'}. {assignments_text({a: r[a] for a in axes})}: "
                   f"distance {r['distance']:.3f}" + (f"; vs standard: {shown}" if shown else ""))
    first = cal.rows[cal.rows["scenario_id"] == int(cal.best["scenario_id"])]
    typer.echo("its front ends against the targets:")
    for (m, end), g in first.groupby(["model", "end"], sort=False):
        typer.echo(f"  {m} {end} end: " + ", ".join(f"{p} {a:.4g} (target {t:.4g})" for p, a, t in
                                                      zip(g["param"], g["achieved"], g["target"])))
    if out is not None:
        typer.echo(f"calibration: {out}")
    if plot is not None:
        typer.echo(f"plot: {plot}")


plot_app = typer.Typer(no_args_is_help=True, help="Carpet plots, front comparisons, frequency responses, time series.",
                       epilog="Example: suspsweep plot carpet results/paper_fig4.parquet --model type1 --out results/carpet_type1.png")
app.add_typer(plot_app, name="plot")


def _plot_group() -> None:
    """Carpet plots, front comparisons, frequency responses, time series."""
    # its --quiet and --debug come from _with_common_options (registered in _add_common_options):
    # `suspsweep plot --quiet carpet ...` as `suspsweep --quiet plot carpet ...`


@plot_app.command("carpet")
def plot_carpet_cmd(
    results: Path = typer.Argument(..., help="Results Parquet of a sweep."),
    model: str = typer.Option("type1", "--model", parser=ReferenceKind, help="Model whose conflict diagram to draw."),
    out: Optional[Path] = typer.Option(None, "--out", help="Image file (default: next to the results)."),
    scenario: Optional[int] = typer.Option(None, "--scenario", help="Scenario id of a scenario sweep."),
    force: bool = _force(),
) -> None:
    """Conflict diagram of one model (first paper, Figure 4 upper)."""
    from suspsweep.analysis.pareto import pareto_fronts
    from suspsweep.plots import plot_carpet
    from suspsweep.files.results import load_results, require_columns, select_scenario

    kind = model
    target = out or _default_png(results, f"carpet_{kind}")
    try:
        outputs(force, ("--out", target, IMAGE))
        from suspsweep.files.results import file_columns, results_columns

        # the model's rows with the point columns and core metrics, every row checked a batch at a time
        # (a damaged one is refused here as by every other command, whichever model it belongs to)
        df, meta = load_results(results, columns=results_columns(file_columns(results)),
                                rows=lambda batch: batch["model"] == kind)
        if df.empty:
            models = load_results(results, columns=["model"], require_ok=False)[0]["model"].unique()
            raise SuspsweepError(f"{results}: no {kind} points in this file (models: "
                                 f"{', '.join(map(str, models)) or 'none'})")
        df, meta = select_scenario(df, meta, scenario, results)
        from suspsweep.physics.models import REGISTRY

        carpet = REGISTRY[kind].carpet
        if carpet is None:
            raise SuspsweepError(f"model {kind!r} has no carpet axes in the model registry")
        require_columns(df, results, [c for c in (carpet.freq, carpet.along, carpet.colour) if c],
                        numeric=True, rows=df["model"] == kind)
        front = pareto_fronts(df[df["model"] == kind])
        from suspsweep.files.results import vehicle_of

        limit = vehicle_of(meta).fdyn_limit if (meta.get("config") or {}).get("vehicle") else None
        ok = df[(df["model"] == kind) & (df["status"] == "ok")]
        if "safety_ok" in ok.columns and len(ok) and not ok["safety_ok"].astype(bool).any():
            where = f" scenario {scenario}:" if scenario is not None else ""
            _say(f"plot carpet: {results}:{where} no {kind} point passes safety_ok (rms(Fdyn) <= Fstat/3"
                 + (f" = {limit:.0f} N" if limit is not None else "") + "); the plot says every point is infeasible")
        path = plot_carpet(df, kind, target, front, caption=_scenario_caption(meta, scenario), fdyn_limit=limit)
    except BAD_INPUT as exc:
        _fail(str(exc))
    typer.echo(f"plot: {path}")


@plot_app.command("fronts")
def plot_fronts_cmd(
    results: list[Path] = typer.Argument(..., help="One or more results Parquet files."),
    model: list[str] = typer.Option([], "--model", help="Models to show (default: all)."),
    by: Optional[str] = typer.Option(None, "--by", help="Colour (and name in the legend) the fronts by this column, "
                                     "e.g. vehicle.mc of a scenario sweep; each scenario keeps its own front."),
    pool: bool = _flag("--pool", "Pool the scenarios: one front per model and value of --by (over all scenarios "
                       "without --by)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Image file (default: next to the first results)."),
    force: bool = _force(),
) -> None:
    """Fronts of several models, files or scenarios overlaid (first paper, Figure 4 lower).

    A scenario sweep draws one front per scenario and model: fronts of unrelated scenarios are
    pooled only on request (--pool)."""
    from suspsweep.analysis.pareto import pareto_fronts
    from suspsweep.plots import describe_differences, plot_fronts
    from suspsweep.files.results import load_results

    fronts, points, groups = {}, {}, {}
    target = out or _default_png(results[0], "fronts")
    scenarios_drawn: set = set()
    try:
        outputs(force, ("--out", target, IMAGE))
        from suspsweep.files.results import file_columns, results_columns

        # the point columns and the two objectives of each file, not every metric
        loaded = [(r, *load_results(r, columns=results_columns(file_columns(r), ["fdyn_rms", "zc_iso_rms"])))
                  for r in results]
        # what the files share goes in the title, what tells each apart in its legend entries
        caption, own = describe_differences([m for _, _, m in loaded], [r.stem for r in results])
        for (r, df, meta), desc in zip(loaded, own):
            if by is not None and by not in df.columns:
                from suspsweep.errors import did_you_mean

                _fail(f"{r}: no column {by!r} to colour the fronts by{did_you_mean(by, df.columns)}")
            per_scenario = "scenario_id" in df.columns and not pool
            name = _group_label(["scenario_id"], {int(e["scenario_id"]): e.get("assignments", {})
                                                  for e in meta.get("scenarios", [])})
            for kind, g in df.groupby("model", sort=False):
                if model and kind not in model:
                    continue
                base = kind if len(results) == 1 else f"{kind} ({desc})"
                if "scenario_id" in g.columns:
                    scenarios_drawn.update((str(r), int(i)) for i in g["scenario_id"].unique())
                split = (["scenario_id"] if per_scenario else []) + ([by] if by not in (None, "scenario_id") else [])
                if not split:  # one front per model (and file)
                    fronts[base] = pareto_fronts(g, by=None)
                    if "scenario_id" not in g.columns:  # thin per-frequency lines of one grid only
                        points[base] = g
                    if len(results) > 1:  # a colour per file, named by what sets it apart
                        groups[base] = (desc, str(r), kind)
                    continue
                for key, h in g.groupby(split if len(split) > 1 else split[0], sort=True):
                    key = key if isinstance(key, tuple) else (key,)
                    value = dict(zip(split, key))
                    label = ", ".join([base] + [name(v) if k == "scenario_id" else _assignment_text(k, v) for k, v in value.items()])
                    fronts[label] = pareto_fronts(h, by=None)
                    of_file = f"{desc}; " if len(results) > 1 else ""
                    if by is None:  # each scenario its colour and legend entry
                        groups[label] = (of_file + label[len(base) + 2:], (str(r), value["scenario_id"]), kind)
                    else:
                        n = h["scenario_id"].nunique() if "scenario_id" in h.columns else 0
                        same = g[g[by] == value[by]]["scenario_id"].nunique() if "scenario_id" in g.columns else 0
                        entry = _assignment_text(by, value[by]) + (f" ({same} scenarios)" if per_scenario and same > 1
                                                         else f" (pooled over {n} scenarios)" if n > 1 else "")
                        groups[label] = (of_file + entry, (str(r), value[by]) if of_file else value[by], kind)
        if not fronts:
            _fail(f"{results[0]}: none of the models {', '.join(model)} in the results")
        n_scen = len(scenarios_drawn)
        if not n_scen:
            title = None
        elif pool:
            title = (f"Pareto-optimal fronts pooled over the scenarios of equal {by}" if by else
                     "Pareto-optimal fronts pooled over all scenarios") + f" ({len(fronts)} fronts from {n_scen} scenarios)"
        else:
            title = (f"Pareto-optimal fronts, one per scenario and model ({len(fronts)} fronts of {n_scen} scenarios"
                     + (f"; colour: {by}" if by else "") + ")")
        # several models: the legend names each colour once and each model by its line style
        several = len({b for _, _, b in groups.values()}) > 1
        groups = {k: (e if several else f"{b}, {e}", c) for k, (e, c, b) in groups.items()}
        path = plot_fronts(fronts, target, points, title=title, caption=caption, groups=groups or None)
    except BAD_INPUT as exc:
        _fail(str(exc))
    typer.echo(f"plot: {path}")


def _assignment_text(column: str, value) -> str:
    """``vehicle.mc = 400`` (numbers without trailing zeros)."""
    return f"{column} = {value:g}" if isinstance(value, float) else f"{column} = {value}"


@plot_app.command("freqresp")
def plot_freqresp_cmd(
    config: Path = typer.Argument(..., help="YAML config (its vehicle and models)."),
    results: Optional[Path] = typer.Option(None, "--results", help="Take q=0 / q=2 settings from this sweep's fronts."),
    set_: list[str] = typer.Option([], "--set", help="MODEL.PARAM=VALUE, e.g. type2.fc_low=0.8 (one setting per model)."),
    f_max: float = typer.Option(30.0, "--f-max", help="Upper frequency [Hz]."),
    out: Optional[Path] = typer.Option(None, "--out", help="Image file (default: <results>_freqresp.png beside "
                                       "--results, else <config name>_freqresp.png beside the config's output)."),
    scenario: Optional[int] = typer.Option(None, "--scenario", help="Scenario id of a scenario sweep (its vehicle)."),
    force: bool = _force(),
) -> None:
    """Frequency responses |H zg->zc''| and |H zg->Fdyn| of linear models (first paper, Figure 5)."""
    from suspsweep.physics.models import resolve_params
    from suspsweep.analysis.pareto import pareto_fronts
    from suspsweep.plots import plot_freqresp
    from suspsweep.analysis.fronts import freqresp_curves, optimal_settings
    from suspsweep.files.results import load_results

    try:
        cfg = load_config(config)
        if results is not None:
            target = out or _default_png(results, "freqresp")
        elif out is None:  # beside the sweep's results, not among the configs
            where = cfg.resolve_path(cfg.output).parent if cfg.output else Path(".")
            target = where / f"{cfg.name or config.stem}_freqresp.png"
        else:
            target = out
        outputs(force, ("--out", target, IMAGE))
        from suspsweep.config import scenarios_of

        scen = scenarios_of(cfg)
        if scen and scenario is None:
            _fail(f"{config}: has {len(scen)} scenarios (their vehicles differ); pick one with --scenario")
        if scenario is not None:
            if not scen:
                _fail(f"{config}: has no scenarios; drop --scenario")
            if not 0 <= scenario < len(scen):
                _fail(f"{config}: no scenario {scenario} (it has {len(scen)})")
            cfg = scen[scenario].config
        vehicle = cfg.vehicle_obj
        settings: dict[str, dict] = {}
        nonlinear = [m.kind for m in cfg.models if m.kind not in LINEAR_KINDS]
        if results is not None:
            from suspsweep.files.results import select_scenario

            df, rmeta = select_scenario(*load_results(results), scenario, results)
            if scenario is not None:  # the file's scenario N must be the config's (--set scenarios=... may differ)
                stored = next((e.get("assignments", {}) for e in rmeta.get("scenarios", [])
                               if e.get("scenario_id") == scenario), None)
                if stored is not None and stored != dict(scen[scenario].assignments):
                    _fail(f"{results}: scenario {scenario} is {stored}, but {config}'s scenario {scenario} is "
                          f"{dict(scen[scenario].assignments)}; give the config the file was run with")
            nonlinear = [str(m) for m in df["model"].unique() if m not in LINEAR_KINDS]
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
            from suspsweep.config import parse_numbers

            number = parse_numbers(value, f"--set {key}")[0]
            if not math.isfinite(number):
                _fail(f"--set {key}: expected a finite number, got {value!r}")
            manual.setdefault(mdl, {})[param] = number
        for mdl, params in manual.items():
            if mdl not in LINEAR_KINDS:
                _fail(f"--set {mdl}: frequency responses need a linear model ({', '.join(LINEAR_KINDS)})")
            settings[mdl] = {"given": resolve_params(vehicle, mdl, params)}
        if not settings:  # no fronts, no --set: each linear model of the config at its defaults
            settings = {m.kind: {"given": resolve_params(vehicle, m.kind, {})}
                        for m in cfg.models if m.kind in LINEAR_KINDS}
        if not settings:
            _fail(f"{config}: no linear model to draw ({', '.join(dict.fromkeys(nonlinear))} have no linear "
                  "frequency response)")
        curves = freqresp_curves(vehicle, settings, f_max)
        fronts = any(c["q"] is not None for c in curves)
        given = any(c["q"] is None for c in curves)
        title = ("Frequency responses (" + ("solid: comfort-optimal setting q = 0, dashed: safety-optimal q = 2"
                                            if fronts else "")
                 + ("; " if fronts and given else "") + ("at the parameters in the legend" if given else "")
                 + (", the passive car's values for those not set" if given and not manual else "") + ")")
        if scenario is not None:
            title += f"\nscenario {scenario}: " + ", ".join(_assignment_text(k, v).replace(" = ", "=")
                                                           for k, v in scen[scenario].assignments.items())
        if vehicle.damper_asymmetry != 1.0:  # a switching damper has no linear response: say what is drawn
            r = vehicle.damper_asymmetry
            title += f"\nasymmetric damper (d_tension/d_compression = {r:g}): drawn with the mean damping coefficient"
            _say(f"plot freqresp: vehicle.damper_asymmetry = {r:g}: a switching damper has no linear frequency "
                 "response; drawn with the mean damping coefficient (the one the damping ratio names)")
        if nonlinear:
            _say(f"plot freqresp: {', '.join(dict.fromkeys(nonlinear))}: no linear frequency response (switching "
                 "damper laws), not drawn")
        path = plot_freqresp(curves, target, f_max, title)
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

    from suspsweep.plots import describe_differences, plot_timeseries, run_labels, timeseries_title
    from suspsweep.files.results import load_timeseries

    target = out or _default_png(timeseries[0], "plot")
    frames, runs, names, notes = [], [], [], []
    try:
        if not window > 0:
            _fail(f"--window: must be > 0 s, got {window:g}")
        outputs(force, ("--out", target, IMAGE))
        loaded = [(path, *load_timeseries(path)) for path in timeseries]
        # what the files share goes in the title, what sets each apart (its road, car) in its runs' entries
        caption, own = describe_differences([m for _, _, m in loaded], None)
        per_file = []
        for (path, _ts, meta), note in zip(loaded, own):
            named = []
            for r in meta.get("runs") or [{"params": meta.get("params", {})}]:
                swept = str(r.get("run", "")).partition("=")[0]  # a run named "Ba_ratio=1": that key first
                params = r.get("params", {})
                runs.append((meta.get("model", "?"), ({swept: params[swept]} if swept in params else {}) | params))
                names.append(path.stem)
                notes.append(note)
                named.append(str(r.get("run", "")))
            per_file.append(named)
        # one file: its runs by their own names; several: each run by its model and parameters
        labels = iter(run_labels(runs, notes, names)) if len(loaded) > 1 else None
        for (_path, ts, _meta), named in zip(loaded, per_file):
            if labels is not None:
                rename = {n: next(labels) for n in named}
                ts = (ts.assign(run=ts["run"].astype(str).map(rename)) if "run" in ts.columns
                      else ts.assign(run=next(iter(rename.values()))))
            elif "run" not in ts.columns:
                ts = ts.assign(run="")
            frames.append(ts)
    except BAD_INPUT as exc:
        _fail(str(exc))
    ts = pd.concat(frames, ignore_index=True)
    several = ts["run"].nunique() > 1
    title = timeseries_title(runs, swept=len(loaded) == 1) + (f"\n{caption}" if caption else "")
    roads = [(m.get("config") or {}).get("road") for _, _, m in loaded]
    path = plot_timeseries(ts, target, title=title, window=window, one_road=all(r == roads[0] for r in roads),
                           layout=(layout.value if layout else ("motion" if several else "ride")))
    typer.echo(f"plot: {path}")


@app.command()
def explore(
    results: Path = typer.Argument(..., help="Results Parquet of a sweep (or of `refine`)."),
    fronts: Optional[Path] = typer.Argument(None, help="Fronts Parquet of these results (`pareto --out`); "
                                            "default: the fronts of fdyn_rms and zc_iso_rms, computed here."),
    out: Optional[Path] = typer.Option(None, "--out", help="The page (default: next to the results, <name>_explore.html)."),
    pin: list[int] = typer.Option([], "--pin", help="A point_id whose frequency response the page also stores "
                                  "(front points have theirs)."),
    open_: bool = _flag("--open", "Open the page in the default browser once written."),
    force: bool = _force(),
) -> None:
    """One self-contained HTML page to explore a study in a browser.

    Linked views: the conflict diagram per model (points, fronts, carpet lines, limits), the pinned
    points' frequency responses, parallel coordinates with brushing, the pinned settings to copy as
    --set or YAML; a scenario and level selector where the study has them (docs/plots.md,
    "Exploring a study")."""
    from suspsweep.explore import explore_data, write_page

    target = out or _default_png(results, "explore").with_suffix(".html")
    try:
        outputs(force, ("--out", target, (".html",)))
        data = explore_data(results, fronts, pins=pin, progress=lambda step: _say(f"explore: {step}"))
        path = write_page(data, target)
    except BAD_INPUT as exc:
        _fail(str(exc))
    d = data["decimation"]
    shown = (f"{len(data['points'])} of {d['rows']} ok points (every front point, a decimated faint cloud)"
             if d["decimated"] else f"all {d['rows']} ok points")
    typer.echo(f"{shown}; {sum(len(f['point_ids']) for f in data['fronts'])} front points in {len(data['fronts'])} fronts; "
               f"{len(data['freqresp']['points'])} frequency responses")
    if data["freqresp"]["capped"]:
        _say(f"explore: note: frequency responses of the first {data['freqresp']['most']} front and pinned points only")
    typer.echo(f"page: {path} ({path.stat().st_size / 1e6:.1f} MB)")
    if open_:
        import webbrowser

        webbrowser.open(path.resolve().as_uri())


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
    calibration: Optional[Path] = typer.Option(None, "--calibration", help="Scenario sweep over the unknown tire for the "
                                               "calibration section (with --targets and --calibrated)."),
    targets: Optional[Path] = typer.Option(None, "--targets", help="Published optimal settings the scan is ranked against."),
    calibrated: Optional[Path] = typer.Option(None, "--calibrated", help="The config with the calibrated tire "
                                              "(e.g. configs/paper_fig4_calibrated.yaml)."),
    force: bool = _force(),
    quiet: bool = _quiet(),
) -> None:
    """Write the reproduction report: the paper's claims next to this tool's numbers and figures."""
    from suspsweep.report import Calibrated, build_report

    try:
        from suspsweep.report import EXPLORE_PAGE

        # the report's explore page goes next to it (the report links to it by that name)
        outputs(force, ("--out", out, (".md",)), ("(the explore page)", out.parent / EXPLORE_PAGE, (".html",)))
        trio = {"--calibration": calibration, "--targets": targets, "--calibrated": calibrated}
        if any(v is not None for v in trio.values()) and not all(v is not None for v in trio.values()):
            missing = [k for k, v in trio.items() if v is None]
            _fail(f"the calibration section needs --calibration, --targets and --calibrated; {', '.join(missing)} "
                  f"{'is' if len(missing) == 1 else 'are'} missing")
        cfg = load_config(config)
        cl_cfg = load_config(closed_loop) if closed_loop is not None else None
        sp_cfg = load_config(second_paper) if second_paper is not None else None
        cal = None
        if calibration is not None:
            from suspsweep.analysis.calibrate import read_targets

            read_targets(targets)  # refused now, not after the sweeps
            scan_cfg = load_config(calibration)
            axes = {k for k in (scan_cfg.to_dict().get("scenarios") or {}) if k != "zip"}
            if axes != {"vehicle.cw", "vehicle.dw"}:
                _fail(f"{calibration}: the report's calibration section scans the tire: its scenarios: must be over "
                      f"vehicle.cw and vehicle.dw (they are over {', '.join(sorted(axes)) or 'nothing'})")
            cal = Calibrated(scan_cfg, targets, load_config(calibrated))
        given = None
        if results is not None:
            from suspsweep.files.results import load_results

            given = load_results(results)[0]
            if "status" not in given.columns or not (given["status"] == "ok").any():
                _fail(f"{results}: no ok points to report on ({len(given)} rows"
                      + (f": {', '.join(f'{k} {v}' for k, v in given['status'].value_counts().items())})"
                         if len(given) and "status" in given.columns else ")"))
        _compile_notice(["lanes"] + (["closed_loop"] if cl_cfg else []) + (["point"] if sp_cfg else []), quiet)
        t0 = time.monotonic()
        fig_dir = figures or out.parent / "figures"
        new_fig_dir = not fig_dir.exists()
        try:
            path = build_report(cfg, out, fig_dir, jobs=jobs, sensitivity=not no_sensitivity,
                                closed_loop=cl_cfg, second_paper=sp_cfg, results=given, calibration=cal,
                                progress=lambda msg: _say(f"report: {msg} ({time.monotonic() - t0:.0f} s)", quiet))
        except BAD_INPUT:
            if new_fig_dir:  # a refused report leaves no half-filled figures folder
                import shutil

                shutil.rmtree(fig_dir, ignore_errors=True)
            raise
    except BAD_INPUT as exc:
        _fail(str(exc))
    typer.echo(f"report: {path}")


@app.command()
def adapt(
    fronts: Path = typer.Argument(..., help="Fronts Parquet from `suspsweep pareto --out`."),
    model: str = typer.Option("type2", "--model", parser=ReferenceKind, help="Reference model to schedule."),
    results: Optional[Path] = typer.Option(None, "--results", help="The sweep results (default: the fronts' source)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Maps as JSON (with provenance)."),
    table: Optional[Path] = typer.Option(None, "--table", help="Maps on a q grid as CSV."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Plot of the parameters against q."),
    scenario: Optional[int] = typer.Option(None, "--scenario", help="Scenario id of a scenario sweep."),
    force: bool = _force(),
) -> None:
    """Fit the qfdyn / qsusp adaptation maps of a model from its Pareto front."""
    from suspsweep.analysis.adapt import qfdyn_map
    from suspsweep.analysis.fronts import adaptation_maps
    from suspsweep.files.results import load_results
    from suspsweep.files.storage import write_csv_atomic

    kind = model
    try:
        outputs(force, ("--out", out, (".json",)), ("--table", table, (".csv",)), ("--plot", plot, IMAGE))
        maps, losses, method = adaptation_maps(fronts, kind, results, scenario)
    except BAD_INPUT as exc:  # AdaptError is a ValueError
        _fail(str(exc))
    from suspsweep.files.nomenclature import assignments_text, headed

    typer.echo(f"{kind}: comfort-optimal (q=0) {assignments_text(maps.comfort)}, safety-optimal (q=2) "
               f"{assignments_text(maps.safety)}")
    tab = maps.table(9)
    _echo_json({"model": kind, "comfort": maps.comfort, "safety": maps.safety, "table": tab.to_dict("records"),
                "method": method, "max": {k: losses[k].max() for k in ("front_distance", "comfort_loss", "safety_loss")}})
    typer.echo(tab.rename(columns=headed).to_string(index=False, float_format=lambda v: f"{v:.3f}"))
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
        from suspsweep.plots import plot_maps

        fr, _ = load_results(fronts, kinds=("fronts",), what="fronts")
        if scenario is not None and "scenario_id" in fr.columns:
            fr = fr[fr["scenario_id"] == scenario]
        caption = ""
        if scenario is not None:  # its assignments are the fronts' scenario columns (dotted keys)
            caption = f"scenario {scenario}: " + ", ".join(_assignment_text(c, fr[c].iloc[0]).replace(" = ", "=")
                                                           for c in fr.columns if "." in c and len(fr))
        plot_maps(maps, plot, qfdyn_map(fr, kind)[1], caption=caption)
        typer.echo(f"plot: {plot}")


@app.command("compare")
def compare_cmd(
    config: Path = typer.Argument(..., help="Closed-loop config (e.g. configs/table1_country_road.yaml)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output prefix for .md, .csv and _fig6.png (default: compare.output)."),
    set_: list[str] = typer.Option([], "--set", help="Override any config key: hybrid.damper.band_scale=2."),
    force: bool = _force(),
    quiet: bool = _quiet(),
) -> None:
    """Compare the controllers of a closed-loop config on its road: the paper's Table 1."""
    from suspsweep.closedloop.comparison import compare, format_markdown, output_paths, table1, write_outputs

    progress = Progress("closed loop", quiet)
    again = ["suspsweep", "compare", config] + _options({"--out": out, "--set": list(set_), "--force": force,
                                                         "--quiet": quiet}, {"--set": []})
    try:
        cfg = load_config(config, set_)
        prefix = out if out is not None else (cfg.resolve_path(cfg.compare.output) if cfg.compare.output else None)
        if prefix is None:
            _fail(f"{config}: compare.output: no output prefix; give --out or set compare.output")
        if Path(prefix).suffix.lower() in (".md", ".csv", ".png", ".svg", ".pdf", ".json", ".parquet", ".pq"):
            # a prefix, not a file: results/t.csv would write t.csv.csv, t.csv.md and t.csv_fig6.png
            _fail(f"--out {_shown(prefix)}: compare writes PREFIX.md, PREFIX.csv and PREFIX_fig6.png; "
                  f"give the prefix without a suffix ({_shown(Path(prefix).with_suffix(''))})")
        outputs(force, *(("--out", p, None) for p in output_paths(prefix).values()))
        _compile_notice(["closed_loop"] + (["lanes"] if cfg.hybrid.adaptation.method == "rk4" else []), quiet)
        with progress:
            long, runs = compare(cfg, progress=progress, log=lambda m: _say(f"compare: {m}", quiet))
    except KeyboardInterrupt as exc:
        done = (f"{progress.done} of {progress.total} closed-loop runs were done" if progress.total
                else "stopped while building the adaptation maps")
        _stopped(exc, f"{done}; nothing is kept (compare writes its files when every run is done)",
                 again, "start again with")
    except BAD_INPUT as exc:
        _fail(str(exc))
    try:
        _echo_json({"rows": long.to_dict("records")})
        for v in sorted(long["speed_kmh"].unique()):
            typer.echo(format_markdown(table1(long, v), f"v_veh = {v:g} km/h"))
        from suspsweep.plots import plot_damper_forces

        paths = write_outputs(cfg, long, runs, prefix, plot_damper_forces)
    except (KeyboardInterrupt, Exception) as exc:
        # a Ctrl-C inside an import is re-raised by it as another error: the recorded signal tells
        if not isinstance(exc, KeyboardInterrupt) and not signal_received():
            raise
        _stopped(exc, f"stopped while writing its files, all {progress.total} closed-loop runs done; none of "
                 f"{_shown(prefix)}.md, .csv, _fig6.png is kept (they are written all or none)", again,
                 "start again with")
    _written(paths)


@app.command()
def info(
    file: Path = typer.Argument(..., help="A file suspsweep wrote: results, fronts, time series (Parquet), maps (JSON), "
                                "tables (CSV, Markdown); or a YAML config (what `run` would compute)."),
    as_json: bool = _flag("--json", "Print the summary and provenance as JSON."),
    config: bool = _flag("--config", "Print the YAML config that reproduces the file."),
    matches: Optional[Path] = typer.Option(None, "--matches", help="Exit 0 if the results file is what this config "
                                           "computes (same fingerprint: config, code, input files), 1 if not."),
) -> None:
    """Say what a file or config is, what it holds and where it came from."""
    import json

    from suspsweep.analysis.describe import describe_file, reproducing_config

    try:
        if file.is_dir():
            _fail(f"{file}: is a directory, not a file suspsweep wrote")
        if file.suffix.lower() in (".yaml", ".yml"):
            if config or matches is not None:
                _fail(f"{file}: is a config already; --config and --matches take a file suspsweep wrote")
            from suspsweep.analysis.describe import describe_config

            summary = describe_config(file)
        else:
            summary = describe_file(file)
        if matches is not None:
            from suspsweep.engine.provenance import sweep_fingerprint

            stored = summary.get("provenance", {}).get("fingerprint")
            wanted = sweep_fingerprint(load_config(matches))
            if stored != wanted:  # exit 1, as cmp and diff do for "they differ"; 2 stays bad input
                typer.echo(f"{file}: does not match {matches} (stored fingerprint {stored}, the config gives "
                           f"{wanted}): another config, code or input file", err=True)
                raise typer.Exit(1)
            typer.echo(f"{file}: matches {matches} (fingerprint {wanted})")
            return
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
    what = ("closed-loop runs" if "closed_loop" in summary else "points") if summary["kind"] == "config" else "rows"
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
            from suspsweep.files.nomenclature import assignments_text

            shown = assignments_text(r["params"])
            typer.echo(f"    {r['run'] + ': ' if r['run'] else ''}{shown or 'passive values'}")
    for key in ("version", "fingerprint", "seed", "source"):
        if prov.get(key) is not None:
            typer.echo(f"  {key}: {prov[key]}")
    if prov.get("versions"):
        typer.echo("  versions: " + ", ".join(f"{k} {v}" for k, v in prov["versions"].items()))
    if prov.get("scenarios"):
        keys = list(prov["scenarios"][0].get("assignments", {}))
        road_note = " (road below: scenario 0's)" if prov.get("road") else ""
        typer.echo(f"  scenarios: {len(prov['scenarios'])} over {', '.join(keys)}{road_note}")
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
        from suspsweep.files.nomenclature import assignments_text

        typer.echo(f"    {e.get('scenario_id')}: {assignments_text(e.get('assignments') or {})}")
    if len(scenarios) > most:
        typer.echo(f"    ... and {len(scenarios) - most} more (--json lists them all)")


def _info_config(summary: dict) -> None:
    """`info CONFIG.yaml`: what `run` (a sweep config) or `compare` (a closed-loop one) would compute."""
    if "closed_loop" in summary:
        _info_closed_loop(summary)
        return
    per = ", ".join(f"{k} {v}" for k, v in summary["points_per_model"].items())
    scen = summary["scenarios"]
    typer.echo(f"  points: {per}" + (f" per scenario, {len(scen)} scenarios" if scen else ""))
    steps = f", {summary['steps']} steps of {summary['dt']:g} s" if summary["steps"] else ""
    typer.echo(f"  simulation: {summary['method']}{steps} per point; road {summary['road']}")
    if scen:
        typer.echo(f"  scenarios: {len(scen)} over {', '.join(scen[0]['assignments'])}")
        _info_scenarios(scen)
    typer.echo(f"  output: {summary['output'] or '(none: give --out to run)'}")


def _info_closed_loop(summary: dict) -> None:
    """`info` of a closed-loop config: its controllers, plant, road and speeds, maps and output."""
    from suspsweep.files.nomenclature import assignment_text, assignments_text

    cl = summary["closed_loop"]
    ctrl = [c["kind"] + (f" ({assignments_text({k: v[0] if len(v) == 1 else v for k, v in c['params'].items()})})"
                         if c["params"] else "") for c in cl["controllers"]]
    typer.echo(f"  controllers: {', '.join(ctrl)}")
    act, dmp, buf = cl["actuator"], cl["damper"], cl["buffers"]
    typer.echo("  plant: quarter car " + ", ".join(assignment_text(f"vehicle.{k}", v) for k, v in cl["vehicle"].items())
               + f"; actuator {act['bandwidth_hz']:g} Hz, stroke {act['stroke']:g} m; damper "
               + ("ideal force source" if dmp["unlimited"] else f"band x{dmp['band_scale']:g}")
               + f", response {dmp['response_time']:g} s; buffers {buf['gap']:g} m from the travel limits")
    steps = f", {summary['steps']} steps of {summary['dt']:g} s" if summary["steps"] else ""
    speeds = ", ".join(f"{v:g}" for v in cl["speeds_kmh"])
    typer.echo(f"  road: {cl['road']} at {speeds} km/h; {summary['method']}{steps} per run")
    ada = cl["adaptation"]
    typer.echo("  adaptation maps: " + (f"from the fronts of the sweep {ada['sweep']} ({ada['method']})"
                                        if ada["sweep"] else "none (no hybrid.adaptation.sweep)"))
    typer.echo(f"  output: {summary['output'] + ' (.md, .csv, _fig6.png)' if summary['output'] else '(none: give --out to compare)'}")


#: one example per command, shown at the end of its --help
EXAMPLES = {
    "simulate": "suspsweep simulate configs/quick.yaml --model type2 --set fc_low=0.8 --out results/ts.parquet --plot results/ts.png",
    "run": "suspsweep run configs/quick.yaml --jobs 2 --out results/quick.parquet",
    "validate": "suspsweep validate configs/paper_fig4.yaml --set simulation.dt=0.0005",
    "pareto": "suspsweep pareto results/paper_fig4.parquet --out results/fronts.parquet --plot results/fronts.png",
    "refine": "suspsweep refine results/paper_fig4.parquet --out results/refined.parquet --levels 2",
    "robust": "suspsweep robust results/load_cases.parquet --model type2 --plot results/robust.png",
    "calibrate": "suspsweep calibrate results/paper_fig4_tire_scan.parquet --targets configs/targets/paper_fig4.yaml "
                 "--plot results/calibration.png --claim type2=-25",
    "explore": "suspsweep explore results/paper_fig4.parquet results/paper_fig4_fronts.parquet --out results/fig4.html --open",
    "report": "suspsweep report configs/paper_fig4.yaml --out docs/reproduction.md --force",
    "adapt": "suspsweep adapt results/fronts.parquet --model type2 --out results/maps_type2.json --table results/maps_type2.csv",
    "compare": "suspsweep compare configs/table1_country_road.yaml --out results/table1_again",
    "info": "suspsweep info results/paper_fig4.parquet --config | suspsweep run - --out results/again.parquet",
    "plot carpet": "suspsweep plot carpet results/paper_fig4.parquet --model type1 --out results/carpet_type1.png",
    "plot fronts": "suspsweep plot fronts results/paper_fig4.parquet results/refined.parquet --model type2 --out results/f.png",
    "plot freqresp": "suspsweep plot freqresp configs/paper_fig4.yaml --results results/paper_fig4.parquet --out results/fr.png",
    "plot timeseries": "suspsweep plot timeseries results/ts.parquet --window 5 --out results/ts_last5.png",
}
#: what a repeatable option or a list argument takes, instead of typer's <list[str]>
METAVARS = {"--set": "KEY=VALUE", "--objective": "COLUMN", "--model": "MODEL", "--pin": "POINT_ID"}


class _Command(typer.core.TyperCommand):
    """Every command's help: flags without a type (no ``<bool>``), a repeatable option or a list
    argument by what it takes (``KEY=VALUE ...``), and the example of :data:`EXAMPLES`."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        for p in self.params:
            _plain_metavar(p)

    def get_help_option(self, ctx):
        option = super().get_help_option(ctx)
        if option is not None:
            option.metavar = ""
        return option


class _Group(typer.core.TyperGroup):
    """``suspsweep --help`` and ``suspsweep plot --help`` with flags shown without a type."""

    def format_help(self, ctx, formatter):
        for p in self.params:
            _plain_metavar(p)
        option = self.get_help_option(ctx)
        if option is not None:
            option.metavar = ""
        return super().format_help(ctx, formatter)


def _plain_metavar(p) -> None:
    if getattr(p, "is_flag", False):
        p.metavar = ""
    elif getattr(p, "multiple", False):
        # one value per flag, the flag repeated (`--set a=1 --set b=2`), as click takes it
        p.metavar = METAVARS.get(p.opts[0], p.name.upper()) + " (repeatable)"
    elif getattr(p, "nargs", 1) != 1:  # a list argument: its name is the metavar already
        p.display_type_rich = lambda ctx: "FILE ..."


#: commands that print a table and take ``--json`` from here (``info`` has its own)
JSON_COMMANDS = ("simulate", "pareto", "robust", "calibrate", "adapt", "compare", "refine")


def _with_common_options(callback, takes_quiet: bool, takes_json: bool = False):
    """``callback`` with ``--debug`` and, unless it has its own, ``--quiet`` added to its signature
    (typer reads ``__signature__``); either may also come before the command name."""
    import functools
    import inspect

    sig = inspect.signature(callback)
    extra = [inspect.Parameter("debug", inspect.Parameter.KEYWORD_ONLY, annotation=bool,
                               default=typer.Option(False, "--debug", metavar="", help=DEBUG_HELP))]
    if not takes_quiet:
        extra.append(inspect.Parameter("quiet", inspect.Parameter.KEYWORD_ONLY, annotation=bool,
                                       default=typer.Option(False, "--quiet", "-q", metavar="", help=QUIET_HELP)))
    if takes_json:
        extra.append(inspect.Parameter("json_", inspect.Parameter.KEYWORD_ONLY, annotation=bool,
                                       default=typer.Option(False, "--json", metavar="", help=(
                                           "Print the table as one JSON document on stdout (the text goes to stderr)."))))

    @functools.wraps(callback)
    def command(*args, **kwargs):
        as_json = kwargs.pop("json_", False)
        debug = kwargs.pop("debug", False)
        COMMON["debug"] = COMMON["debug"] or debug
        if takes_quiet:
            kwargs["quiet"] = kwargs["quiet"] or COMMON["quiet"]
        else:
            quiet = kwargs.pop("quiet", False)
            COMMON["quiet"] = COMMON["quiet"] or quiet
        if not as_json:
            return callback(*args, **kwargs)
        import contextlib

        COMMON["json"] = sys.stdout  # the JSON document's stream; the usual text goes to stderr
        try:
            with contextlib.redirect_stdout(sys.stderr):
                return callback(*args, **kwargs)
        finally:
            COMMON["json"] = False

    command.__signature__ = sig.replace(parameters=[*sig.parameters.values(), *extra])
    return command


def _add_common_options() -> None:
    import inspect

    # the plot group takes the common options of every command, from the one definition above
    plot_app.callback()(_with_common_options(_plot_group, takes_quiet=False))

    for group, prefix in ((app, ""), (plot_app, "plot ")):
        group.info.cls = _Group
        for info in group.registered_commands:
            name = prefix + (info.name or info.callback.__name__.replace("_", "-"))
            info.callback = _with_common_options(info.callback, "quiet" in inspect.signature(info.callback).parameters,
                                                 name in JSON_COMMANDS)
            info.cls = _Command
            if name in EXAMPLES:  # a command without one fails test_every_command_help_..., not the import
                info.epilog = f"Example: {EXAMPLES[name]}"


_add_common_options()


class _Stopped(Exception):
    """A Ctrl-C or SIGTERM that reached the command line (typer would turn it into a silent 130)."""


class _ClosedPipeGuard:
    """Standard output or error whose reader may go away (``suspsweep pareto ... | head -1``): once
    it has, the rest is discarded (devnull on its descriptor) and the command goes on, so the
    files it writes are still written."""

    def __init__(self, stream):
        self._stream = stream
        self.reader_gone = False

    def _gone(self) -> None:
        self.reader_gone = True
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self._stream.fileno())  # the interpreter's last flush goes there too
            os.close(devnull)
        except (OSError, ValueError):
            pass

    def write(self, text):
        if not self.reader_gone:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._gone()
        return len(text)

    def flush(self):
        if not self.reader_gone:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._gone()

    def __getattr__(self, name):
        return getattr(self._stream, name)


def main() -> None:
    install_signal_handlers()
    debug = "--debug" in sys.argv
    if debug:
        sys.argv.remove("--debug")
    def is_click_error(exc, name: str) -> bool:
        # click's exception classes, whether typer uses click itself or a copy of it
        return any(c.__name__ == name for c in type(exc).__mro__)

    for name in ("stdout", "stderr"):
        if getattr(sys, name) is not None:
            setattr(sys, name, _ClosedPipeGuard(getattr(sys, name)))
    command = typer.main.get_command(app)
    invoke = command.invoke

    invoked = []

    def invoke_stopping(ctx):  # a stop raised in any command, before typer makes it a silent 130
        try:
            return invoke(ctx)
        except KeyboardInterrupt as exc:
            raise _Stopped(stop_code(exc)) from None
        finally:
            invoked.append(True)

    command.invoke = invoke_stopping
    try:
        code = command(standalone_mode=False)
        if code == 130 and not invoked and signal_received():
            raise _Stopped(stop_code())  # stopped while typer read the arguments
    except SystemExit:
        raise
    except (KeyboardInterrupt, Exception) as exc:
        if is_click_error(exc, "NoArgsIsHelpError"):
            exc.show()
            sys.exit(exc.exit_code)
        if is_click_error(exc, "UsageError"):
            ctx = getattr(exc, "ctx", None)
            where = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
            typer.echo(f"suspsweep: error: {one_line(exc.format_message())}{where}", err=True)
            sys.exit(2)
        if is_click_error(exc, "ClickException"):
            typer.echo(f"suspsweep: error: {one_line(exc.format_message())}", err=True)
            sys.exit(exc.exit_code)
        if isinstance(exc, (KeyboardInterrupt, _Stopped)) or is_click_error(exc, "Abort"):
            code = exc.args[0] if isinstance(exc, _Stopped) else stop_code(exc)
            typer.echo(f"suspsweep: {stop_word(code)}", err=True)
            sys.exit(code)
        if signal_received() and not debug:
            # the signal reached it inside code that re-raised it as another error (an import)
            code = stop_code()
            typer.echo(f"suspsweep: {stop_word(code)} (the signal arrived inside {exc.__class__.__name__})", err=True)
            sys.exit(code)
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
