"""Scenario studies: one config, many load cases, speeds and roads.

Orchestration, no I/O. An optional top-level ``scenarios:`` block holds axes over config keys
that are not model parameters (dotted paths, e.g. ``vehicle.mc``, ``road.speed_kmh``,
``road.iso_class``), each a list or a ``start/stop/step`` or ``start/stop/num`` range; the
scenarios are their Cartesian product in the order the axes are written (the last varies fastest),
or, with ``zip: true``, the axes paired element by element. Every scenario is a full config,
validated before anything runs. Its road realisation has a seed of its own, derived from the
config's ``road.seed`` and the scenario's own assignments (not its position), so adding a scenario
does not change any other's numbers.
"""
from __future__ import annotations

import itertools
import json
import re
import zlib
from dataclasses import dataclass
from typing import Any

import numpy as np

#: config keys a scenario axis may not set (not physics, or the scenarios themselves); under
#: ``models`` only a grid's range or a bound may change (``models[1].grid.Dc_low.start``), never a
#: model's kind or a parameter's value set as a whole
FORBIDDEN = ("scenarios", "execution", "output", "name")
_MODEL_KEY = re.compile(r"^models(\[\d+\]|\.\d+)\.(grid\.[A-Za-z_]+\.(start|stop|step|num)|bounds\.[A-Za-z_]+)$")


@dataclass(frozen=True)
class Scenario:
    """One scenario: its index, its assignments (dotted key -> value), its validated config."""

    index: int
    assignments: dict
    config: Any  # SweepConfig without a scenarios block

    def label(self) -> str:
        return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in self.assignments.items())


def _axis(key: str, spec, where: str) -> list:
    from .config import ConfigError, RangeNum, RangeStep, axis_values

    if isinstance(spec, list):
        if not spec:
            raise ConfigError(f"{where}.{key}: empty list")
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in spec]
    if isinstance(spec, dict):
        try:
            axis = RangeNum(**spec) if "num" in spec else RangeStep(**spec)
        except Exception:
            raise ConfigError(f"{where}.{key}: expected a list or start/stop/step or start/stop/num, got {spec!r}") from None
        return [float(v) for v in axis_values(axis)]
    return [float(spec) if isinstance(spec, (int, float)) and not isinstance(spec, bool) else spec]


def scenario_axes(block: dict, where: str) -> tuple[list[str], list[list], bool]:
    """Keys, value lists and the zip flag of a ``scenarios:`` block."""
    from .config import ConfigError

    if not isinstance(block, dict) or not block:
        raise ConfigError(f"{where}: expected a mapping of config keys to values")
    zipped = block.get("zip", False)
    if not isinstance(zipped, bool):
        raise ConfigError(f"{where}.zip: must be true or false, got {zipped!r}")
    keys, values = [], []
    for key, spec in block.items():
        if key == "zip":
            continue
        root = str(key).split(".")[0].split("[")[0]
        if root in FORBIDDEN:
            raise ConfigError(f"{where}.{key}: a scenario cannot set {root!r}")
        if root == "models" and not _MODEL_KEY.match(str(key)):
            raise ConfigError(f"{where}.{key}: a scenario cannot set 'models' but for a grid range or bound "
                              "(models[i].grid.NAME.start|stop|step|num, models[i].bounds.NAME); model parameters "
                              "belong to the grids")
        keys.append(str(key))
        values.append(_axis(str(key), spec, where))
    if not keys:
        raise ConfigError(f"{where}: no scenario axis")
    if zipped and len({len(v) for v in values}) > 1:
        sizes = ", ".join(f"{k} {len(v)}" for k, v in zip(keys, values))
        raise ConfigError(f"{where}: zip: true needs axes of equal length, got {sizes}")
    return keys, values, zipped


def scenario_seed(seed: int, assignments: dict) -> int:
    """The road seed of a scenario: from the config's seed and the scenario's assignments."""
    tag = zlib.crc32(json.dumps(assignments, sort_keys=True, default=str).encode())
    return int(np.random.SeedSequence([int(seed), tag]).generate_state(1)[0])


def expand_scenarios(raw: dict, base_dir: str, source: str) -> list[Scenario]:
    """Every scenario of a raw config (with a ``scenarios:`` block) as a validated config.

    Raises
    ------
    ConfigError
        One line naming the scenario (index and assignments) and the key.
    """
    import copy

    from .config import ConfigError, apply_override, config_from_dict

    where = f"{source}: scenarios"
    keys, values, zipped = scenario_axes(raw["scenarios"], where)
    combos = list(zip(*values)) if zipped else list(itertools.product(*values))
    base = {k: v for k, v in raw.items() if k != "scenarios"}
    out = []
    for i, combo in enumerate(combos):
        assignments = dict(zip(keys, combo))
        cfg_raw = copy.deepcopy(base)
        for k, v in assignments.items():
            apply_override(cfg_raw, f"{k}={json.dumps(v)}", f"{where}.{k}")
        road = cfg_raw.get("road") or {}
        if isinstance(road, dict) and "seed" in road and "road.seed" not in assignments:
            road["seed"] = scenario_seed(road["seed"], assignments)
        label = ", ".join(f"{k}={v}" for k, v in assignments.items())
        try:
            cfg = config_from_dict(cfg_raw, base_dir=base_dir, source=f"{source} scenario {i} ({label})")
        except ConfigError as exc:
            raise ConfigError(str(exc)) from None
        out.append(Scenario(i, assignments, cfg))
    return out
