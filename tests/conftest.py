"""Shared fixtures: the first paper's car, small configs built in memory (``build_config``, the
``make_config`` fixture) or written to a file (``write_config``)."""
from __future__ import annotations

import copy
import sys
from pathlib import Path

import pytest
import yaml

from suspsweep.config import config_from_dict
from suspsweep.physics.vehicle import Vehicle

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

BASE = {
    "name": "test",
    "vehicle": {"mc": 500, "mw": 70, "cw": 250000, "dw": 0, "fc_phys": 1.1, "Dc_phys": 0.21, "f_cut": 5.0},
    "road": {"kind": "white_velocity", "iso_class": "B", "speed_kmh": 180, "seed": 1},
    "simulation": {"method": "rk4", "dt": 0.001, "duration": 20, "t_settle": 2},
    "models": [{"kind": "standard", "grid": {"fc": [1.0, 1.2], "Dc": [0.2, 0.4]}}],
}


def interruptible(argv: list[str]) -> list[str]:
    """``argv`` started with SIGINT at its default: a suite launched as a background job inherits
    SIGINT ignored (the shell's rule for background jobs), and Ctrl-C would then never reach the
    child. An ignored signal stays ignored across exec, a default one stays default."""
    code = "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); os.execv(sys.argv[1], sys.argv[1:])"
    return [sys.executable, "-c", code, *argv]


def wait_for_parts(proc, pdir, pattern: str = "chunk-*.parquet", n: int = 1, timeout: float = 120.0,
                   poll: float = 0.005) -> None:
    """Wait until ``pdir`` holds ``n`` files matching ``pattern`` (a run or refine that has kept
    work), failing if ``proc`` ends first or nothing appears within ``timeout`` seconds."""
    import time

    deadline = time.time() + timeout
    while time.time() < deadline:
        if pdir.is_dir() and len(list(pdir.glob(pattern))) >= n:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(poll)
    raise AssertionError(f"no {pattern} in {pdir} after {timeout:g} s")


def build_config(tmp_path=None, **sections):
    """A validated config from BASE with whole sections replaced."""
    raw = copy.deepcopy(BASE)
    raw.update(copy.deepcopy(sections))
    return config_from_dict(raw, base_dir=str(tmp_path or "."), source="test.yaml")


def write_config(directory, raw, name: str = "c.yaml", *, sort_keys: bool = False) -> Path:
    """Write the config ``raw`` (a dict, or YAML text written as it is) to ``directory/name`` and
    return the path. Keys keep their order unless ``sort_keys`` (``yaml.safe_dump``'s default, kept
    where a test was written with it): the order of a grid's axes is the order of the points."""
    p = Path(directory) / name
    p.write_text(raw if isinstance(raw, str) else yaml.safe_dump(raw, sort_keys=sort_keys))
    return p


@pytest.fixture
def make_config():
    """``make_config(tmp_path=None, **sections)``: a validated config from BASE with whole
    sections (vehicle, road, simulation, models, execution) replaced."""
    return build_config


SMALL_MODELS = [
    {"kind": "standard", "grid": {"fc": [0.9, 1.3], "Dc": {"start": 0.2, "stop": 0.6, "num": 3}}},
    {"kind": "type2", "grid": {"fc_low": [0.8, 1.2], "Dc_low": [0.3], "Dc_high": {"start": 0.0, "stop": 0.4, "step": 0.2}}},
    {"kind": "sa_force", "grid": {"Ba_ratio": [0.0, 1.0, 2.5]}},
]


@pytest.fixture
def small_cfg(make_config):
    """``small_cfg(**sections)``: the small three-model sweep with sections replaced."""
    def build(**over):
        sections = {"models": SMALL_MODELS, "simulation": {"dt": 0.001, "duration": 6, "t_settle": 1},
                    "execution": {"jobs": 1, "chunk_size": 4}}
        sections.update(over)
        return make_config(**sections)

    return build


@pytest.fixture
def no_workers_left_behind():
    """Each test leaves no loky pool (a broken one would be reused by the next test) and no dask
    cluster or IO-loop thread running (test_sweep.py and test_executor.py check it on every test)."""
    import threading
    import time

    from suspsweep.engine.executor import shutdown_workers

    before = {t.ident for t in threading.enumerate()}
    yield
    shutdown_workers()
    deadline = time.time() + 10
    while time.time() < deadline:
        left = [t.name for t in threading.enumerate() if t.ident not in before and t.is_alive()
                and ("loop" in t.name.lower() or "dask" in t.name.lower() or "Executor" in t.name)
                and not t.name.startswith("Dask-Offload")]  # distributed's one idle pool per process, by design
        if not left:
            break
        time.sleep(0.1)
    assert not left, f"threads left running: {left}"


@pytest.fixture(scope="session")
def exact_results(tmp_path_factory) -> Path:
    """configs/quick.yaml on the exact path (25 points of three models, with provenance), run once
    per session and shared by every file that reads it: copy it before changing it."""
    from suspsweep.config import load_config
    from suspsweep.engine.sweep import run_sweep

    out = tmp_path_factory.mktemp("quick_exact") / "quick.parquet"
    run_sweep(load_config(str(CONFIGS / "quick.yaml"), ["simulation.method=exact"]), out=out, jobs=1)
    return out


@pytest.fixture
def vehicle() -> Vehicle:
    return Vehicle()


@pytest.fixture
def base_raw() -> dict:
    return copy.deepcopy(BASE)


@pytest.fixture(scope="session", autouse=True)
def no_loky_pool_at_exit():
    """Drop the last loky pool before the interpreter tears down its modules (its clean-up callback
    would then find them gone and print an ignored AttributeError after the summary)."""
    yield
    from suspsweep.engine.executor import shutdown_workers

    shutdown_workers()


def interrupted_parts(cfg_obj, out: Path, after_chunks: int = 3, jobs: int | None = None) -> None:
    """Leave the parts of a run stopped (KeyboardInterrupt) after ``after_chunks`` chunks."""
    from suspsweep.engine.parts import parts_dir
    from suspsweep.engine.sweep import run_sweep_detailed

    seen = {"n": 0}

    def progress(done, total):
        seen["n"] += 1  # the first call is the start, before any chunk
        if seen["n"] > after_chunks:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep_detailed(cfg_obj, out=out, progress=progress, jobs=jobs)
    assert parts_dir(out).is_dir()
